"""The Drake systems of the loop: the plant, the sensor, the estimator, the faults and the MPC controller."""
