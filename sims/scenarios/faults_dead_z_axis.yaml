# paper.yaml with the cross-track (z) thruster dead, unknown to the controller.
faults:
  dead_thruster_axes: [z]
