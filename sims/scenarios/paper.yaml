# The paper's Table 1 scenario, every field present.  Units: km, km/s, s, N.
# Copy this file and change any value; a field left out keeps this default,
# an unknown or misspelled field is an error.

time_step_s: 60.0            # dt [s]: discretization step, sensor and MPC period
duration_orbits: 1.0         # t_f in target orbital periods T = 2 pi / n (5553.5 s)
# x(t_0) [km, km, km, km/s, km/s, km/s]: the NMC with b = 0.5 km, phi = 0,
# velocities with the unrounded n = 1.1314e-3 rad/s.
initial_state: [0.0, 1.0, 0.0, 0.0005657004776628542, 0.0, 0.00011314009553257084]
plant:
  model: hcw                                     # truth: hcw (the MPC's own model) | two_body | j2 (OrbitalPlant)
  gravitational_parameter_km3_s2: 398600.4418   # mu [km^3/s^2]
  semi_major_axis_km: 6778.0                     # a [km] (HCW: the circular orbit radius, n = sqrt(mu / a^3))
  agent_mass_kg: 50.0                            # m [kg]
  eccentricity: 0.0                              # e [-] (two_body, j2 only)
  inclination_deg: 51.6                          # i [deg] (two_body, j2 only)
  raan_deg: 0.0                                  # Omega [deg] (two_body, j2 only)
  argument_of_perigee_deg: 0.0                   # omega [deg] (two_body, j2 only)
  true_anomaly_deg: 0.0                          # nu_0 [deg] at t = 0 (two_body, j2 only)
sensor:
  cube_side_length_km: 0.001       # d [km]: 1 m cube, points of interest at its corners
  noise_model: isotropic           # isotropic (eq. 16) | range_bearing
  variance_distance_scale: 1.0e-05 # zeta [-]: isotropic V = (zeta |r|^2 + eps) I
  min_variance_km2: 1.0e-08        # eps [km^2]: variance floor of every noise model
  range_variance_scale: 1.0e-03    # zeta_r [-]: range_bearing sigma_r^2 = zeta_r rho^2 + eps (unused here)
  cross_range_variance_scale: 1.0e-05  # zeta_c [-]: range_bearing sigma_c^2 = zeta_c rho^2 + eps (unused here)
  self_occlusion: false            # gate: a face is seen iff n_f . u > cos(theta_view)
  max_emission_angle_deg: 60.0     # theta_view [deg]
  illumination: false              # gate: a face is lit iff n_f . s > cos(theta_sun)
  max_sun_incidence_deg: 60.0      # theta_sun [deg]
  field_of_view: false             # gate: b . (-u) > cos(theta_fov), b = -r/|r|
  field_of_view_half_angle_deg: 15.0   # theta_fov [deg]
  sun_exclusion: false             # gate (whole camera): b . s < cos(theta_excl)
  sun_exclusion_angle_deg: 30.0    # theta_excl [deg]
  sun_initial_angle_deg: 0.0       # theta_0 [deg]: s(t) azimuth theta = theta_0 + n t
  sun_elevation_deg: 0.0           # beta [deg]: sun elevation above the orbit plane
  shadow_model: none               # Earth's shadow: none | cylindrical | conical (needs illumination: true)
  noise_seed: 0                    # measurement noise seed
  point_random_walk_km2: 0.0       # q [km^2/step]: random walk of the true points (0: rigid target)
target:
  points: corners                  # corners (8, 3 faces each) | face_points
  num_face_points: 26              # points on the faces, for points = face_points
  spin_axis: [0.0, 0.0, 1.0]       # k, LVLH: the fixed axis the target spins about
  spin_rate_deg_s: 0.0             # omega [deg/s] (0: the paper's fixed target)
estimator:
  initial_covariance_km2:          # P(t_0) per point [km^2] (I_24 overall)
  - [1.0, 0.0, 0.0]
  - [0.0, 1.0, 0.0]
  - [0.0, 0.0, 1.0]
  process_noise_km2: 1.0e-06       # W = w I [km^2]
mpc:
  horizon_steps: 8                         # N [steps]
  control_weight_per_kN2: 1.0              # R = r I_3, thrust in kN (1e6 = "I_3 per N^2")
  covariance_weight_per_km2: 10.0          # S [1/km^2]
  min_distance_km: 0.05                    # r_min [km]
  max_terminal_distance_km: 1.5            # r_max [km]
  max_thrust_N: 1.0                        # u_max [N], per axis
  terminal_covariance_trace_km2: 5.0e-06   # Gamma_f [km^2]
  solver: snopt                            # snopt | ipopt
  max_iterations: 200                      # major / outer iterations
  constraint_tolerance: 1.0e-06            # on the scaled constraints
  optimality_tolerance: 1.0e-06            # SNOPT major optimality tolerance
  ipopt_tolerance: 1.0e-08                 # IPOPT tol
  snopt_hessian_frequency: 0               # SNOPT Hessian frequency (0: never reset, SNOPT's default)
  keep_out_between_samples: 0              # K: r_min also at K sub-samples per dt (0: the paper, samples only)
  passive_safety_horizon_s: 0.0            # T_p [s]: zero-thrust drift from each planned state outside r_min (0: off)
  keep_out_margin_km: 0.0                  # delta_r [km]: the controller plans with r_min + delta_r (0: the paper)
  visibility_smoothing: 0.05               # delta [-]: a 60 deg gate's width, others scaled to their angle (no gates here)
  visibility_smoothing_side: centred       # centred: sig(m / delta_g) | one_sided: smoothstep, <= the hard gate
  visibility_update: weighted              # weighted: P+ = (P-^-1 + gamma V^-1)^-1 | expected (conservative)
  seek_hidden_points: false                # true: a second solve toward a hidden worst point (full blocks)
  predict_shadow: true                     # false: the prediction ignores Earth's shadow (an ablation)
  terminal_covariance_bound: hard          # hard (eq. 33, the paper) | soft: <= Gamma_f (1 + sigma)
  terminal_slack_weight: 1000.0            # rho_s [-]: S Gamma_f rho_s sigma in J (soft only)
  terminal_set: paper                      # paper (eqs. 26, 33) | nmt: alpha_N on a drift-free orbit in [r_min, r_max]
faults:                                    # none in the paper
  measurement_dropout_probability: 0.0     # p: each sample (all points) lost with this probability
  thruster_efficiency: 1.0                 # eta [-]: applied thrust eta u, unknown to the controller
  dead_thruster_axes: []                   # e.g. [z]: axes whose thruster gives no thrust
  navigation_position_sigma_km: 0.0        # sigma_r [km]: navigation error per position component
  navigation_velocity_sigma_km_s: 0.0      # sigma_v [km/s]: navigation error per velocity component
  seed: 0                                  # seed of the dropout and navigation draws
dispersion:                                # none in the paper
  initial_position_sigma_km: 0.0           # [km] per component of x(t_0)
  initial_velocity_sigma_km_s: 0.0         # [km/s] per component of x(t_0)
  initial_estimate_from_prior: false       # true: estimate(t_0) ~ N(truth, P(t_0))
  seed: 0                                  # seed of both draws
