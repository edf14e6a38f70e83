"""The closed loop: the diagram, its simulation and its outputs."""
