"""Practical stability and average performance of the closed loop (docs/stability.md's evidence).

The optimal steady regime.  Among the zero-thrust periodic motions the terminal set admits (drift-free
orbits whose coast stays at |r| >= rho*, rho* the set's inner radius), the circular natural-motion
trajectory of radius rho*,

    x = A sin theta, y = 2 A cos theta, z = s sqrt(3) A sin theta   (A = rho*/2, s = +-1, theta = n t + phase),

has |r| = rho* at every instant, the least range any of them can have.  Under an isotropic noise model
whose variance grows with range (eq. 16: v = zeta |r|^2 + eps) its v is therefore pointwise the least,
and since the Kalman map is order-preserving in V its periodic covariance is the least at every instant
too: with no thrust, it is the cheapest periodic regime of eq. 22's stage cost in the set.  The same
argument holds against any motion with |r(t)| >= rho*, thrusting or not (hovering on the sphere
included): from any P(t_0), its covariance dominates the one a constant v(rho*) gives, which converges
to P*, so no admissible motion has a lower mean stage cost than S tr P*.  There v is
constant, so the periodic covariance is the steady one of the scalar Riccati map per eigenvalue,
p = (-w + sqrt(w^2 + 4 w v)) / 2, and tr P* = 3 a p (a points).  The regime is the set
R* = {(x*(theta, s), log tr P*)}; the distance of the closed loop to it is

    d(t_i) = sqrt(min_{theta, s} |D (x(t_i) - x*(theta, s))|^2 + (log tr P(t_i) - log tr P*)^2),

D = diag(1/rho* (position), 1/(n rho*) (velocity)): dimensionless.  Practical stability is d entering
and staying in a small neighbourhood of 0 (of a size that may shrink as N grows).

Average performance: the closed loop's average stage cost l_i = beta_0' R beta_0 + S tr P(t_i) over K
orbits against the periodic average of the terminal orbit (the zero-thrust coast from the last plan's
alpha_N, its covariance propagated by the reference propagation until periodic) and against S tr P*.
The certificate bounds it: summing value_decrease <= tail_bound over the certified steps 1..M-1 gives
sum_{i<M-1} l_i <= J(0) - J(M-1) + sum tail_bound, and l_{M-1} <= J(M-1) (J holds its own stage cost),
so mean l <= (J(0) + sum_{i>=1} tail_bound_i) / M where every step is certified.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from drake_inspect.dynamics.zoh import sub_step_position_maps
from drake_inspect.mpc.certificate import stage_cost
from drake_inspect.mpc.reference import reference_traces
from drake_inspect.mpc.terminal_covariance import isotropic_steady_trace
from drake_inspect.scenario import Scenario
from drake_inspect.sensing.model import MeasurementModel
from drake_inspect.sim.closed_loop import ClosedLoopRun, run_closed_loop

#: Phases theta of the circular NMT searched for the distance to the regime (both signs s each): 0.5 deg apart.
REGIME_PHASES = 720
#: Periods of the terminal orbit's coast over which its covariance is propagated before the last is averaged
#: (the transient of the Kalman map decays by about (v / (v + w))^steps: gone after one period at Table 1).
TERMINAL_ORBIT_PERIODS = 5


@dataclasses.dataclass(frozen=True)
class SteadyRegime:
    """The optimal steady regime of the module docstring."""

    radius_km: float  # rho*, km: the terminal set's inner radius
    mean_motion_rad_s: float  # n, rad/s
    covariance_trace_km2: float  # tr P*, km^2
    stage_cost: float  # S tr P*: its stage cost (no thrust), eq. 22's units

    def states(self, phases: int = REGIME_PHASES) -> np.ndarray:
        """(2 phases, 6) km, km/s: x*(theta, s) on a grid of theta, both signs s."""
        A, n = self.radius_km / 2, self.mean_motion_rad_s
        theta = np.linspace(0.0, 2 * math.pi, phases, endpoint=False)
        rows = []
        for s in (1.0, -1.0):
            k = s * math.sqrt(3.0)
            sin, cos = np.sin(theta), np.cos(theta)
            rows.append(
                np.column_stack([A * sin, 2 * A * cos, k * A * sin, A * n * cos, -2 * A * n * sin, k * A * n * cos])
            )
        return np.vstack(rows)

    def distance(self, states: np.ndarray, covariance_traces_km2: np.ndarray) -> np.ndarray:
        """d(t_i) of the module docstring, (M,), for states (M, 6) and tr P(t_i) (M,)."""
        scale = np.array([1 / self.radius_km] * 3 + [1 / (self.mean_motion_rad_s * self.radius_km)] * 3)
        regime = self.states() * scale
        scaled = np.asarray(states, dtype=float) * scale
        state_distance = np.sqrt(((scaled[:, None, :] - regime[None]) ** 2).sum(axis=-1).min(axis=1))
        log_distance = np.log(np.asarray(covariance_traces_km2, dtype=float)) - math.log(self.covariance_trace_km2)
        return np.hypot(state_distance, log_distance)


def steady_regime(scenario: Scenario, radius_km: float) -> SteadyRegime:
    """The circular NMT of radius ``radius_km`` (rho*) and its steady covariance, for an isotropic noise model."""
    model = MeasurementModel.from_scenario(scenario)
    if not model.channels_exact:
        raise ValueError(
            "steady_regime: the closed form needs the isotropic noise model with every point measured "
            f"(sensor.noise_model {scenario.sensor.noise_model!r} with its gates is not)"
        )
    trace = isotropic_steady_trace(model, scenario.estimator.process_noise_km2, radius_km)
    S = scenario.mpc.covariance_weight_per_km2
    return SteadyRegime(float(radius_km), scenario.plant.mean_motion_rad_s, trace, S * trace)


def stage_costs(run: ClosedLoopRun) -> np.ndarray:
    """(M,) l_i = beta_0' R beta_0 + S tr P(t_i) of every step (mpc.certificate.stage_cost)."""
    params = run.scenario.mpc
    return np.array(
        [
            stage_cost(params, thrust, trace)
            for thrust, trace in zip(run.planned_thrust_N[:, 0], run.covariance_trace_km2)
        ]
    )


def terminal_orbit_average(run: ClosedLoopRun) -> float:
    """S times the mean tr Gamma over one period of the last plan's terminal orbit, its covariance periodic.

    The coast from alpha_N of the plan followed at the last step (its zero-thrust orbit, drift-free under
    mpc.terminal_set nmt), propagated from P(t_M-1) by the reference propagation over
    TERMINAL_ORBIT_PERIODS periods; the mean is of the last period's posteriors.
    """
    scenario = run.scenario
    dt = scenario.time_step_s
    steps = round(scenario.plant.orbital_period_s / dt)
    coast = sub_step_position_maps(scenario.plant, dt, TERMINAL_ORBIT_PERIODS * steps)[:, :, :6]
    positions = coast @ run.planned_states[-1, -1]
    model = MeasurementModel.from_scenario(scenario)
    N = scenario.mpc.horizon_steps
    start = run.times_s[-1] + N * dt
    blocks = run.covariance_km2[-1].reshape(-1, 3, 3)
    w = scenario.estimator.process_noise_km2
    traces = reference_traces(model, blocks, positions, start, dt, w, scenario.mpc)
    return scenario.mpc.covariance_weight_per_km2 * float(traces[-steps:].mean())


def horizon_run(scenario: Scenario, horizon_steps: int, orbits: float) -> ClosedLoopRun:
    """The closed loop of ``scenario`` with N = ``horizon_steps`` for ``orbits`` periods."""
    mpc = dataclasses.replace(scenario.mpc, horizon_steps=int(horizon_steps))
    return run_closed_loop(dataclasses.replace(scenario, mpc=mpc, duration_orbits=float(orbits)))


def practical_stability(
    scenario: Scenario,
    horizons: tuple[int, ...],
    orbits: float,
    radius_km: float,
    horizon_orbits: dict[int, float] | None = None,
) -> dict:
    """Per N of ``horizons``: d(t_i) to the steady regime of radius ``radius_km`` over ``orbits`` periods
    (``horizon_orbits[N]`` for the N it names: a long horizon's solves are slow).

    Returns the regime, and per N the orbits flown, the times, d, the largest d over the last orbit (over
    the whole run if shorter), the certified share and the median solve time.
    """
    horizon_orbits = horizon_orbits or {}
    regime = steady_regime(scenario, radius_km)
    steps_per_orbit = round(scenario.plant.orbital_period_s / scenario.time_step_s)
    results = {}
    for N in horizons:
        flown = float(horizon_orbits.get(N, orbits))
        run = horizon_run(scenario, N, flown)
        d = regime.distance(run.states, run.covariance_trace_km2)
        shares = run.certificate_shares()
        results[str(N)] = {
            "orbits": flown,
            "times_s": run.times_s.tolist(),
            "distance": d.tolist(),
            "last_orbit_max_distance": float(d[-steps_per_orbit:].max()),
            "final_distance": float(d[-1]),
            "final_range_km": float(np.linalg.norm(run.states[-1, :3])),
            "certified_share": shares["certified_share"],
            "solve_time_median_s": float(np.median(run.solve_time_s)),
            "recovery_share": run.recovery_share,
        }
    return {
        "regime_radius_km": regime.radius_km,
        "regime_covariance_trace_km2": regime.covariance_trace_km2,
        "orbits": float(orbits),
        "horizons": results,
    }


def average_performance(scenario: Scenario, orbits: float, radius_km: float) -> dict:
    """The closed loop's average stage cost over ``orbits`` periods against the terminal orbit's and the regime's.

    ``mean_stage_cost`` is over every step; ``mean_stage_cost_after_first_orbit`` leaves out the first
    orbit (the prior's S tr P(t_0) alone is ~1e6 times the steady stage cost at Table 1); the
    certificate's bound (module docstring) is checked on the whole run.
    """
    run = run_closed_loop(dataclasses.replace(scenario, duration_orbits=float(orbits)))
    costs = stage_costs(run)
    steps_per_orbit = round(scenario.plant.orbital_period_s / scenario.time_step_s)
    M = len(costs)
    bound = (run.value[0] + float(np.sum(run.tail_bound[1:]))) / M
    regime = steady_regime(scenario, radius_km)
    shares = run.certificate_shares()
    return {
        "orbits": float(orbits),
        "steps": M,
        "mean_stage_cost": float(costs.mean()),
        "mean_stage_cost_after_first_orbit": float(costs[steps_per_orbit:].mean()) if M > steps_per_orbit else None,
        "last_orbit_mean_stage_cost": float(costs[-steps_per_orbit:].mean()),
        "terminal_orbit_mean_stage_cost": terminal_orbit_average(run),
        "regime_stage_cost": regime.stage_cost,
        "certificate_bound_on_mean": float(bound),
        "certified_share": shares["certified_share"],
        "mean_stage_cost_per_orbit": [
            float(costs[k : k + steps_per_orbit].mean()) for k in range(0, M, steps_per_orbit)
        ],
    }
