"""An independent numpy propagation of the smooth model, shared by the full-block and literal tests."""

import numpy as np


def numpy_propagation(model, blocks, positions, start_time_s, dt, w, delta, update="weighted"):
    """The smooth model's prediction in information form, written out: (P-^-1 + gamma V^-1)^-1 ("weighted").

    "expected": (1 - gamma) P- + gamma (P-^-1 + V^-1)^-1, the measured and unmeasured posteriors mixed.
    """
    A = model.target.step_rotation(dt)
    traces, P = [np.trace(blocks, axis1=1, axis2=2).sum()], blocks
    for k, r in enumerate(positions, start=1):
        t = start_time_s + k * dt
        V = model.noise_covariance(r, model.target.points_km(t))
        gamma = model.visibility_weight(r, t, delta)
        prior = np.einsum("ab,jbc,dc->jad", A, P, A) + w * np.eye(3)
        if update == "expected":
            measured = np.linalg.inv(np.linalg.inv(prior) + np.linalg.inv(V))
            P = (1 - gamma[:, None, None]) * prior + gamma[:, None, None] * measured
        else:
            P = np.linalg.inv(np.linalg.inv(prior) + gamma[:, None, None] * np.linalg.inv(V))
        traces.append(np.trace(P, axis1=1, axis2=2).sum())
    return np.array(traces)
