# paper.yaml with self-occlusion: a corner is seen only through one of its three faces, within
# 60 deg of that face's normal (from far along +x only the four x = +d/2 corners are seen).
# Isotropic noise (eq. 16), every other gate off.  The terminal covariance bound is soft: the
# hidden side cannot always be reached within N dt.  Every other field keeps paper.yaml's value.
sensor:
  self_occlusion: true
  max_emission_angle_deg: 60.0       # theta_view [deg]
mpc:
  terminal_covariance_bound: soft    # tr(Gamma_N) <= Gamma_f (1 + sigma), S Gamma_f rho_s sigma in J
  terminal_slack_weight: 1000.0      # rho_s [-]
  visibility_smoothing: 0.05         # delta [-]: a 60 deg gate's width, each gate's scaled to its angle
  keep_out_between_samples: 14       # K: r_min at 14 sub-samples per dt too (every 4 s)
  seek_hidden_points: true           # a second solve toward the worst point when it is out of sight
