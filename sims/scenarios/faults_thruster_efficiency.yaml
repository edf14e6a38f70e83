# paper.yaml with every thruster at half its commanded thrust (eta = 0.5), unknown to the controller.
faults:
  thruster_efficiency: 0.5
