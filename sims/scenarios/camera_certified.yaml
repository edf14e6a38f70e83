# camera.yaml with the guarantee of docs/stability.md: the terminal set of natural motion and the one-sided
# prediction, so that the shifted plan is feasible and the prediction bounds the filter at every step.
# V_j = sigma_r^2 u u^T + sigma_c^2 (I - u u^T), sigma_r^2 = zeta_r rho^2 + eps, sigma_c^2 = zeta_c rho^2 + eps.
sensor:
  self_occlusion: true
  max_emission_angle_deg: 60.0       # theta_view [deg]
  noise_model: range_bearing
  range_variance_scale: 1.0e-03      # zeta_r [-]
  cross_range_variance_scale: 1.0e-05  # zeta_c [-]
  min_variance_km2: 1.0e-08          # eps [km^2]
mpc:
  # Gamma_f = 5e-6 km^2 is not reachable (no zero-thrust orbit of the set keeps less than 1.543e-4 km^2:
  # python sims/reachable_covariance.py --scenario sims/scenarios/camera.yaml): the soft bound acts as a terminal
  # weight rho_s S on tr Gamma_N.  With the reachable 1.543e-4 as the bound the final largest per-point trace is
  # an order of magnitude above camera.yaml's (docs/stability.md), so this keeps the weight.
  terminal_covariance_bound: soft
  terminal_slack_weight: 1000.0      # rho_s [-]
  visibility_smoothing: 0.05         # delta [-]: a 60 deg gate's width, each gate's scaled to its angle
  visibility_smoothing_side: one_sided  # gamma_j <= the hard gate: the prediction bounds the filter (docs/gates.md)
  keep_out_between_samples: 14       # K
  seek_hidden_points: true           # a second solve toward the worst point when it is out of sight
  terminal_set: nmt                  # alpha_N on a centred drift-free orbit in [r_min, r_max] (terminal_set.py)
  # The set and the one-sided prediction each add major iterations (about 2.4 times camera.yaml's per solve,
  # docs/stability_scenarios.json): at Table 1's cap of 200 two steps of the orbit stop at the limit.
  max_iterations: 1000               # major iterations
