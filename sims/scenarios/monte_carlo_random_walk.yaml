# paper.yaml, but the target's points take the random walk the filter assumes (eq. 12,
# q = W = 1e-6 km^2 per step): the truth then has the process noise the filter models.
sensor:
  point_random_walk_km2: 1.0e-06
