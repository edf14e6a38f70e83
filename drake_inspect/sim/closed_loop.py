"""Runs the inspection diagram with Drake's Simulator and turns its logs into per-step data."""

from __future__ import annotations

import dataclasses
import functools
import time
from collections import Counter
from collections.abc import Callable
from importlib.metadata import version

import numpy as np
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import DiagramBuilder, EventStatus

from drake_inspect.dynamics.hcw import discretize_hcw
from drake_inspect.dynamics.zoh import dense_arcs, dense_trajectory
from drake_inspect.estimation.kalman import block_traces, normalized_estimation_error_squared
from drake_inspect.interrupts import deferred_interrupts, raise_pending_interrupt
from drake_inspect.mpc.check import CHECK_TOLERANCES
from drake_inspect.mpc.params import terminal_slack
from drake_inspect.mpc.safety import PlanSource
from drake_inspect.mpc.solution import SolverStatus
from drake_inspect.mpc.solvers import resolve_solver
from drake_inspect.mpc.terminal_covariance import CoastTraceBound, coast_bound_applies, coast_trace_bound
from drake_inspect.scenario import Scenario
from drake_inspect.sensing.model import MeasurementModel
from drake_inspect.sim.diagram import DECIDED_BEFORE_SAMPLE, BuildInspectionDiagram, InspectionLoop
from drake_inspect.systems.integrator import configure_integrator
from drake_inspect.systems.orbital_plant import OrbitalPlant

#: A run that follows recovery (or last-resort) plans at more than this share of its steps is not
#: doing the paper's problem but fighting its way back to it: from a start the horizon cannot reach
#: (20 km out) or with a horizon too short for the constraints, the whole run.  The nominal paper
#: run has none; a short disturbance, a few steps, stays below 10% of a 93-step orbit.
MAX_RECOVERY_SHARE = 0.10
#: With mpc.keep_out_between_samples > 0 the scenario asks for continuous keep-out: a continuous
#: trajectory more than this inside r_min (km) counts as unsafe (K too small for dt, the sub-samples
#: too far apart at the speeds flown; or a plant that does not fly the plan: faults, navigation error).
CONTINUOUS_KEEP_OUT_MARGIN_KM = 1e-3
#: A run whose final covariance trace tr P(t_M-1) exceeds this many times the terminal bound Gamma_f
#: (mpc.terminal_covariance_trace_km2) has missed the inspection (ClosedLoopRun.inspection_failures).  An order
#: of magnitude: the soft terminal bound lets the geometry scenarios end above Gamma_f (2-4.4 times on one orbit),
#: and a sample lost at the end adds W per point (5 times in the dispersed Monte Carlo); a point left unmeasured
#: for k steps adds 3 k W to the trace (W = 1e-6 km^2 per step: 30 steps are 18 times a Gamma_f of 5e-6).
MAX_TERMINAL_COVARIANCE_MISS = 10.0
#: Sub-steps per dt for the continuous trajectory between samples (1 s at dt = 60 s).
_DENSE_SUBSTEPS = 60


@dataclasses.dataclass
class ClosedLoopRun:
    """One row per MPC step i: the data the controller used at t_i and what it did."""

    scenario: Scenario
    solver: str
    times_s: np.ndarray  # (M,) t_i, s
    states: np.ndarray  # (M, 6) x(t_i), km and km/s
    commanded_thrust_N: np.ndarray  # (M, 3) the controller's command on [t_i, t_i + dt) (beta_0 of step i), N
    measurement_variance_km2: np.ndarray  # (M,) mean eigenvalue tr(V)/(3a) of the sensor's V_j at t_i (Psi_0), km^2
    covariance_km2: np.ndarray  # (M, 9a) P(t_i) blocks, row-major, km^2
    covariance_trace_km2: np.ndarray  # (M,) tr P(t_i), km^2
    value: np.ndarray  # (M,) J* of step i
    solver_status: np.ndarray  # (M,) SolverStatus of step i
    solve_time_s: np.ndarray  # (M,) s
    iterations: np.ndarray  # (M,)
    planned_states: np.ndarray  # (M, N+1, 6) plan made at t_i, row k = alpha_k (row 0 = navigation_states[i]), km, km/s
    planned_thrust_N: np.ndarray  # (M, N, 3) that plan's thrust beta_k, N
    plan_source: np.ndarray  # (M,) str: the plan followed at step i, a PlanSource word (solved, fallback, ...)
    points_km: np.ndarray  # (a, 3) true points of interest, km
    end_time_s: float  # t_f, s
    dense_times_s: np.ndarray  # (K,) s, the continuous trajectory between samples
    dense_positions_km: np.ndarray  # (K, 3) km
    wall_time_s: float  # s, simulating [0, t_f] (AdvanceTo and the final publish)
    build_time_s: float  # s, building the diagram and the Simulator, before wall_time_s
    navigation_states: np.ndarray  # (M, 6) the state the controller saw at t_i (x(t_i) plus navigation error)
    applied_thrust_N: np.ndarray  # (M, 3) thrust the plant received on [t_i, t_i + dt) (thruster faults), N
    estimates_km: np.ndarray  # (M, 3a) the filter's point estimates at t_i (the posterior), km
    true_points_km: np.ndarray  # (M, 3a) the true point positions theta(t_i), km
    visible: np.ndarray  # (M, a) 1 where the posterior at t_i absorbed a measurement of the point (0 at t_0)
    noise_covariance_km2: np.ndarray  # (M, 9a) the sensor's V_j blocks at t_i, row-major, km^2 (absorbed where visible)
    # (M,) sigma = max(0, tr(Gamma_N) / Gamma_f - 1) of the plan followed at t_i (0 where the bound holds).
    terminal_slack: np.ndarray = dataclasses.field(default_factory=lambda: np.zeros(0))
    # (M, 3) s(t_i), unit, LVLH, where a gate uses the sun (illumination or sun exclusion); else None.
    sun_directions: np.ndarray | None = None
    # (M, 3, 3) R(t_i), LVLH from body, where the target tumbles; else None.
    target_rotations: np.ndarray | None = None
    # Samples t_1.. lost to the dropout fault (from the sensor's draws: a sample every gate hides is not lost).
    samples_lost: int = 0
    # (M, 12) [target, agent] ECI states at t_i, km and km/s, under an orbital truth; else None.
    inertial_states: np.ndarray | None = None
    # (M,) True where Earth's shadow hides the sun at t_i (sensor.shadow_model); None without a shadow.
    in_shadow: np.ndarray | None = None
    # (M, N+1) km^2: tr(Gamma_k) of the plan followed at t_i, k = 0..N (what the plan expected of the filter).
    planned_covariance_trace_km2: np.ndarray | None = None
    # (K, 2) s: [entry, exit) of each shadow over [0, t_f] (Sunlight.shadow_intervals, 1 s grid).
    shadow_intervals_s: np.ndarray = dataclasses.field(default_factory=lambda: np.zeros((0, 2)))
    # Measurements t_1.. the shadow alone took: points every other gate and the dropout passed, in shadow.
    measurements_lost_to_shadow: int = 0
    # (M, 4) the certificate of the step t_{i-1} -> t_i (mpc.certificate.Certificate; NaN in row 0): columns
    # shifted_feasible (1/0), value_decrease and tail_bound (eq. 22's units), certified (1/0).
    certificate: np.ndarray = dataclasses.field(default_factory=lambda: np.zeros((0, 4)))

    @property
    def shifted_feasible(self) -> np.ndarray:
        """(M,) 1 where the previous followed plan, shifted, passed the check at t_i; 0 where not; NaN at t_0."""
        return self.certificate[:, 0]

    @property
    def value_decrease(self) -> np.ndarray:
        """(M,) J(i) - J(i-1) + l_{i-1}, eq. 22's units; NaN at t_0."""
        return self.certificate[:, 1]

    @property
    def tail_bound(self) -> np.ndarray:
        """(M,) the tail term the theory allows value_decrease (mpc.certificate); NaN at t_0."""
        return self.certificate[:, 2]

    @property
    def certified(self) -> np.ndarray:
        """(M,) 1 where the step to t_i is certified (shifted plan feasible, the value within its bound); NaN at t_0."""
        return self.certificate[:, 3]

    def certificate_shares(self) -> dict[str, float | None]:
        """Shares of the steps with a certificate (t_1..) that are certified and whose shifted plan is feasible."""
        defined = np.isfinite(self.shifted_feasible)
        if not defined.any():
            return {"certified_share": None, "shifted_feasible_share": None}
        return {
            "certified_share": float(self.certified[defined].mean()),
            "shifted_feasible_share": float(self.shifted_feasible[defined].mean()),
        }

    @functools.cached_property
    def last_plan_coast_bound(self) -> CoastTraceBound | None:
        """The filter's prior-free bound on its covariance, were the agent to coast from its last plan's end.

        :func:`~drake_inspect.mpc.terminal_covariance.coast_trace_bound` (hard gates, the nominal filter) on
        the orbit that alpha_N of the last followed plan lies on (ydot set to -2 n x, as the check judges it),
        from t_N: at every sample from one period after t_N on, for all time, whatever the covariance then.
        None where it does not apply: ``mpc.terminal_set`` paper (alpha_N on no periodic orbit), a recovery
        or last-resort plan (the set not posed), an orbital truth or a tumbling target (nothing repeats with
        T) and measurement dropout (the filter skips updates).  Infinite for a point the orbit leaves unseen.
        """
        p = self.scenario
        last = PlanSource[str(self.plan_source[-1]).upper()]
        if p.mpc.terminal_set != "nmt" or last not in (PlanSource.SOLVED, PlanSource.FALLBACK):
            return None
        model = MeasurementModel.from_scenario(p)
        if not coast_bound_applies(p, model):
            return None
        terminal = self.planned_states[-1, -1].copy()
        terminal[4] = -2.0 * p.plant.mean_motion_rad_s * terminal[0]
        start = float(self.times_s[-1]) + (len(self.planned_states[-1]) - 1) * p.time_step_s
        return coast_trace_bound(model, p.plant, terminal, start, p.time_step_s, p.estimator.process_noise_km2)

    def hcw_one_step_errors(self) -> np.ndarray:
        """x(t_{i+1}) - (A_d x(t_i) + B_d u_i), (M-1, 6) km and km/s: the truth against the MPC's one-step HCW
        prediction from the true state under the applied thrust (zero but for the integrator's error under hcw)."""
        A, B = discretize_hcw(self.scenario.plant, self.scenario.time_step_s)
        predicted = self.states[:-1] @ A.T + self.applied_thrust_N[:-1] @ B.T
        return self.states[1:] - predicted

    @property
    def estimation_errors_km(self) -> np.ndarray:
        """Estimate minus truth per step and point, (M, a, 3) km."""
        return (self.estimates_km - self.true_points_km).reshape(len(self.times_s), -1, 3)

    def nees(self) -> np.ndarray:
        """e^T P^-1 e per step and point, (M, a): chi-square with 3 degrees of freedom if the filter is consistent."""
        blocks = self.covariance_km2.reshape(len(self.times_s), -1, 3, 3)
        return normalized_estimation_error_squared(self.estimation_errors_km, blocks)

    def summary(self) -> dict:
        """The numbers of summary.json (units in the keys)."""
        p = self.scenario
        arc = np.diff(np.append(self.times_s, self.end_time_s))
        # |F|_2 is the delta-v of one steerable thruster; with the paper's per-axis bound the
        # thrust comes from three axis thrusters, whose propellant follows |F|_1.
        impulse = arc / p.plant.agent_mass_kg
        delta_v = float(np.sum(np.linalg.norm(self.commanded_thrust_N, axis=1) * impulse))
        delta_v_axes = float(np.sum(np.abs(self.commanded_thrust_N).sum(axis=1) * impulse))
        distances = np.linalg.norm(self.states[:, :3], axis=1)
        near = np.flatnonzero(distances <= 1.01 * p.mpc.min_distance_km)
        counts = Counter(int(s) for s in self.solver_status)
        applied_delta_v = float(np.sum(np.linalg.norm(self.applied_thrust_N, axis=1) * impulse))
        sources = Counter(self.plan_source.tolist())
        return {
            "scenario": dataclasses.asdict(p),
            "solver": self.solver,
            "drake_version": version("drake"),
            "steps": len(self.times_s),
            "duration_s": self.end_time_s,
            "total_delta_v_m_s": delta_v,
            "total_delta_v_per_axis_sum_m_s": delta_v_axes,
            "applied_delta_v_m_s": applied_delta_v,
            "samples_lost": self.samples_lost,
            "samples_in_shadow": 0 if self.in_shadow is None else int(self.in_shadow.sum()),
            "measurements_lost_to_shadow": self.measurements_lost_to_shadow,
            "hcw_one_step_position_error_max_m": float(
                1e3 * np.linalg.norm(self.hcw_one_step_errors()[:, :3], axis=1).max(initial=0.0)
            ),
            "max_navigation_error_km": float(np.abs(self.navigation_states[:, :3] - self.states[:, :3]).max()),
            "non_finite_values": self.non_finite_count(),
            "time_to_within_1pct_of_r_min_s": float(self.times_s[near[0]]) if near.size else None,
            "final_covariance_trace_km2": float(self.covariance_trace_km2[-1]),
            "points_never_seen": self.points_never_seen,
            "max_final_point_trace_km2": float(self.final_point_traces_km2.max()),
            "late_max_point_trace_mean_km2": self.late_max_point_trace_mean_km2,
            "max_terminal_slack": float(self.terminal_slack.max()) if self.terminal_slack.size else 0.0,
            "final_measurement_variance_km2": float(self.measurement_variance_km2[-1]),
            "min_distance_at_samples_km": float(distances.min()),
            "min_distance_continuous_km": float(np.linalg.norm(self.dense_positions_km, axis=1).min()),
            "max_thrust_N": float(np.abs(self.commanded_thrust_N).max()),
            "solver_status_counts": {SolverStatus(s).name: counts.get(int(s), 0) for s in SolverStatus},
            "plan_source_counts": {s.word: sources.get(s.word, 0) for s in PlanSource},
            "recovery_share": self.recovery_share,
            **self.certificate_shares(),
            **_coast_bound_fields(self.last_plan_coast_bound),
            "samples_inside_r_min": self.samples_inside_r_min,
            "final_distance_km": float(distances[-1]),
            "safety_failures": self.safety_failures(),
            "inspection_failures": self.inspection_failures(),
            "solve_time_median_s": float(np.median(self.solve_time_s)),
            "solve_time_max_s": float(np.max(self.solve_time_s)),
            "iterations_median": self.iterations_median,
            "wall_time_s": self.wall_time_s,
            "build_time_s": self.build_time_s,
        }

    @property
    def iterations_median(self) -> float | None:
        """Median major (SNOPT) or outer (IPOPT) iterations per step whose count is known (None: none is).

        Unlike the solve time, it does not depend on the machine's load."""
        known = self.iterations[self.iterations >= 0]
        return float(np.median(known)) if known.size else None

    @property
    def late_max_point_trace_mean_km2(self) -> float:
        """Mean over the steps of the run's second half (t_i >= t_(M-1) / 2) of max_j tr P_j(t_i), km^2: the
        regime's: the final instant's swings with the phase at which the run stops (3x on tumbling.yaml)."""
        late = self.times_s >= self.times_s[-1] / 2
        return float(block_traces(self.covariance_km2[late]).max(axis=1).mean())

    @property
    def final_point_traces_km2(self) -> np.ndarray:
        """tr P_j(t_M-1) of each point, (a,) km^2."""
        return block_traces(self.covariance_km2[-1])

    @property
    def samples_inside_r_min(self) -> int:
        """Samples t_i with |r| < r_min by more than the check's tolerance (CHECK_TOLERANCES constraint tolerances)."""
        mpc = self.scenario.mpc
        margin = CHECK_TOLERANCES * mpc.constraint_tolerance * mpc.min_distance_km
        return int(np.count_nonzero(np.linalg.norm(self.states[:, :3], axis=1) < mpc.min_distance_km - margin))

    @property
    def recovery_share(self) -> float:
        """Share of the steps that followed a recovery or last-resort plan."""
        words = (PlanSource.RECOVERY.word, PlanSource.LAST_RESORT.word)
        return float(np.isin(self.plan_source, words).mean())

    def safety_failures(self) -> list[str]:
        """What makes this run unsafe, one phrase each (empty if nothing).

        Inside r_min at a sample (beyond the check's tolerance); with
        keep_out_between_samples > 0, the continuous trajectory more than
        CONTINUOUS_KEEP_OUT_MARGIN_KM inside r_min; recovery or last-resort
        plans at more than MAX_RECOVERY_SHARE of the steps.
        """
        failures = []
        if self.samples_inside_r_min:
            closest = float(np.linalg.norm(self.states[:, :3], axis=1).min())
            failures.append(
                f"{self.samples_inside_r_min} sample(s) inside r_min = {1e3 * self.scenario.mpc.min_distance_km:g} m "
                f"(closest {1e3 * closest:.1f} m)"
            )
        mpc = self.scenario.mpc
        continuous = float(np.linalg.norm(self.dense_positions_km, axis=1).min())
        if mpc.keep_out_between_samples > 0 and continuous < mpc.min_distance_km - CONTINUOUS_KEEP_OUT_MARGIN_KM:
            failures.append(
                f"the continuous trajectory reaches {1e3 * continuous:.1f} m, inside r_min between samples "
                f"despite {mpc.keep_out_between_samples} sub-samples per dt (too sparse for dt, or the plant "
                "differs from the prediction: faults, navigation error)"
            )
        if self.recovery_share > MAX_RECOVERY_SHARE:
            failures.append(
                f"recovery or last-resort plans at {self.recovery_share:.0%} of the steps "
                f"(more than {MAX_RECOVERY_SHARE:.0%})"
            )
        return failures

    @property
    def points_never_seen(self) -> list[int]:
        """Indices j of the points no posterior absorbed a measurement of."""
        return [int(j) for j in np.flatnonzero(self.visible.max(axis=0) == 0)]

    def inspection_failures(self) -> list[str]:
        """How this run missed the inspection, one phrase each (empty if it did not): points never
        seen, or a final covariance trace above MAX_TERMINAL_COVARIANCE_MISS times Gamma_f."""
        failures = []
        traces = self.final_point_traces_km2
        never = self.points_never_seen
        if never:
            failures.append(
                f"{len(never)} of {len(traces)} points never seen ({_index_list(never)}; final tr P_j up to "
                f"{traces[never].max():.3g} km^2)"
            )
        final, bound = float(self.covariance_trace_km2[-1]), self.scenario.mpc.terminal_covariance_trace_km2
        if final > MAX_TERMINAL_COVARIANCE_MISS * bound:
            worst = int(np.argmax(traces))
            seen = np.flatnonzero(self.visible[:, worst] > 0)
            last = f"last measured at t = {self.times_s[seen[-1]]:.0f} s" if seen.size else "never measured"
            failures.append(
                f"final covariance trace {final:.3g} km^2 is {final / bound:.3g} times the terminal bound "
                f"Gamma_f = {bound:.3g} km^2 (more than {MAX_TERMINAL_COVARIANCE_MISS:g}); the largest per point "
                f"{traces[worst]:.3g} km^2, point {worst}, {last}"
            )
        return failures

    def non_finite_count(self) -> int:
        """NaN or infinite entries in the per-step data (states, thrust, covariance, estimates, values)."""
        arrays = (
            self.states,
            self.commanded_thrust_N,
            self.covariance_km2,
            self.estimates_km,
            self.value,
            self.solve_time_s,
        )
        return int(sum(np.count_nonzero(~np.isfinite(a)) for a in arrays))


def _coast_bound_fields(bound: CoastTraceBound | None) -> dict:
    # JSON has no infinity: a point the coast leaves unseen is listed, and the total is then null.
    if bound is None:
        return {"last_plan_coast_bound_km2": None, "last_plan_coast_unseen_points": None}
    unseen = np.flatnonzero(np.isinf(bound.point_km2)).tolist()
    return {"last_plan_coast_bound_km2": None if unseen else bound.total_km2, "last_plan_coast_unseen_points": unseen}


def _index_list(indices: list[int]) -> str:
    """ "point 3", "points 0-2, 5, 7-9": every index, runs of consecutive ones as ranges."""
    runs = []
    for j in indices:
        if runs and j == runs[-1][1] + 1:
            runs[-1][1] = j
        else:
            runs.append([j, j])
    words = ", ".join(str(a) if a == b else f"{a}-{b}" for a, b in runs)
    return f"point{'s' if len(indices) > 1 else ''} {words}"


def run_closed_loop(
    scenario: Scenario,
    monitor: Callable[[float], None] | None = None,
    prebuild: Callable[[DiagramBuilder, InspectionLoop], None] | None = None,
) -> ClosedLoopRun:
    """Builds the diagram, simulates t in [0, t_f] and returns the per-step data.

    ``monitor(t)`` is called after every simulator step (e.g. a progress bar).  ``prebuild(builder,
    loop)`` may add systems to the diagram before it is built (a live viewer; see
    :func:`~drake_inspect.sim.diagram.BuildInspectionDiagram`).  Drake's loggers sample every dt before
    that instant's updates; :func:`step_records` lines every logger up with the step t_i it belongs to.
    """
    scenario.validate()
    solver = resolve_solver(scenario.mpc.solver)
    build_start = time.perf_counter()
    diagram, loop, loggers = BuildInspectionDiagram(scenario, prebuild)
    simulator = Simulator(diagram)
    dt = scenario.time_step_s
    configure_integrator(simulator, dt)

    def _monitor(context):
        # Between two steps: where a Ctrl-C or SIGTERM held back during the step's solves is raised.
        raise_pending_interrupt()
        if monitor is not None:
            monitor(context.get_time())
        return EventStatus.Succeeded()

    simulator.set_monitor(_monitor)
    context = simulator.get_mutable_context()
    end_time = scenario.duration_s
    orbital = isinstance(loop.plant, OrbitalPlant)
    if orbital:
        # The truth between samples comes from the integrator's own dense output (cubic Hermite over its
        # steps, which end at every dt): an HCW run keeps its exact ZOH arcs and its steps untouched.
        simulator.Initialize()
        if context.num_continuous_states() != 12:
            raise RuntimeError("the diagram's continuous state must be the OrbitalPlant's alone (12 entries)")
        simulator.get_mutable_integrator().StartDenseIntegration()
    start = time.perf_counter()
    build = start - build_start
    # A KeyboardInterrupt raised inside the solvers' Python costs would reach us as a RuntimeError.
    with deferred_interrupts():
        simulator.AdvanceTo(end_time)
    diagram.ForcedPublish(context)
    wall = time.perf_counter() - start
    truth = simulator.get_mutable_integrator().StopDenseIntegration() if orbital else None

    M = scenario.num_steps
    data = step_records(loggers, context, M, dt)
    states = data["state"]
    applied_thrust = data["applied_thrust"]
    times = data["times_s"]
    if truth is None:
        dense_times, dense_positions = dense_trajectory(
            scenario.plant, dt, times, states, applied_thrust, end_time, _DENSE_SUBSTEPS
        )
    else:
        dense_times = np.concatenate(dense_arcs(dt, times, end_time, _DENSE_SUBSTEPS))
        dense_positions = loop.plant.relative_states(truth.vector_values(dense_times).T)[:, :3]
    # Nothing is absorbed at t_0 (the prior); at t_i the sensor's flags of sample i are the ones absorbed.
    visible = data["visible"].copy()
    visible[0] = 0.0
    model = loop.sensor.model
    uses_sun = model.sensor.illumination or model.sensor.sun_exclusion
    shadowed = model.sensor.shadow_model != "none"
    in_shadow = ~model.sunlight.sunlit(times) if shadowed else None
    return ClosedLoopRun(
        scenario=scenario,
        solver=solver,
        times_s=times,
        states=states,
        commanded_thrust_N=data["thrust"],
        measurement_variance_km2=mean_noise_variance(data["noise_covariance"]),
        covariance_km2=data["covariance"],
        covariance_trace_km2=data["covariance_trace"][:, 0],
        value=data["value"][:, 0],
        solver_status=data["solver_status"][:, 0].astype(int),
        solve_time_s=data["solve_time"][:, 0],
        iterations=data["iterations"][:, 0].astype(int),
        planned_states=data["planned_states"].reshape(M, -1, 6),
        planned_thrust_N=data["planned_thrust"].reshape(M, -1, 3),
        plan_source=np.array([PlanSource(int(s)).word for s in data["plan_source"][:, 0]]),
        points_km=loop.sensor.points_km,
        end_time_s=end_time,
        dense_times_s=dense_times,
        dense_positions_km=dense_positions,
        wall_time_s=wall,
        build_time_s=build,
        navigation_states=data["navigation_state"],
        applied_thrust_N=applied_thrust,
        estimates_km=data["estimate"],
        true_points_km=data["true_points"],
        visible=visible,
        noise_covariance_km2=data["noise_covariance"],
        terminal_slack=np.array(
            [terminal_slack(trace[-1], scenario.mpc) for trace in data["planned_covariance_trace"]]
        ),
        sun_directions=model.sun_direction(times) if uses_sun else None,
        target_rotations=model.target.rotation(times) if model.target.tumbling else None,
        samples_lost=int(sum(not loop.sensor.dropout(i).any() for i in range(1, M))),
        planned_covariance_trace_km2=data["planned_covariance_trace"],
        inertial_states=np.hstack([data["target_inertial_state"], data["agent_inertial_state"]]) if orbital else None,
        in_shadow=in_shadow,
        shadow_intervals_s=model.sunlight.shadow_intervals(end_time) if shadowed else np.zeros((0, 2)),
        measurements_lost_to_shadow=_lost_to_shadow(loop, states, times, in_shadow),
        certificate=data["certificate"],
    )


def _lost_to_shadow(loop: InspectionLoop, states: np.ndarray, times: np.ndarray, in_shadow) -> int:
    # Points at t_1.. in shadow that the dropout and every other gate let through (t_0 absorbs nothing).
    if in_shadow is None:
        return 0
    steps = [i for i in np.flatnonzero(in_shadow) if i > 0]
    hidden = [loop.sensor.dropout(i) * loop.sensor.model.hidden_by_shadow(states[i, :3], times[i]) for i in steps]
    return int(np.count_nonzero(hidden))


def step_records(loggers: dict, context, num_steps: int, time_step_s: float) -> dict[str, np.ndarray]:
    """Every logger's samples lined up with the steps t_i = i dt, i < ``num_steps``: (M, size) each, plus times_s.

    The one place the loggers' timing is undone: a sample at t_i holds the values before the updates at
    t_i, so for the loggers of :data:`~drake_inspect.sim.diagram.DECIDED_BEFORE_SAMPLE` (the controller's
    outputs) step i is the sample at t_{i+1} (or the final forced publish at t_f); for every other logger
    it is the sample at t_i.  Raises RuntimeError if the samples do not fall on the steps.
    """
    M = num_steps
    times = loggers["state"].FindLog(context).sample_times()
    if len(times) < M + 1 or not np.allclose(times[:M], time_step_s * np.arange(M)):
        raise RuntimeError("logger samples do not line up with the MPC steps")
    records = {"times_s": times[:M].copy()}
    for name, logger in loggers.items():
        samples = logger.FindLog(context).data().T
        records[name] = samples[1 : M + 1] if name in DECIDED_BEFORE_SAMPLE else samples[:M]
    return records


def mean_noise_variance(noise_covariance: np.ndarray) -> np.ndarray:
    """tr(V)/(3a) of each row of 9a noise-covariance entries: v itself for the isotropic V_j = v I (km^2)."""
    blocks = noise_covariance.reshape(len(noise_covariance), -1, 3, 3)
    if np.array_equal(blocks, np.broadcast_to(blocks[:, :1, :1, :1] * np.eye(3), blocks.shape)):
        return blocks[:, 0, 0, 0].copy()
    return np.trace(blocks, axis1=2, axis2=3).mean(axis=1) / 3.0
