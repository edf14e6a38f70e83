"""The rules every parameter dataclass is checked against, in one place.

Each helper raises ``ValueError`` whose message starts with the dotted field
name and states the rule, so that a bad scenario file can be fixed from the
message alone.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np


def require_finite(name: str, value: float) -> None:
    if not math.isfinite(value):
        raise ValueError(f"{name} must be finite, got {value!r}")


def require_positive(name: str, value: float) -> None:
    require_finite(name, value)
    if value <= 0:
        raise ValueError(f"{name} must be > 0, got {value!r}")


def require_non_negative(name: str, value: float) -> None:
    require_finite(name, value)
    if value < 0:
        raise ValueError(f"{name} must be >= 0, got {value!r}")


def require_probability(name: str, value: float) -> None:
    require_finite(name, value)
    if not 0 <= value <= 1:
        raise ValueError(f"{name} must be in [0, 1], got {value!r}")


def require_positive_int(name: str, value: int) -> None:
    if isinstance(value, bool) or not isinstance(value, int) or value < 1:
        raise ValueError(f"{name} must be an integer >= 1, got {value!r}")


def require_less(name_low: str, low: float, name_high: str, high: float) -> None:
    if not low < high:
        raise ValueError(f"{name_low} must be < {name_high}, got {low!r} >= {high!r}")


def require_choice(name: str, value: str, choices: Sequence[str]) -> None:
    if value not in choices:
        raise ValueError(f"{name} must be one of {list(choices)}, got {value!r}")


def require_vector(name: str, value: Sequence[float], size: int) -> np.ndarray:
    array = np.asarray(value, dtype=float)
    if array.shape != (size,):
        raise ValueError(f"{name} must have {size} entries, got shape {array.shape}")
    if not np.all(np.isfinite(array)):
        raise ValueError(f"{name} must be finite, got {array.tolist()}")
    return array


def require_spd(name: str, value: Sequence[Sequence[float]], size: int) -> np.ndarray:
    """Checks a covariance: square of ``size``, finite, symmetric, positive definite."""
    matrix = np.asarray(value, dtype=float)
    if matrix.shape != (size, size):
        raise ValueError(f"{name} must be a {size}x{size} matrix, got shape {matrix.shape}")
    if not np.all(np.isfinite(matrix)):
        raise ValueError(f"{name} must be finite")
    if not np.allclose(matrix, matrix.T, rtol=1e-12, atol=0.0):
        raise ValueError(f"{name} must be symmetric")
    if np.linalg.eigvalsh(matrix).min() <= 0:
        raise ValueError(f"{name} must be positive definite")
    return matrix
