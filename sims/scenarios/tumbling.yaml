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
  # The terminal set of natural motion (drake_inspect/mpc/terminal_set.py): alpha_N on a centred drift-free
  # orbit whose coast stays in [r_min, r_max] for all time.  No coasting orbit keeps less than 6.13e-5 km^2
  # (python sims/reachable_covariance.py --scenario sims/scenarios/tumbling.yaml),
  # so Gamma_f = 5e-6 is not reachable: the soft bound acts as a terminal weight rho_s S on tr Gamma_N, which
  # is what brings the far side in (with Gamma_f = 6.13e-5 the final largest per-point trace is ~12 times
  # this one's on camera.yaml: docs/stability.md).
  terminal_set: nmt
  terminal_covariance_trace_km2: 5.0e-06  # Gamma_f [km^2]: kept below the reachable value on purpose
  terminal_covariance_bound: soft
  terminal_slack_weight: 1000.0      # rho_s [-]
  visibility_smoothing: 0.05         # delta [-]
  keep_out_between_samples: 14       # K
  seek_hidden_points: true           # a second solve toward the worst point when it is out of sight
