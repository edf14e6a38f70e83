# paper.yaml with navigation error: the controller sees the agent's state plus
# N(0, (1 m)^2) per position and N(0, (1 mm/s)^2) per velocity component, drawn per sample.
faults:
  navigation_position_sigma_km: 1.0e-3
  navigation_velocity_sigma_km_s: 1.0e-6
  seed: 0
