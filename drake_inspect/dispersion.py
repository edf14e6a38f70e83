"""Seeded dispersion of a run's initial conditions (scenario section ``dispersion``), for Monte Carlo studies.

Every default is "no dispersion", the paper's run: the agent starts at
``initial_state`` and the filter's estimate at the truth.
"""

import dataclasses

import numpy as np

from drake_inspect.sampling import Stream, sample_generator
from drake_inspect.validation import require_non_negative, require_non_negative_int


@dataclasses.dataclass
class DispersionParams:
    """Initial-state and initial-estimate dispersion; every default is "none"."""

    # sigma, km: each position component of x(t_0) gets N(0, sigma^2) added.
    initial_position_sigma_km: float = 0.0
    # sigma, km/s: each velocity component of x(t_0) gets N(0, sigma^2) added.
    initial_velocity_sigma_km_s: float = 0.0
    # If true the filter's initial estimate is drawn from N(theta(t_0), P(t_0))
    # per point, so its error matches its prior covariance; if false it is the truth.
    initial_estimate_from_prior: bool = False
    # Seed of both draws.
    seed: int = 0

    def validate(self, prefix: str = "dispersion") -> None:
        require_non_negative(f"{prefix}.initial_position_sigma_km", self.initial_position_sigma_km)
        require_non_negative(f"{prefix}.initial_velocity_sigma_km_s", self.initial_velocity_sigma_km_s)
        if not isinstance(self.initial_estimate_from_prior, bool | np.bool_):
            raise ValueError(
                f"{prefix}.initial_estimate_from_prior must be true or false, got {self.initial_estimate_from_prior!r}"
            )
        require_non_negative_int(f"{prefix}.seed", self.seed)

    def initial_state(self, nominal_state: np.ndarray) -> np.ndarray:
        """x(t_0) of the run: the nominal state plus the seeded dispersion, (6,) km and km/s."""
        sigma = np.repeat([self.initial_position_sigma_km, self.initial_velocity_sigma_km_s], 3)
        state = np.array(nominal_state, dtype=float)
        if sigma.any():
            state = state + sigma * sample_generator(self.seed, 0, Stream.INITIAL_STATE).standard_normal(6)
        return state

    def initial_estimate(self, true_points_km: np.ndarray, initial_covariance_km2: np.ndarray) -> np.ndarray:
        """The filter's theta(t_0) estimate, (a, 3) km: the truth, or a draw from N(truth, P(t_0)) per point."""
        points = np.array(true_points_km, dtype=float)
        if not self.initial_estimate_from_prior:
            return points
        factor = np.linalg.cholesky(np.asarray(initial_covariance_km2, dtype=float))
        draws = sample_generator(self.seed, 0, Stream.INITIAL_ESTIMATE).standard_normal(points.shape)
        return points + draws @ factor.T
