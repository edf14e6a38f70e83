"""The filter's parameters: its prior and process noise (Table 1)."""

import dataclasses

import numpy as np

from drake_inspect.validation import require_non_negative, require_spd


def _identity_block() -> list[list[float]]:
    return np.eye(3).tolist()


@dataclasses.dataclass
class EstimatorParams:
    """Prior and process noise of the filter (Table 1)."""

    # P(t_0) per point, km^2: a 3x3 symmetric positive definite block used for
    # every point (Table 1: P(t_0) = I_24, i.e. I_3 per point).
    initial_covariance_km2: list[list[float]] = dataclasses.field(default_factory=_identity_block)
    # w, km^2 per step: process covariance W = w I (eq. 18), Table 1: 1e-6.
    process_noise_km2: float = 1e-6

    def validate(self, prefix: str = "estimator") -> None:
        require_spd(f"{prefix}.initial_covariance_km2", self.initial_covariance_km2, 3)
        # W = 0 (no tuning noise) is valid: V > 0 keeps every update regular.
        require_non_negative(f"{prefix}.process_noise_km2", self.process_noise_km2)
