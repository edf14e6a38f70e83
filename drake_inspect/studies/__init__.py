"""Studies over many runs: the sweep runner, the feasibility mesh, the Monte Carlo and the benchmark."""
