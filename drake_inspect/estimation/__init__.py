"""The filter's kernels and parameters: Kalman updates on 3x3 blocks, the smooth updates the MPC predicts with,
NEES and its chi-square band."""
