# paper.yaml with navigation error: the controller sees the agent's state plus
# N(0, (1 m)^2) per position and N(0, (1 mm/s)^2) per velocity component, drawn per sample.
faults:
  navigation_position_sigma_km: 1.0e-3
  navigation_velocity_sigma_km_s: 1.0e-6
  seed: 0
mpc:
  keep_out_margin_km: 0.003                # delta_r [km]: plan with r_min + 3 sigma_r, the radial navigation error's 3 sigma
  keep_out_between_samples: 4              # K: r_min at 4 sub-samples per dt too, as in every scenario but paper.yaml
