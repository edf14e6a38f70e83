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
  # Gamma_f = 5e-6 km^2 (paper.yaml's) is not reachable here: no zero-thrust orbit of the set of natural motion
  # keeps less than 6.141e-5 km^2 (python sims/reachable_covariance.py --scenario sims/scenarios/tumbling.yaml), so
  # the soft bound acts as a terminal weight rho_s S on tr Gamma_N, which is what brings the far side in.
  # terminal_set stays paper: with nmt the largest per-point trace, averaged over the run's second half, is 1.8 to
  # 2.3 times this one's at N = 8 and 12, with either prediction; visibility_smoothing_side one_sided certifies
  # every step, and at N = 12 takes five times the major iterations per solve with a status-1 share of 58%
  # (docs/stability.md, docs/stability_scenarios.json).
  terminal_covariance_bound: soft
  terminal_slack_weight: 1000.0      # rho_s [-]
  visibility_smoothing: 0.05         # delta [-]: a 60 deg gate's width, each gate's scaled to its angle
  keep_out_between_samples: 14       # K
  seek_hidden_points: true           # a second solve toward the worst point when it is out of sight
