# occlusion.yaml with a camera's noise: bearing far better than range.
# V_j = sigma_r^2 u u^T + sigma_c^2 (I - u u^T), sigma_r^2 = zeta_r rho^2 + eps, sigma_c^2 = zeta_c rho^2 + eps.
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
