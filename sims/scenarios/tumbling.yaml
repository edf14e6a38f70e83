# camera.yaml with a tumbling target: the cube spins about LVLH z at 0.2 deg/s (one turn in 30 min);
# points and normals turn with it and the filter's A_theta is the exact rotation over dt.
sensor:
  self_occlusion: true
  max_emission_angle_deg: 60.0       # theta_view [deg]
  noise_model: range_bearing
  range_variance_scale: 1.0e-03      # zeta_r [-]
  cross_range_variance_scale: 1.0e-05  # zeta_c [-]
  min_variance_km2: 1.0e-08          # eps [km^2]
target:
  spin_axis: [0.0, 0.0, 1.0]         # k, LVLH
  spin_rate_deg_s: 0.2               # omega [deg/s]
mpc:
  terminal_covariance_bound: soft
  terminal_slack_weight: 1000.0      # rho_s [-]
  visibility_smoothing: 0.05         # delta [-]: a 60 deg gate's width, each gate's scaled to its angle
  keep_out_between_samples: 14       # K
  seek_hidden_points: true           # a second solve toward the worst point when it is out of sight
