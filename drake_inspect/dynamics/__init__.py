"""The agent's relative motion: HCW matrices and the one zero-order-hold propagator (numpy kernels)."""
