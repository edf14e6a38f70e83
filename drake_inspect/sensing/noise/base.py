"""What a noise model provides: its covariance, the covariance's gradient and its inverse in range."""

from collections.abc import Callable
from typing import NamedTuple

import numpy as np


class NoiseModel(NamedTuple):
    """One noise model's functions; ``model`` is the calling MeasurementModel (its ``sensor`` the parameters).

    covariance(model, position_km (..., 3), relative_km (..., a, 3)) -> V_j, (..., a, 3, 3) km^2, with l_j =
    r - p_j the relative positions; gradient(model, position_km, relative_km) -> dV_j/dr_i, (..., a, 3, 3, 3)
    km^2/km (last axis i); distance_for_variance(model, variance_km2) -> the distance |r| (km) inside which
    every eigenvalue of every V_j is at most ``variance_km2`` (ranges to the points taken as |r|): inf or 0
    where none bounds it.
    """

    covariance: Callable
    gradient: Callable
    distance_for_variance: Callable


def distance_for_scaled_variance(scale: float, floor_km2: float, variance_km2: float) -> float:
    """The distance at which scale d^2 + floor reaches ``variance_km2`` (km): inf or 0 where none does."""
    slack = variance_km2 - floor_km2
    if scale > 0:
        return float(np.sqrt(max(slack, 0.0) / scale))
    return np.inf if slack > 0 else 0.0
