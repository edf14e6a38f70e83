# camera.yaml in sunlight: a face must be lit (sun within 60 deg of its normal), the sun must stay
# 30 deg off the boresight, and a point must lie within the 15 deg half-angle field of view.
# The sun starts along +x (theta_0 = 0) in the orbit plane (beta = 0) and turns at n.
sensor:
  self_occlusion: true
  max_emission_angle_deg: 60.0       # theta_view [deg]
  noise_model: range_bearing
  range_variance_scale: 1.0e-03      # zeta_r [-]
  cross_range_variance_scale: 1.0e-05  # zeta_c [-]
  min_variance_km2: 1.0e-08          # eps [km^2]
  illumination: true
  max_sun_incidence_deg: 60.0        # theta_sun [deg]
  sun_exclusion: true
  sun_exclusion_angle_deg: 30.0      # theta_excl [deg]
  field_of_view: true
  field_of_view_half_angle_deg: 15.0 # theta_fov [deg]: never fails beyond 3.35 m (docs/gates.md)
  sun_initial_angle_deg: 0.0         # theta_0 [deg]
  sun_elevation_deg: 0.0             # beta [deg]
mpc:
  # Gamma_f = 5e-6 km^2 (paper.yaml's) is not reachable here: no zero-thrust orbit of the set of natural motion
  # keeps less than 3.061e-4 km^2 (python sims/reachable_covariance.py --scenario sims/scenarios/sunlit.yaml), so
  # the soft bound acts as a terminal weight rho_s S on tr Gamma_N, which is what brings the far side in.
  # terminal_set stays paper: with nmt the final largest per-point trace is near this one's, but the certificate
  # fails at a third or more of the steps (the lit gates cut in and out); one_sided smoothing certifies most but
  # coasts far out (docs/stability.md, docs/stability_scenarios.json).
  terminal_covariance_bound: soft
  terminal_slack_weight: 1000.0      # rho_s [-]
  visibility_smoothing: 0.05         # delta [-]: a 60 deg gate's width, each gate's scaled to its angle
  keep_out_between_samples: 14       # K
  seek_hidden_points: true           # a second solve toward the worst point when it is out of sight
