"""The target's pose and the sun at one instant, and the vector helper the noise models and gates share."""

from typing import NamedTuple

import numpy as np


class Geometry(NamedTuple):
    """The target's pose and the sun at one instant, LVLH (stacked over times where batched)."""

    points: np.ndarray  # (a, 3) km
    normals: np.ndarray  # (a, F, 3) unit incident-face normals
    sun: np.ndarray  # (3,) unit
    # 1.0 where the target sees the sun, 0.0 in Earth's shadow (sensing.sunlight): the illumination gate's
    # off-switch, a function of time alone.  A float, (T,) where stacked.
    sunlit: float | np.ndarray = 1.0


def squared_norm(vector):
    """x^2 + y^2 + z^2 of the last axis: floats (..., 3) or a symbolic 3-vector."""
    if vector.dtype == object:
        # Entry by entry: numpy ufuncs on object arrays would report stale floating-point flags.
        return vector[0] * vector[0] + vector[1] * vector[1] + vector[2] * vector[2]
    return vector[..., 0] * vector[..., 0] + vector[..., 1] * vector[..., 1] + vector[..., 2] * vector[..., 2]
