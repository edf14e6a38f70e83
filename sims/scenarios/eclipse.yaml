# sunlit.yaml with Earth's cylindrical shadow: the sun in the orbit plane (beta = 0) starts at zenith
# (theta_0 = 0), is at nadir at T/2, and the target is in shadow for 39% of the orbit (alpha_E / pi,
# alpha_E = arcsin(R_E / a) = 70.2 deg: 1694 s to 3860 s), when the illumination gate is off for every point.
# HCW truth (plant.model hcw), so the shadow is the only change.  The MPC's prediction knows the shadow
# times (mpc.predict_shadow: true) and plans to look before and after it.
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
  shadow_model: cylindrical          # Earth's shadow: none | cylindrical | conical
mpc:
  terminal_covariance_bound: soft
  terminal_slack_weight: 1000.0      # rho_s [-]
  visibility_smoothing: 0.05         # delta [-]: a 60 deg gate's width, each gate's scaled to its angle
  keep_out_between_samples: 14       # K
  seek_hidden_points: true           # a second solve toward the worst point when it is out of sight
  predict_shadow: true               # false: the ablation that plans as if the sun never set
