"""Keep-out rows beyond the paper's samples: between samples, passive safety, and the zero-thrust coast.

Position maps by exact ZOH (:func:`~drake_inspect.dynamics.zoh.sub_step_position_maps`), linear in the
planned states and thrust, so each |r| >= r_min row is quadratic like eq. 25.  Shared by the program's
rows and :class:`~drake_inspect.mpc.check.ConstraintCheck`, so both see the same positions.
"""

import dataclasses

import numpy as np

from drake_inspect.dynamics.hcw import HcwPlantParams
from drake_inspect.dynamics.zoh import sub_step_position_maps
from drake_inspect.mpc.params import SafetyParams

#: Drift samples per stage allowed for mpc.passive_safety_horizon_s (each one is a quadratic row).
MAX_PASSIVE_SAMPLES = 500
#: The recovery program soft-bounds the zero-thrust coast from alpha_N over one orbit T, at T / this:
#: inside r_max and outside r_min.  Under HCW a horizon of N dt cannot see the secular along-track drift
#: (from 20 km at rest the agent drifts ~100 km per orbit) nor a closing speed it cannot brake from:
#: bounding the coast makes recovery kill the drift and approach on a passively safe path.  87 s at the
#: paper's orbit.
COAST_SAMPLES_PER_ORBIT = 64


@dataclasses.dataclass(frozen=True)
class SafetyRows:
    """Position maps of the between-sample keep-out rows and the passive-safety rows, by exact ZOH.

    Both sample on the grid h = dt/(K+1), K = mpc.keep_out_between_samples.
    Shared by the program's rows and :class:`ConstraintCheck`, so both see the
    same positions.
    """

    # (K, 3, 9), km from (km, km/s, N): r(t_k + j h) = between_samples[j - 1] @ [alpha_k; beta_k], j = 1..K.
    between_samples: np.ndarray
    # (L, 3, 6), km from (km, km/s): zero-thrust drift r(t_k + j h) = passive[j - 1] @ alpha_k, j = 1..L,
    # L = ceil(T_p / h): the last sample is at or just past T_p.
    passive: np.ndarray
    sub_step_s: float  # h = dt/(K+1), s


def safety_rows(plant: HcwPlantParams, params: SafetyParams, time_step_s: float) -> SafetyRows | None:
    """The rows of ``mpc.keep_out_between_samples`` and ``mpc.passive_safety_horizon_s``; None if both are off.

    Raises ValueError if the passive horizon needs more than MAX_PASSIVE_SAMPLES drift samples per stage.
    """
    K, horizon = params.keep_out_between_samples, params.passive_safety_horizon_s
    if K == 0 and horizon == 0:
        return None
    h = time_step_s / (K + 1)
    samples = int(np.ceil(horizon / h - 1e-9))
    if samples > MAX_PASSIVE_SAMPLES:
        raise ValueError(
            f"mpc.passive_safety_horizon_s = {horizon:g} s needs {samples} drift samples per stage at "
            f"dt/(K+1) = {h:g} s; at most {MAX_PASSIVE_SAMPLES} (shorten it or raise time_step_s)"
        )
    return SafetyRows(
        between_samples=sub_step_position_maps(plant, h, K),
        passive=sub_step_position_maps(plant, h, samples)[:, :, :6],
        sub_step_s=h,
    )


def coast_position_maps(plant: HcwPlantParams, samples: int = COAST_SAMPLES_PER_ORBIT) -> np.ndarray:
    """(samples, 3, 6) km from (km, km/s): the zero-thrust coast r(j T / samples) from a state, j = 1..samples."""
    return sub_step_position_maps(plant, plant.orbital_period_s / samples, samples)[:, :, :6]
