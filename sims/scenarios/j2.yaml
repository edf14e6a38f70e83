# camera.yaml under the J2 truth for ten orbits: the target and the agent integrated about Earth (point mass
# plus J2) in ECI, the agent's LVLH state from the target's true orbit (the paper's circular 6778 km orbit at
# 51.6 deg); the MPC and the estimator keep HCW at n = sqrt(mu / a^3).  docs/orbital_truth.md has the numbers.
duration_orbits: 10.0                # t_f [T = 2 pi sqrt(a^3 / mu)]
plant:
  model: j2                          # truth: OrbitalPlant under point mass + J2
  inclination_deg: 51.6              # i [deg]
sensor:
  self_occlusion: true
  max_emission_angle_deg: 60.0       # theta_view [deg]
  noise_model: range_bearing
  range_variance_scale: 1.0e-03      # zeta_r [-]
  cross_range_variance_scale: 1.0e-05  # zeta_c [-]
  min_variance_km2: 1.0e-08          # eps [km^2]
mpc:
  terminal_covariance_bound: soft
  terminal_slack_weight: 1000.0      # rho_s [-]
  visibility_smoothing: 0.05         # delta [-]: a 60 deg gate's width, each gate's scaled to its angle
  keep_out_between_samples: 14       # K
  seek_hidden_points: true           # a second solve toward the worst point when it is out of sight
  # delta_r [km]: the plan rides r_min + delta_r, so that the truth's departure from the HCW prediction over
  # one step cannot carry a sample inside r_min.  Sized from the one-step error x(t_{i+1}) - (A_d x(t_i) +
  # B_d u_i) within 1.5 r_min, whose inward radial part moves a sample across the sphere: over two orbits of
  # this scenario without a margin at most 13.7 mm (9.7 mm inward), which put 3 samples up to 5.6 mm inside
  # r_min.  20 mm is twice the inward part (docs/orbital_truth.md: the ten-orbit values and their command).
  keep_out_margin_km: 2.0e-05
