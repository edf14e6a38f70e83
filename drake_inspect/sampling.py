"""Per-sample random draws: every seeded quantity of sample i comes from its own generator.

A draw that depends only on (seed, sample index, stream) is reproducible and
independent of how often, or in what order, a system's output is evaluated.
Each consumer of randomness has its own stream, so adding one (dropout, say)
leaves the others' draws unchanged.
"""

from __future__ import annotations

import enum

import numpy as np


class Stream(enum.IntEnum):
    """Which quantity a generator draws; the sensor noise keeps the original (seed, i) stream."""

    MEASUREMENT_NOISE = 0
    DROPOUT = 1
    NAVIGATION_NOISE = 2
    POINT_RANDOM_WALK = 3
    INITIAL_STATE = 4
    INITIAL_ESTIMATE = 5


def sample_index(time_s: float, period_s: float) -> int:
    """i = floor(t / dt); the tolerance keeps t_i = i * dt, computed in floating point, in sample i."""
    return int(np.floor(time_s / period_s + 1e-9))


def sample_generator(seed: int, index: int, stream: Stream) -> np.random.Generator:
    """The generator of ``stream`` at sample ``index`` for ``seed``."""
    if stream == Stream.MEASUREMENT_NOISE:
        # The original sensor seeding, so runs before the other streams existed are unchanged.
        return np.random.default_rng((int(seed), int(index)))
    return np.random.default_rng((int(seed), int(index), int(stream)))
