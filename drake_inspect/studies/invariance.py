"""Evidence that the set of natural motion is invariant: states sampled in it, coasted, counted outside.

Each sampled state meets the program's rows of ``mpc.terminal_set: nmt``
(:meth:`~drake_inspect.mpc.terminal_set.NaturalMotionTerminalSet.row_margins`, the rows the program
poses, evaluated in numpy); it then coasts with zero thrust for ``orbits`` orbits by the independent
propagation, the ZOH step of dt (:func:`~drake_inspect.dynamics.hcw.discretize_hcw`) between samples and
the dense arcs of :func:`~drake_inspect.dynamics.zoh.dense_trajectory` within them (every dt / 60),
and every dense position is compared with the shell [r_min + delta_r, r_max] the set promises.  A
violation is a dense position outside it by more than :data:`DISTANCE_TOLERANCE_KM`.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np

from drake_inspect.dynamics.hcw import discretize_hcw, natural_motion_state
from drake_inspect.dynamics.zoh import dense_trajectory
from drake_inspect.mpc.terminal_covariance import centred_orbit, covariance_reach_km
from drake_inspect.mpc.terminal_set import SHELL_SMOOTHING, NaturalMotionTerminalSet, orbit_extremes_km
from drake_inspect.sensing.model import MeasurementModel

#: A dense position counts as outside the shell past this, km: 1 mm, far above the rounding of ten
#: orbits of ZOH steps (1e-12 relative per step) and far below any safety margin.
DISTANCE_TOLERANCE_KM = 1e-6
#: Dense samples per dt (1 s at dt = 60 s).
SUBSTEPS = 60


class InvarianceResult(NamedTuple):
    """What the coasts did: per sampled state, its dense extremes over all orbits."""

    states: np.ndarray  # (S, 6) km, km/s: the sampled states
    min_distance_km: np.ndarray  # (S,) least |r| over the dense coast
    max_distance_km: np.ndarray  # (S,) largest |r| over the dense coast
    inner_km: float  # r_min + delta_r
    outer_km: float  # r_max
    orbits: float
    drawn: int  # candidates drawn to accept the states

    @property
    def violations(self) -> int:
        """States whose dense coast leaves the shell by more than DISTANCE_TOLERANCE_KM."""
        outside = (self.min_distance_km < self.inner_km - DISTANCE_TOLERANCE_KM) | (
            self.max_distance_km > self.outer_km + DISTANCE_TOLERANCE_KM
        )
        return int(outside.sum())

    def summary(self) -> dict:
        """The numbers the docs quote (JSON-ready)."""
        return {
            "states": int(len(self.states)),
            "orbits": float(self.orbits),
            "violations": self.violations,
            "inner_km": self.inner_km,
            "outer_km": self.outer_km,
            "least_distance_km": float(self.min_distance_km.min()),
            "largest_distance_km": float(self.max_distance_km.max()),
            "least_inner_margin_km": float((self.min_distance_km - self.inner_km).min()),
            "least_outer_margin_km": float((self.outer_km - self.max_distance_km).min()),
            "candidates_drawn": self.drawn,
            "distance_tolerance_km": DISTANCE_TOLERANCE_KM,
        }


def sample_terminal_states(
    terminal_set: NaturalMotionTerminalSet, count: int, rng: np.random.Generator, max_draws: int = 1000000
) -> tuple[np.ndarray, int]:
    """``count`` states meeting the set's rows, and how many candidates it took.

    Candidates: centred drift-free orbits (the set's kind) of random shape B / A in [0, 4], tilt and
    phase, scaled, in equal shares, onto the set's inner boundary (closest approach r_in, to the rows'
    smoothing), onto its outer one (farthest r_max) or to a closest approach uniform in [r_in, r_max]
    (which may overshoot r_max and be refused): the boundaries, where a coast would leave first, get
    two thirds of the states.
    """
    n = terminal_set.mean_motion_rad_s
    accepted, drawn = [], 0
    while len(accepted) < count:
        if drawn >= max_draws:
            raise ValueError(f"only {len(accepted)} of {count} states in the set after {drawn} candidates")
        drawn += 1
        shape, tilt, phase = rng.uniform(0, 4), rng.uniform(0, 2 * math.pi), rng.uniform(0, 2 * math.pi)
        unit = natural_motion_state(1.0, shape, tilt, 0.0, phase, n)
        closest, farthest = orbit_extremes_km(unit, n)
        where = drawn % 3
        if where == 0:
            state = centred_orbit(terminal_set.inner_km, shape, tilt, phase, n)
        elif where == 1:
            state = unit * terminal_set.outer_km * (1 - SHELL_SMOOTHING / 4) / farthest
        else:
            state = unit * rng.uniform(terminal_set.inner_km, terminal_set.outer_km) / closest
        # The equality rows to the rounding of the construction (km, m/s).
        if terminal_set.row_margins(state).min() >= -1e-9:
            accepted.append(state)
    return np.array(accepted), drawn


def coast_extremes(plant, time_step_s: float, state: np.ndarray, orbits: float) -> tuple[float, float]:
    """(least, largest) |r| km over the dense zero-thrust coast from ``state`` for ``orbits`` orbits."""
    steps = int(math.ceil(orbits * plant.orbital_period_s / time_step_s))
    A, _ = discretize_hcw(plant, time_step_s)
    samples = [np.asarray(state, dtype=float)]
    for _ in range(steps - 1):
        samples.append(A @ samples[-1])
    times = time_step_s * np.arange(steps)
    _, positions = dense_trajectory(
        plant, time_step_s, times, np.array(samples), np.zeros((steps, 3)), steps * time_step_s, SUBSTEPS
    )
    distances = np.linalg.norm(positions, axis=1)
    return float(distances.min()), float(distances.max())


def invariance_study(scenario, count: int = 1000, orbits: float = 10.0, seed: int = 0) -> InvarianceResult:
    """Samples ``count`` states in the scenario's set of natural motion and coasts each ``orbits`` orbits.

    The set the program would use (with the covariance reach of a hard isotropic Gamma_f as its outer
    radius), whatever the scenario's ``mpc.terminal_set``.
    """
    params = scenario.mpc.planning()
    model = MeasurementModel.from_scenario(scenario)
    reach = covariance_reach_km(model, scenario.estimator.process_noise_km2, params)
    terminal_set = NaturalMotionTerminalSet(scenario.plant, params, reach)
    states, drawn = sample_terminal_states(terminal_set, count, np.random.default_rng(seed))
    extremes = np.array([coast_extremes(scenario.plant, scenario.time_step_s, x, orbits) for x in states])
    return InvarianceResult(
        states, extremes[:, 0], extremes[:, 1], terminal_set.inner_km, terminal_set.outer_km, orbits, drawn
    )
