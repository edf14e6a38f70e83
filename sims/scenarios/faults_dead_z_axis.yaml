# paper.yaml with the cross-track (z) thruster dead, unknown to the controller.
faults:
  dead_thruster_axes: [z]
mpc:
  keep_out_between_samples: 4              # K: r_min at 4 sub-samples per dt too, as in every scenario but paper.yaml
