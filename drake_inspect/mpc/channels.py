"""The eigenvalue channels: where they are exact, the covariance reduces to distinct eigenvalues and counts.

With A_theta = C = I, W = w I and V = v I, the covariance map F of eq. 32 keeps
every 3x3 block's eigenvectors and moves each eigenvalue lam by the scalar
recursion lam' = (lam + w) v / (lam + w + v) (see
:func:`drake_inspect.estimation.kalman.variance_step`).  tr(Gamma_k) is the sum of the
eigenvalues, so the trace along the horizon, hence cost and terminal
constraint, depends only on the distinct eigenvalues of P(t_i) and how often
each occurs.  Eigenvalues that are equal stay equal; the paper's P(t_0) = I_24
is one such "channel" of multiplicity 24.
"""

import numpy as np

from drake_inspect.estimation.kalman import is_diagonal

#: Eigenvalues closer than this (relative) share a channel.
_CHANNEL_RELATIVE_TOLERANCE = 1e-9


def covariance_channels(covariance_blocks: np.ndarray, num_channels: int) -> tuple[np.ndarray, np.ndarray]:
    """Distinct eigenvalues of the blocks (km^2) and their multiplicities.

    Returns (variances, multiplicities), both of size ``num_channels``; unused
    channels get multiplicity 0.  Raises ValueError if there are more distinct
    eigenvalues than channels.
    """
    blocks = np.asarray(covariance_blocks, dtype=float).reshape(-1, 3, 3)
    if is_diagonal(blocks):
        # Diagonal blocks (the paper's filter keeps them so): their eigenvalues
        # are the diagonal, exactly as eigvalsh returns them, at a fraction of the cost.
        eigenvalues = np.diagonal(blocks, axis1=1, axis2=2).ravel()
    else:
        eigenvalues = np.linalg.eigvalsh(0.5 * (blocks + blocks.swapaxes(1, 2))).ravel()
    low, high = eigenvalues.min(), eigenvalues.max()
    if not (np.isfinite(high) and low > 0):
        raise ValueError("covariance must be finite and positive definite")
    if high - low <= _CHANNEL_RELATIVE_TOLERANCE * low:
        # The paper's case, once per solve: one eigenvalue, one channel.
        variances, multiplicities = np.full(num_channels, eigenvalues.sum() / eigenvalues.size), np.zeros(num_channels)
        multiplicities[0] = eigenvalues.size
        return variances, multiplicities
    eigenvalues = np.sort(eigenvalues)
    boundaries = np.flatnonzero(np.diff(eigenvalues) > _CHANNEL_RELATIVE_TOLERANCE * eigenvalues[1:]) + 1
    groups = np.split(eigenvalues, boundaries)
    if len(groups) > num_channels:
        raise ValueError(
            f"covariance has {len(groups)} distinct eigenvalues but the MPC program was built for "
            f"{num_channels} covariance channel(s); build it with covariance_channels >= {len(groups)}"
        )
    variances = np.full(num_channels, groups[-1].mean())
    multiplicities = np.zeros(num_channels)
    for c, group in enumerate(groups):
        variances[c] = group.mean()
        multiplicities[c] = group.size
    return variances, multiplicities


def channels_needed(covariance_blocks: np.ndarray) -> int:
    """How many covariance channels a program needs for a run starting from these blocks.

    Equal eigenvalues evolve identically and distinct ones stay distinct, so
    the distinct eigenvalues of P(t_0) are all the channels the whole run needs.
    """
    _, multiplicities = covariance_channels(covariance_blocks, 3 * len(np.asarray(covariance_blocks).reshape(-1, 3, 3)))
    return int(np.count_nonzero(multiplicities))
