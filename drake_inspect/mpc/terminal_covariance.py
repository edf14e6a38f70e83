"""The smallest terminal covariance a zero-thrust orbit can hold: a reachable Gamma_f for a scenario.

A terminal bound tr(Gamma_N) <= Gamma_f means something only if a plan can end where the bound can be
kept: on the set of natural motion (:mod:`~drake_inspect.mpc.terminal_set`), coasting, the covariance
of every point follows the Kalman map of the prediction (predict with W = w I and the target's turn,
the smooth update with V_j and gamma_j of the :class:`~drake_inspect.sensing.model.MeasurementModel`,
:func:`~drake_inspect.mpc.reference.propagate_blocks`) at the coast's samples every dt.  Iterated from
any P it settles (the map is order-preserving and contracts where a point is measured often enough) to
a regime that repeats with the coast; :func:`steady_coast_traces` iterates it for ``orbits`` orbits,
from above and from below (the map is order-preserving, so the regime lies between), and reports the
total trace over the last one.  The reachable Gamma_f of a scenario is its least largest
value over the centred orbits of the set (:func:`reachable_terminal_trace`): below it no zero-thrust
orbit keeps the bound for all time, so a bound below it acts as a hidden terminal weight (the soft
bound's rho_s), not as a bound.

Periods: the coast repeats every T; the sun turns at n, so s(t) repeats with T too; a spinning target
(omega) and dt (T / dt = 92.6 at the paper's orbit) do not divide T, so the regime is only
quasi-periodic: the largest trace over the last orbit is reported, and :attr:`SteadyCoast.settled`
says whether the iterations from above and from below agree there.

A point the coast never sees has no steady state (its trace grows by 3 w per step; the smooth gates of
the prediction still measure it a little, so it settles, very high, after very many orbits): its orbit
does not settle, which is the formal reason to seek hidden points.
"""

from __future__ import annotations

import itertools
import math
from typing import NamedTuple

import numpy as np

from drake_inspect.dynamics.ephemeris import TargetEphemeris
from drake_inspect.dynamics.hcw import HcwPlantParams, natural_motion_state
from drake_inspect.dynamics.zoh import sub_step_position_maps
from drake_inspect.mpc.reference import propagate_blocks
from drake_inspect.mpc.terminal_set import SHELL_SMOOTHING, drift_residual_km_s, orbit_extremes_km
from drake_inspect.sensing.gates import Smoothing
from drake_inspect.sensing.model import MeasurementModel
from drake_inspect.validation import require_positive_int

#: Orbits of the coast the Kalman map is iterated for (the regime settles within two or three).
STEADY_ORBITS = 6
#: Relative gap between the regime's largest total trace from above and from below, below which it has settled.
SETTLED_TOLERANCE = 1e-3


class SteadyCoast(NamedTuple):
    """The covariance on one coast, iterated to its regime from above and from below."""

    traces_km2: np.ndarray  # (K,) km^2: total trace at the samples of the last orbit, from above
    point_traces_km2: np.ndarray  # (a,) km^2: each point's largest trace over the last orbit, from above
    lower_km2: float  # the largest total trace over the last orbit from below (P = 0), km^2
    settled: bool  # from above and from below within the tolerance of each other

    @property
    def largest_km2(self) -> float:
        """The least Gamma_f this orbit keeps at every sample of its regime (an upper bound on it), km^2."""
        return float(self.traces_km2.max())


def steady_coast_traces(
    model: MeasurementModel,
    plant: HcwPlantParams,
    state: np.ndarray,
    start_time_s: float,
    time_step_s: float,
    process_noise_km2: float,
    smoothing: Smoothing | float,
    update: str = "weighted",
    orbits: int = STEADY_ORBITS,
    tolerance: float = SETTLED_TOLERANCE,
    prior_km2: float = 1.0,
) -> SteadyCoast:
    """The prediction's covariance on the zero-thrust coast from ``state`` (km, km/s) at ``start_time_s`` (s).

    The map runs ``orbits`` orbits of steps of dt = ``time_step_s`` twice: from ``prior_km2`` I_3 per
    point (above the regime: the traces fall to it, so the last orbit's are an upper bound) and from 0
    (below: they rise to it).  The Kalman map is order-preserving, so the regime lies between the two;
    ``settled`` where they agree to ``tolerance`` (relative).  A point the coast never sees keeps rising
    from below by about 3 w per step and never settles.  Positions by the ZOH propagator, the update as
    the program predicts (``smoothing``: delta and the side, or a bare delta, centred; ``update``).
    """
    steps = int(math.ceil(orbits * plant.orbital_period_s / time_step_s))
    per_orbit = int(math.ceil(plant.orbital_period_s / time_step_s))
    maps = sub_step_position_maps(plant, time_step_s, steps)[:, :, :6]
    positions = maps @ np.asarray(state, dtype=float).reshape(6)
    last = []
    for prior in (prior_km2, 0.0):
        blocks = np.tile(prior * np.eye(3), (model.num_points, 1, 1))
        history = propagate_blocks(
            model, blocks, positions, start_time_s, time_step_s, process_noise_km2, smoothing, update
        )
        last.append(np.trace(history[-per_orbit:], axis1=2, axis2=3))  # (per_orbit, a)
    above, below = last
    totals = above.sum(axis=1)
    lower = float(below.sum(axis=1).max())
    settled = totals.max() - lower <= tolerance * totals.max()
    return SteadyCoast(totals, above.max(axis=0), lower, bool(settled))


#: Sample phases per dt over which :func:`coast_trace_bound` takes its supremum (dt / 16: 3.75 s at dt = 60 s).
COAST_BOUND_RESOLUTION = 16


class CoastTraceBound(NamedTuple):
    """A prior-free bound on each point's covariance at every sample of a periodic coast (:func:`coast_trace_bound`)."""

    total_km2: float  # sup over the sample phase of sum_j B_j, km^2: inf where a point goes unseen for a period
    point_km2: np.ndarray  # (a,) km^2: sup over the sample phase of each B_j
    window_steps: int  # L: the bound holds at every sample from the (L - 1)-th after the coast begins
    resolution: int  # R: the cells per dt over which the supremum is taken


def coast_bound_applies(scenario, model: MeasurementModel) -> bool:
    """Whether :func:`coast_trace_bound` bounds the scenario's filter: a fixed target and an HCW sun (both repeat
    with T; the function refuses the others) and no measurement dropout (a dropped sample skips the update the
    bound counts on)."""
    return (
        not model.target.tumbling
        and not isinstance(model.sunlight.orbit, TargetEphemeris)
        and scenario.faults.measurement_dropout_probability == 0.0
    )


def coast_trace_bound(
    model: MeasurementModel,
    plant: HcwPlantParams,
    state: np.ndarray,
    start_time_s: float,
    time_step_s: float,
    process_noise_km2: float,
    smoothing: Smoothing | float | None = None,
    update: str = "weighted",
    resolution: int = COAST_BOUND_RESOLUTION,
) -> CoastTraceBound:
    """A bound on tr P_j at every sample of the zero-thrust coast from ``state`` (km, km/s), whatever P before it.

    Each step predicts, P- = A P A' + W (A the target's turn over dt, orthogonal: the trace grows by
    exactly 3 w), then updates, P+ = (P-^-1 + gamma V^-1)^-1: the filter's own update with gamma = 1 where
    the hard gates pass (``smoothing`` None; the nominal filter, no dropout), or, ``smoothing`` given, the
    prediction's weighted update with the smooth gamma.  So P+ <= P- and P+ <= V / gamma in the Loewner
    order, and tr P+ <= min(tr P-, c) with c = tr V / gamma (inf where gamma = 0).  Unrolled over the
    last L samples, at a sample at t

        tr P_j(t) <= B_j(t) = min_{0 <= m < L} [c_j(t - m dt) + 3 w m],

    whatever the covariance before the coast's first update (at its first sample, ``start_time_s``), from
    its (L - 1)-th sample on: one period, L = ceil(T / dt) + 1.  No steady state, no periodic sample grid.
    For a fixed target the coast (a drift-free orbit), the sun and Earth's shadow repeat with T, so c_j is
    T-periodic in continuous time, and B_j too; dt does not divide T, so the samples' phase on the orbit is
    arbitrary: the bound is the supremum over one period of phases.  It is taken over cells of dt /
    ``resolution``, each c_j bounded by the larger of its values at the cell's ends, so it holds at every
    phase but where a point's visibility turns off and on again within one cell (or tr V_j peaks inside
    one).  A point unseen over a whole window has an infinite bound: no covariance bound holds there.

    Raises ValueError for a tumbling target (its attitude does not repeat with the orbit), for a sun seen
    from an orbital truth's ephemeris (neither does the sun), for a state that is not drift-free (its
    coast is not periodic), and for the "expected" smooth update (its P+ is not below V / gamma).
    """
    if model.target.tumbling:
        raise ValueError("coast_trace_bound: a tumbling target's attitude does not repeat with the orbit")
    if isinstance(model.sunlight.orbit, TargetEphemeris):
        raise ValueError("coast_trace_bound: the sun of an orbital truth's ephemeris does not repeat with T")
    if smoothing is not None and update != "weighted":
        raise ValueError(f"coast_trace_bound: update {update!r} is not bounded by V / gamma (only 'weighted' is)")
    state = np.asarray(state, dtype=float).reshape(6)
    n, period = plant.mean_motion_rad_s, plant.orbital_period_s
    # 1e-9 km/s: the drift row's tolerance (terminal_set.py), 17 mm of along-track drift per orbit.
    if abs(float(drift_residual_km_s(state, n))) > 1e-9:
        raise ValueError("coast_trace_bound: the state drifts (ydot + 2 n x != 0): its coast does not repeat")
    require_positive_int("resolution", resolution)
    window = int(math.ceil(period / time_step_s)) + 1
    phases = int(math.ceil(period * resolution / time_step_s))
    # Coast times tau_i = i h, h = dt / R; the cells [tau_i, tau_i+1] of t = (L - 1) dt + i h, i < phases, see
    # L samples back.
    count = (window - 1) * resolution + phases + 1
    maps = sub_step_position_maps(plant, time_step_s / resolution, count - 1)[:, :, :6]
    positions = np.concatenate([state[None, :3], maps @ state])
    geometry = model.geometries(start_time_s + time_step_s / resolution * np.arange(count))
    noise = np.trace(model.noise_covariance(positions, geometry.points), axis1=-2, axis2=-1)  # (count, a)
    if smoothing is None:
        weight = model.visible_in(positions, geometry).astype(float)
    else:
        weight = model.gates.weights(positions, geometry, smoothing) if model.gated else np.ones(noise.shape)
    with np.errstate(divide="ignore"):
        cost = np.where(weight > 0, noise / np.where(weight > 0, weight, 1.0), np.inf)
    cell = np.maximum(cost[:-1], cost[1:])  # c over [tau_i, tau_i+1], by its ends
    latest = (window - 1) * resolution + np.arange(phases)
    bound = cell[latest]
    for m in range(1, window):
        bound = np.minimum(bound, cell[latest - m * resolution] + 3.0 * process_noise_km2 * m)
    return CoastTraceBound(float(bound.sum(axis=1).max()), bound.max(axis=0), window, int(resolution))


def centred_orbit(
    inner_km: float, shape: float, tilt_rad: float, phase_rad: float, mean_motion_rad_s: float
) -> np.ndarray:
    """The centred drift-free state whose closest approach is ``inner_km`` (1 + SHELL_SMOOTHING / 4).

    ``shape`` B / A (cross-track over radial amplitude; sqrt(3) with ``tilt_rad`` 0 is the circle of
    radius 2 A), ``tilt_rad`` psi, ``phase_rad`` theta: :func:`~drake_inspect.dynamics.hcw.natural_motion_state`
    with y_c = 0, scaled so that lambda_min of its Gram matrix is the inner bound, inside the set's rows.
    """
    unit = natural_motion_state(1.0, shape, tilt_rad, 0.0, phase_rad, mean_motion_rad_s)
    closest, _ = orbit_extremes_km(unit, mean_motion_rad_s)
    return unit * inner_km * (1.0 + SHELL_SMOOTHING / 4.0) / closest


class ReachableTrace(NamedTuple):
    """The reachable terminal bound of a scenario and the orbit that holds it."""

    trace_km2: float  # the least largest steady total trace over the searched orbits, km^2
    state: np.ndarray  # (6,) km, km/s: that orbit's state at the start time
    point_traces_km2: np.ndarray  # (a,) km^2: its points' largest steady traces
    settled: bool
    orbits_searched: int
    # The filter's prior-free bound on that orbit's coast (:func:`coast_trace_bound`, hard gates); None
    # where there is none to compute (a tumbling target, an ephemeris sun: neither repeats with the orbit;
    # measurement dropout: the filter then skips updates).
    coast_bound: CoastTraceBound | None
    # The least such bound over the searched orbits and its orbit's state (km, km/s): the smallest Gamma_f
    # that a coast of the grid keeps for the filter for all time, from any covariance; None as above.
    provable_bound: CoastTraceBound | None
    provable_state: np.ndarray | None


def reachable_terminal_trace(
    scenario,
    start_time_s: float = 0.0,
    shapes: tuple[float, ...] = (0.0, 0.5, 1.0, math.sqrt(3.0), 3.0),
    tilts: int = 4,
    phases: int = 4,
    orbits: int = STEADY_ORBITS,
) -> ReachableTrace:
    """The smallest total trace a zero-thrust orbit of the set can hold in steady state (module docstring).

    Searches the centred orbits at the inner bound r_min + delta_r: B / A in ``shapes``, ``tilts`` values
    of psi and ``phases`` of theta in [0, 2 pi) at ``start_time_s``, under the scenario's noise model,
    gates, W and prediction (mpc.visibility_smoothing, visibility_update).  At the inner bound because
    every noise model here grows with range; the search is a grid, so the value is an upper bound on
    the true least one (a scenario's Gamma_f at or above it is reachable).
    """
    model = MeasurementModel.from_scenario(scenario)
    plant, mpc = scenario.plant, scenario.mpc.planning()
    n, dt, w = plant.mean_motion_rad_s, scenario.time_step_s, scenario.estimator.process_noise_km2
    bounded = coast_bound_applies(scenario, model)
    best, provable = None, None
    count = 0
    grid = itertools.product(shapes, np.arange(tilts) * 2 * math.pi / tilts, np.arange(phases) * 2 * math.pi / phases)
    for shape, tilt, phase in grid:
        if shape == 0.0 and tilt != 0.0:
            continue  # in-plane: psi does not matter
        state = centred_orbit(mpc.min_distance_km, shape, tilt, phase, n)
        steady = steady_coast_traces(
            model, plant, state, start_time_s, dt, w, mpc.smoothing, mpc.visibility_update, orbits
        )
        count += 1
        # Settled orbits first: an unsettled one's upper bound is still a bound, but a loose one.
        key = (not steady.settled, steady.largest_km2)
        bound = coast_trace_bound(model, plant, state, start_time_s, dt, w) if bounded else None
        if best is None or key < best[0]:
            best = (key, steady, state, bound)
        if bound is not None and (provable is None or bound.total_km2 < provable[0].total_km2):
            provable = (bound, state)
    _, steady, state, bound = best
    provable_bound, provable_state = provable if provable is not None else (None, None)
    return ReachableTrace(
        steady.largest_km2, state, steady.point_traces_km2, steady.settled, count, bound, provable_bound, provable_state
    )


def isotropic_steady_trace(model: MeasurementModel, process_noise_km2: float, distance_km: float) -> float:
    """Total steady trace at a constant range under the isotropic model: 3 a lambda*, km^2.

    lambda* is the fixed point of the scalar Kalman map lambda -> (lambda + w) v / (lambda + w + v) with
    v = zeta d^2 + eps, lambda* = (-w + sqrt(w^2 + 4 w v)) / 2: the floor below which no orbit at that
    range, coasting or not, keeps the bound (and at which a circular orbit at that range holds it).
    """
    v = float(model.isotropic_variance(np.array([distance_km, 0.0, 0.0])))
    w = float(process_noise_km2)
    return 3.0 * model.num_points * (-w + math.sqrt(w * w + 4.0 * w * v)) / 2.0


def isotropic_reach_km(model: MeasurementModel, process_noise_km2: float, bound_km2: float) -> float:
    """The range (km) at which :func:`isotropic_steady_trace` equals ``bound_km2``: the bound's reach.

    Within it the scalar Kalman map with v(d) keeps lambda <= lambda_f = Gamma_f / (3 a) (it is increasing
    in lambda and in v, and lambda_f is above its fixed point there).  Bisection; the trace grows with range.
    """
    low, high = 0.0, 1e3
    for _ in range(200):
        middle = 0.5 * (low + high)
        below = isotropic_steady_trace(model, process_noise_km2, middle) < bound_km2
        low, high = (middle, high) if below else (low, middle)
    return 0.5 * (low + high)


def covariance_reach_km(model: MeasurementModel, process_noise_km2: float, params) -> float | None:
    """The set's covariance part in closed form, where there is one: the reach of a hard Gamma_f, else None.

    With the eigenvalue channels exact (isotropic noise, every point measured, P(t_0) isotropic: every
    block stays lambda I) tr(Gamma) = 3 a lambda, so a coast within :func:`isotropic_reach_km` of the
    target keeps tr(Gamma) <= Gamma_f for all time once it holds (the map is order-preserving): the
    terminal bound is then invariant with the set.  The soft bound needs no invariance (it is always
    feasible) and the gated models have no closed form (:func:`reachable_terminal_trace` measures them).
    """
    if not model.channels_exact or params.soft_terminal:
        return None
    return isotropic_reach_km(model, process_noise_km2, params.terminal_covariance_trace_km2)
