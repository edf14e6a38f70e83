"""Kalman-filter covariance kernels shared by the estimator, the MPC and the tests.

The target's points are estimated independently (A_theta = I, C = I, and W, V
block diagonal), so the 3a x 3a covariance is block diagonal and is stored as
``a`` blocks of 3x3, shape (a, 3, 3).  Vector layout on ports: the blocks
flattened in order, each row-major, so point j occupies entries
[9j, 9j + 9).
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from drake_inspect.validation import require_choice


def blocks_to_vector(covariance_blocks: np.ndarray) -> np.ndarray:
    """(a, 3, 3) blocks -> 9a vector, each block row-major."""
    return np.asarray(covariance_blocks, dtype=float).reshape(-1)


def vector_to_blocks(covariance_vector: np.ndarray) -> np.ndarray:
    """9a vector -> (a, 3, 3) blocks; inverse of :func:`blocks_to_vector`."""
    vector = np.asarray(covariance_vector, dtype=float)
    if vector.size % 9 != 0:
        raise ValueError(f"covariance vector of size {vector.size} is not a multiple of 9")
    return vector.reshape(-1, 3, 3)


def block_traces(covariance_vectors: np.ndarray) -> np.ndarray:
    """(..., 9a) vectors of row-major 3x3 blocks -> (..., a): each block's trace, tr P_j."""
    vectors = np.asarray(covariance_vectors, dtype=float)
    if vectors.shape[-1] % 9 != 0:
        raise ValueError(f"covariance vectors of length {vectors.shape[-1]} are not a multiple of 9")
    return np.trace(vectors.reshape(*vectors.shape[:-1], -1, 3, 3), axis1=-2, axis2=-1)


_IDENTITY = np.eye(3)


def predict(P: np.ndarray, process_noise_km2: float, rotation: np.ndarray | None = None) -> np.ndarray:
    """A priori covariance, eq. 18: P- = A_theta P+ A_theta^T + W, W = w I (A_theta = I if ``rotation`` is None)."""
    if rotation is not None:
        P = rotation @ P @ rotation.T
    return P + process_noise_km2 * _IDENTITY


def _as_noise(measurement_noise_km2) -> np.ndarray | float:
    # V given as v (V = v I) or as blocks (..., 3, 3).
    return measurement_noise_km2 if np.ndim(measurement_noise_km2) == 0 else np.asarray(measurement_noise_km2, float)


def _noise_matrix(measurement_noise_km2):
    return measurement_noise_km2 * _IDENTITY if np.ndim(measurement_noise_km2) == 0 else measurement_noise_km2


def kalman_gain(P_prior: np.ndarray, measurement_noise_km2) -> np.ndarray:
    """K = P- (P- + V)^-1, eq. 19 with C = I, on stacked blocks (..., 3, 3); V = v I for a scalar v, else blocks.

    P- and P- + V are symmetric, so K = ((P- + V)^-1 P-)^T: one solve, no inverse.
    """
    return np.linalg.solve(P_prior + _noise_matrix(_as_noise(measurement_noise_km2)), P_prior).swapaxes(-1, -2)


def is_diagonal(covariance_blocks: np.ndarray) -> bool:
    """True if every 3x3 block is exactly diagonal (the paper's filter keeps them so)."""
    blocks = np.asarray(covariance_blocks)
    return np.count_nonzero(blocks) == np.count_nonzero(np.diagonal(blocks, axis1=-2, axis2=-1))


def diagonal_joseph_update(
    prior_variances: np.ndarray, measurement_variance_km2: float
) -> tuple[np.ndarray, np.ndarray]:
    """:func:`joseph_update` for diagonal blocks, given and returned as their diagonals (..., 3).

    With P- and V diagonal every product in eqs. 19 and 21 is diagonal, so the
    Joseph form holds entry by entry: k = p / (p + v), p+ = (1 - k)^2 p + k^2 v.
    """
    gain = prior_variances / (prior_variances + measurement_variance_km2)
    # Products in the order the matrix form takes them, so the two forms agree to an ulp.
    posterior = (1.0 - gain) * prior_variances * (1.0 - gain) + measurement_variance_km2 * (gain * gain)
    return gain, posterior


def joseph_update(P_prior: np.ndarray, measurement_noise_km2) -> tuple[np.ndarray, np.ndarray]:
    """Kalman gain and Joseph-form a posteriori covariance, eqs. 19 and 21 (C = I).

    P+ = (I - K) P- (I - K)^T + K V K^T, with V = v I for a scalar v or full
    blocks V_j (..., 3, 3).  Works on stacked blocks (..., 3, 3).
    """
    V = _as_noise(measurement_noise_km2)
    scalar = np.ndim(V) == 0
    if scalar and is_diagonal(P_prior):
        # A fifth of the cost of the matrix form, which numpy's per-call overhead dominates at 3x3.
        gain, posterior = diagonal_joseph_update(np.diagonal(P_prior, axis1=-2, axis2=-1), V)
        return _diagonal_blocks(gain), _diagonal_blocks(posterior)
    K = kalman_gain(P_prior, V)
    I_minus_K = _IDENTITY - K
    noise_term = V * (K @ K.swapaxes(-1, -2)) if scalar else K @ V @ K.swapaxes(-1, -2)
    P_post = I_minus_K @ P_prior @ I_minus_K.swapaxes(-1, -2) + noise_term
    # Symmetrize: the Joseph form is symmetric in exact arithmetic only.
    return K, 0.5 * (P_post + P_post.swapaxes(-1, -2))


def _diagonal_blocks(diagonals: np.ndarray) -> np.ndarray:
    blocks = np.zeros(diagonals.shape + (3,))
    np.einsum("...ii->...i", blocks)[...] = diagonals
    return blocks


class SmoothUpdateDerivatives(NamedTuple):
    """The differential of a smooth update (:func:`smooth_update_gain`) at one P-, V, gamma.

    d P+ = share T dP- T^T + (1 - share) dP- + sum_i by_position[..., i] dr_i.
    """

    congruence: np.ndarray  # T (..., 3, 3): (I - gamma X)^T ("weighted"), (I - X)^T ("expected")
    share: np.ndarray  # (...,): 1 ("weighted"), gamma ("expected")
    by_position: np.ndarray  # (..., 3, 3, 3) km^2/km: -d gamma_i D + gamma X^T dV_i X, the last axis i


def smooth_update_gain(P_prior: np.ndarray, measurement_noise_km2, weight, update: str = "weighted"):
    """(P+, X) of the MPC's smooth update with weight gamma (...,) in [0, 1] on blocks (..., 3, 3).

    "weighted": P+ = P- - gamma P- X, X = (gamma P- + V)^-1 P-, i.e. (P-^-1 + gamma V^-1)^-1
    (Woodbury), the Kalman update with V / gamma.  "expected": X = (P- + V)^-1 P-, i.e.
    (1 - gamma) P- + gamma P_KF, the expected posterior of a measurement taken with probability
    gamma (the intermittent-observation Kalman filter, Sinopoli et al., IEEE TAC 2004); it is the
    chord of the convex curve "weighted" follows between the same ends, so never below it.  Both
    are the Kalman update at gamma = 1 and no update at gamma = 0.
    """
    require_choice("update", update, ("weighted", "expected"))
    gamma = np.asarray(weight, dtype=float)[..., None, None]
    V = _noise_matrix(_as_noise(measurement_noise_km2))
    # Both symmetric, so P- (c P- + V)^-1 P- = P- X by one solve.
    X = np.linalg.solve((gamma if update == "weighted" else 1.0) * P_prior + V, P_prior)
    P_post = P_prior - gamma * (P_prior @ X)
    return 0.5 * (P_post + P_post.swapaxes(-1, -2)), X


def smooth_update_derivatives(
    P_prior: np.ndarray,
    gain: np.ndarray,
    noise: np.ndarray,
    noise_gradient: np.ndarray,
    weight: np.ndarray,
    weight_gradient: np.ndarray,
    update: str = "weighted",
) -> SmoothUpdateDerivatives:
    """The differential of :func:`smooth_update_gain` at P-, X = ``gain``, V (..., 3, 3), dV/dr (..., 3, 3, 3),
    gamma (...,) and d gamma/dr (..., 3).

    With D = X^T V X ("weighted") or P- X ("expected"), the derivative of P+ with respect to gamma is -D.
    """
    require_choice("update", update, ("weighted", "expected"))
    gamma = np.asarray(weight, dtype=float)
    X, XT = gain, gain.swapaxes(-1, -2)
    if update == "weighted":
        congruence = (_IDENTITY - gamma[..., None, None] * X).swapaxes(-1, -2)
        share, by_weight = np.ones_like(gamma), XT @ noise @ X
    else:
        congruence = (_IDENTITY - X).swapaxes(-1, -2)
        share, by_weight = gamma, P_prior @ X
    by_noise = XT[..., None, :, :] @ np.moveaxis(noise_gradient, -1, -3) @ X[..., None, :, :]  # (..., i, 3, 3)
    by_position = (
        gamma[..., None, None, None] * np.moveaxis(by_noise, -3, -1)
        - by_weight[..., None] * np.asarray(weight_gradient)[..., None, None, :]
    )
    return SmoothUpdateDerivatives(congruence, share, by_position)


def weighted_update(P_prior: np.ndarray, measurement_noise_km2, weight) -> np.ndarray:
    """The MPC's default smooth update P+ = P- - gamma P- (gamma P- + V)^-1 P- (:func:`smooth_update_gain`)."""
    return smooth_update_gain(P_prior, measurement_noise_km2, weight, "weighted")[0]


def expected_update(P_prior: np.ndarray, measurement_noise_km2, weight) -> np.ndarray:
    """The conservative smooth update P+ = P- - gamma P- (P- + V)^-1 P- (:func:`smooth_update_gain`)."""
    return smooth_update_gain(P_prior, measurement_noise_km2, weight, "expected")[0]


#: mpc.visibility_update -> the MPC's smooth update with the visibility weight gamma.
SMOOTH_UPDATES = {"weighted": weighted_update, "expected": expected_update}


def simple_update(P_prior: np.ndarray, measurement_variance_km2: float) -> np.ndarray:
    """The textbook form P+ = (I - K) P-, equal to Joseph's for the optimal gain."""
    return (_IDENTITY - kalman_gain(P_prior, measurement_variance_km2)) @ P_prior


def covariance_step(P: np.ndarray, process_noise_km2: float, measurement_variance_km2: float) -> np.ndarray:
    """The covariance map F of eq. 32: predict, then Joseph-update with V = v I."""
    return joseph_update(predict(P, process_noise_km2), measurement_variance_km2)[1]


def variance_step(variance_km2, process_noise_km2: float, measurement_variance_km2):
    """F restricted to one eigen-direction: (lam + w) v / (lam + w + v).

    With W = w I and V = v I the map keeps every block's eigenvectors and moves
    each eigenvalue by this scalar recursion, which the MPC exploits.
    """
    prior = variance_km2 + process_noise_km2
    return prior * measurement_variance_km2 / (prior + measurement_variance_km2)


def covariance_traces(
    covariance_blocks: np.ndarray, process_noise_km2: float, measurement_variances_km2: np.ndarray
) -> np.ndarray:
    """tr(P) of the blocks (a, 3, 3), then after each step of F (eq. 32) with the given v's: (len(v) + 1,) km^2."""
    blocks = np.asarray(covariance_blocks, dtype=float).reshape(-1, 3, 3)
    if is_diagonal(blocks):
        # Diagonal blocks stay diagonal under F, and each diagonal entry follows the
        # scalar map; stepping the entries skips building blocks (a fifth of the cost).
        steps = np.empty((len(measurement_variances_km2) + 1, 3 * len(blocks)))
        steps[0] = np.diagonal(blocks, axis1=1, axis2=2).ravel()
        for k, v in enumerate(measurement_variances_km2):
            steps[k + 1] = variance_step(steps[k], process_noise_km2, v)
        return steps.sum(axis=1)
    traces = [np.trace(blocks, axis1=1, axis2=2).sum()]
    for v in measurement_variances_km2:
        blocks = covariance_step(blocks, process_noise_km2, v)
        traces.append(np.trace(blocks, axis1=1, axis2=2).sum())
    return np.array(traces)


def normalized_estimation_error_squared(errors_km: np.ndarray, covariance_blocks: np.ndarray) -> np.ndarray:
    """NEES e^T P^-1 e of each point, for errors (..., 3) km and their blocks (..., 3, 3) km^2: shape (...).

    With a consistent filter each value is chi-square with 3 degrees of freedom (mean 3).
    A solve per block, no inverse: the blocks span eight orders of magnitude.
    """
    errors = np.asarray(errors_km, dtype=float)
    solved = np.linalg.solve(np.asarray(covariance_blocks, dtype=float), errors[..., None])[..., 0]
    return np.einsum("...i,...i->...", errors, solved)


def error_covariance_step(
    error_covariance: np.ndarray,
    gain: np.ndarray,
    truth_process_noise_km2: float,
    measurement_noise_km2,
) -> np.ndarray:
    """The true error covariance after one step of a filter with ``gain``, on blocks (..., 3, 3), km^2.

    e- = e + w_truth, e+ = (I - K) e- + K v:  Sigma+ = (I - K)(Sigma + q I)(I - K)^T + K V K^T,
    with q the truth's own random walk (0 for a rigid target), whatever W the filter assumes, and
    V = v I for a scalar v, else blocks.  Where the filter's model is the truth's (q = w), Sigma
    equals the filter's P.
    """
    I_minus_K = _IDENTITY - gain
    prior = error_covariance + truth_process_noise_km2 * _IDENTITY
    V = _noise_matrix(_as_noise(measurement_noise_km2))
    posterior = I_minus_K @ prior @ I_minus_K.swapaxes(-1, -2) + gain @ V @ gain.swapaxes(-1, -2)
    return 0.5 * (posterior + posterior.swapaxes(-1, -2))
