"""The one zero-order-hold propagator of HCW: a horizon's samples, held-thrust sub-steps, dense arcs.

Every consumer that moves a state under piecewise-constant thrust calls this module: the MPC's guesses
and plans (:func:`stacked_propagation`), its keep-out rows between samples and its coast rows
(:func:`sub_step_position_maps`), and the continuous trajectory of a run or a plan between its samples
(:func:`dense_trajectory`).  All are exact: powers of the ZOH step of
:func:`~drake_inspect.dynamics.hcw.discretize_hcw`.
"""

import numpy as np

from drake_inspect.dynamics.hcw import HcwPlantParams, discretize_hcw


def stacked_propagation(A: np.ndarray, B: np.ndarray, N: int) -> tuple[np.ndarray, np.ndarray]:
    """(F, G) with [x_0; ...; x_N] = F x_0 + G [beta_0; ...; beta_{N-1}] for x' = A x + B beta."""
    powers = [np.eye(A.shape[0])]
    for _ in range(N):
        powers.append(A @ powers[-1])
    n, m = B.shape
    forced = np.zeros(((N + 1) * n, N * m))
    for k in range(1, N + 1):
        for j in range(k):
            forced[k * n : (k + 1) * n, j * m : (j + 1) * m] = powers[k - 1 - j] @ B
    return np.vstack(powers), forced


def sub_step_position_maps(plant: HcwPlantParams, step_s: float, count: int) -> np.ndarray:
    """(count, 3, 9): r(t + j h) = maps[j - 1] @ [x(t); beta], j = 1..count, h = ``step_s``, thrust beta held (ZOH).

    Exact: powers of the ZOH step of :func:`discretize_hcw`, x(t + j h) = A_h^j x(t) +
    (sum_{i<j} A_h^i) B_h beta.  Columns 0-5 alone are the zero-thrust drift.
    """
    A_h, B_h = discretize_hcw(plant, step_s)
    transition, forced, maps = np.eye(6), np.zeros((6, 3)), []
    for _ in range(count):
        forced = A_h @ forced + B_h
        transition = A_h @ transition
        maps.append(np.hstack([transition[:3], forced[:3]]))
    return np.array(maps).reshape(count, 3, 9)


def dense_trajectory(
    plant: HcwPlantParams,
    time_step_s: float,
    times_s: np.ndarray,
    states: np.ndarray,
    thrust_N: np.ndarray,
    end_time_s: float,
    substeps: int = 60,
) -> tuple[np.ndarray, np.ndarray]:
    """(times (K,) s, positions (K, 3) km) between samples: each x(t_i) under its held thrust, every dt / substeps.

    Arc i runs from t_i to t_{i+1} (the last one to ``end_time_s``, which it includes), sampled by
    :func:`sub_step_position_maps` of h = dt / substeps (1 s at dt = 60 s by default).
    """
    arcs = dense_arcs(time_step_s, times_s, end_time_s, substeps)
    counts = [len(arc) for arc in arcs]
    h = time_step_s / substeps
    maps = sub_step_position_maps(plant, h, max(counts) - 1) if max(counts) > 1 else np.zeros((0, 3, 9))
    dense_r = []
    for x, u, count in zip(np.asarray(states, float), np.asarray(thrust_N, float), counts):
        dense_r.append(np.vstack([x[:3], maps[: count - 1] @ np.concatenate([x, u])]))
    return np.concatenate(arcs), np.vstack(dense_r)


def dense_arcs(time_step_s: float, times_s: np.ndarray, end_time_s: float, substeps: int = 60) -> list[np.ndarray]:
    """The times (s) of each arc of :func:`dense_trajectory`: t_i + j h, h = dt / substeps, up to t_{i+1}.

    Arc i stops before t_{i+1}; the last one runs to ``end_time_s`` and includes it.  The one grid of a
    run's continuous trajectory, whichever plant it comes from.
    """
    h = time_step_s / substeps
    times_s = np.asarray(times_s, dtype=float)
    ends = np.append(times_s[1:], end_time_s)
    counts = np.floor((ends - times_s) / h + 1e-9).astype(int)
    counts[-1] += 1  # the last arc includes its end
    return [t + h * np.arange(count) for t, count in zip(times_s, counts)]
