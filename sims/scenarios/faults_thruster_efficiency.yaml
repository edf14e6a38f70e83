# paper.yaml with every thruster at half its commanded thrust (eta = 0.5), unknown to the controller.
faults:
  thruster_efficiency: 0.5
mpc:
  keep_out_between_samples: 4              # K: r_min at 4 sub-samples per dt too, as in every scenario but paper.yaml
