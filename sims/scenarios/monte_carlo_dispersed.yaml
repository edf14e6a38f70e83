# paper.yaml with every random input of a Monte Carlo seed switched on: measurement noise
# (always), 10% dropout, navigation error of 1 m and 1 mm/s, and an initial-state dispersion
# of 10 m and 1 cm/s per component.  sims/monte_carlo.py sets every seed field per seed.
faults:
  measurement_dropout_probability: 0.1
  navigation_position_sigma_km: 1.0e-3
  navigation_velocity_sigma_km_s: 1.0e-6
dispersion:
  initial_position_sigma_km: 0.01
  initial_velocity_sigma_km_s: 1.0e-5
mpc:
  keep_out_margin_km: 0.003                # delta_r [km]: plan with r_min + 3 sigma_r, the radial navigation error's 3 sigma
  keep_out_between_samples: 4              # K: r_min at 4 sub-samples per dt too, as in every scenario but paper.yaml
