# paper.yaml (with the keep-out between samples of every new scenario), but the target's
# points take the random walk the filter assumes (eq. 12,
# q = W = 1e-6 km^2 per step): the truth then has the process noise the filter models.
sensor:
  point_random_walk_km2: 1.0e-06
mpc:
  keep_out_between_samples: 4              # K: r_min at 4 sub-samples per dt too, as in every scenario but paper.yaml
