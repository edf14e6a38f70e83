# camera.yaml about an eccentric target orbit (e = 0.01, perigee 6710 km, apogee 6846 km) under the two-body
# truth, three orbits: the eccentricity's effect alone (J2 off; plant.model j2 adds it).  The target starts
# at perigee; the MPC and the estimator keep HCW at n = sqrt(mu / a^3), the mean motion.
duration_orbits: 3.0                 # t_f [T = 2 pi sqrt(a^3 / mu)]
plant:
  model: two_body                    # truth: OrbitalPlant under point-mass gravity
  semi_major_axis_km: 6778.0         # a [km]
  eccentricity: 0.01                 # e [-]
  inclination_deg: 51.6              # i [deg]
  argument_of_perigee_deg: 0.0       # omega [deg]
  true_anomaly_deg: 0.0              # nu_0 [deg]: at perigee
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
  # B_d u_i) within 1.5 r_min, whose inward radial part moves a sample across the sphere: over one orbit of
  # this scenario without a margin at most 77 mm (57 mm inward; the true angular rate swings by 2 e n about
  # HCW's n), which put a sample 7.5 mm inside r_min.  100 mm is 1.75 times the inward part
  # (docs/orbital_truth.md: the three-orbit values and their command).
  keep_out_margin_km: 1.0e-04
