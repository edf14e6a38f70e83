# camera.yaml with 26 points spread over the cube's faces (one incident face each) instead of the 8 corners:
# the coverage scenario of issue 17 (docs/coverage.md).  A +-z face point is in sight only from more than
# 30 deg above or below the orbit plane (the 60 deg emission gate), where the corners' run never goes.
# Every field not given keeps paper.yaml's value; the ones given say why.
duration_orbits: 2.0                 # t_f [T]: every point is to be seen within two orbits
target:
  points: face_points
  num_face_points: 26                 # points on the faces (cube_face_points, a Fibonacci lattice)
sensor:
  self_occlusion: true
  max_emission_angle_deg: 60.0       # theta_view [deg]
  noise_model: range_bearing
  range_variance_scale: 1.0e-03      # zeta_r [-]
  cross_range_variance_scale: 1.0e-05  # zeta_c [-]
  min_variance_km2: 1.0e-08          # eps [km^2]
mpc:
  # Gamma_f [km^2] bounds the trace summed over the points (eq. 33): camera.yaml's 5e-6 km^2 for 8 corners
  # times 26/8 keeps the per-point share (6.25e-7 km^2) and so the soft bound's slack, the cost's scale
  # 1 / (S Gamma_f) and the sim's 10 Gamma_f inspection test mean per point what they mean for the corners.
  # S stays camera.yaml's 10 per km^2: it weighs each point's trace, so a point is worth what a corner is.
  terminal_covariance_trace_km2: 1.625e-05
  terminal_covariance_bound: soft
  terminal_slack_weight: 1000.0      # rho_s [-]
  visibility_smoothing: 0.05         # delta [-]
  keep_out_between_samples: 14       # K
  seek_hidden_points: true           # a second solve toward the worst point when it is out of sight
  # The coverage setting.  "weighted" is the Kalman update with V / gamma, whose information gamma / V has
  # no bound: a point out of sight (gamma ~ 1e-5) under the camera's small cross-range variance is
  # predicted to lose most of its prior trace in one step, so each plan credits its first stage with
  # points it cannot see and puts the view stages ahead, where the receding horizon never arrives (and
  # the seek, which fires only for a point no stage of the plan sees, does not fire).  "expected" removes
  # at most the share gamma of P: an unseen point stays uncertain in the prediction until it is in view.
  visibility_update: expected
