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
  # Gamma_f = 5e-6 km^2 (paper.yaml's) is not reachable here: no zero-thrust orbit of the set of natural motion
  # keeps less than 1.543e-4 km^2 (python sims/reachable_covariance.py --scenario sims/scenarios/camera.yaml), so
  # the soft bound acts as a terminal weight rho_s S on tr Gamma_N, which is what brings the far side in.
  # terminal_set stays paper: with nmt the final largest per-point trace is about twice this one's at N = 8.  With
  # nmt, visibility_smoothing_side one_sided and max_iterations 1000 as well, every step is certified and converges
  # and the trace ends within 1.03 times this one's (1.18 times averaged over the second half), at 2.4 times the
  # major iterations per solve (docs/stability.md, docs/stability_scenarios.json): that is camera_certified.yaml.
  terminal_covariance_bound: soft
  terminal_slack_weight: 1000.0      # rho_s [-]
  visibility_smoothing: 0.05         # delta [-]: a 60 deg gate's width, each gate's scaled to its angle
  keep_out_between_samples: 14       # K
  seek_hidden_points: true           # a second solve toward the worst point when it is out of sight
