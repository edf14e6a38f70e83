"""The benchmark's typed results: one record per measurement, JSON-ready through :mod:`.bench_json`.

Times are in ms per solve (``*_ms``), in s per run (``*_s``) or in us (``*_us``); a value that could not be
measured in a run (no step where both solves converged, a series of one size) is NaN, never a number that
looks measured.  ``status_counts`` map a :class:`~drake_inspect.mpc.solution.SolverStatus` name to its steps,
``plan_source_counts`` a :class:`~drake_inspect.mpc.safety.PlanSource` word to its steps.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Iterable, Sequence

import numpy as np

from drake_inspect.mpc.solution import MpcSolution, SolverStatus
from drake_inspect.sim.closed_loop import ClosedLoopRun
from drake_inspect.studies.benchmark.budget import Budget

NAN = float("nan")


def status_counts(statuses: Iterable) -> dict[str, int]:
    """Steps per SolverStatus name, every status listed (0 where none)."""
    statuses = [SolverStatus(int(s)) for s in statuses]
    return {s.name: statuses.count(s) for s in SolverStatus}


def converged_share(counts: dict[str, int]) -> float:
    """Share of the steps at status 1 (CONVERGED)."""
    return counts[SolverStatus.CONVERGED.name] / sum(counts.values())


def growth_exponent(sizes: Sequence[float], times: Sequence[float]) -> float:
    """p of the least-squares fit time ~ size^p (log-log); NaN with fewer than two sizes or a non-finite time."""
    if len(set(sizes)) < 2 or not np.all(np.isfinite(times)):
        return NAN
    return float(np.polyfit(np.log(sizes), np.log(times), 1)[0])


def largest(values: Sequence[float]) -> float:
    """max(values); NaN for none."""
    return float(max(values)) if len(values) else NAN


@dataclasses.dataclass
class SolveStats:
    """A solve-time statistic over a series of solves (one per closed-loop step, or per replayed input)."""

    steps: int  # solves in the series
    median_ms: float  # median solve time, ms
    p90_ms: float  # 90th percentile, ms
    max_ms: float  # ms
    total_s: float  # sum of the solve times, s
    median_iterations: float  # the solver's iterations (SNOPT major, IPOPT), median
    mean_iterations: float
    median_ms_per_iteration: float  # per solve its time over its own iterations, then the median, ms

    @classmethod
    def of(cls, solve_times_s: Sequence[float], iterations: Sequence[float]) -> SolveStats:
        t = 1e3 * np.asarray(solve_times_s, float)
        its = np.asarray(iterations, float)
        return cls(
            steps=int(t.size),
            median_ms=float(np.median(t)),
            p90_ms=float(np.percentile(t, 90)),
            max_ms=float(t.max()),
            total_s=float(t.sum() / 1e3),
            median_iterations=float(np.median(its)),
            mean_iterations=float(its.mean()),
            median_ms_per_iteration=float(np.median(t / np.maximum(its, 1.0))),
        )

    @classmethod
    def of_solutions(cls, solutions: Sequence[MpcSolution]) -> SolveStats:
        return cls.of([s.solve_time_s for s in solutions], [s.iterations for s in solutions])


@dataclasses.dataclass
class ClosedLoopTiming:
    """A closed-loop timing: one run of the Drake diagram (:func:`~drake_inspect.sim.closed_loop.run_closed_loop`)."""

    solver: str  # the solver that ran (after resolve_solver's fallback)
    solve: SolveStats  # per step
    status_counts: dict[str, int]
    converged_share: float  # of the steps at status 1
    plan_source_counts: dict[str, int]  # the plans followed
    samples_inside_r_min: int  # samples t_i inside r_min beyond the check's tolerance
    min_distance_at_samples_km: float
    min_distance_continuous_km: float  # between samples too (the ZOH trajectory at 1 s)
    points_never_seen: list[int]
    safety_failures: list[str]  # ClosedLoopRun.safety_failures: empty for a safe run
    inspection_failures: list[str]  # ClosedLoopRun.inspection_failures: empty where the inspection was done
    closed_loop_wall_s: float  # simulating [0, t_f]
    build_s: float  # building the diagram and the Simulator, before the clock starts

    @classmethod
    def of(cls, run: ClosedLoopRun) -> ClosedLoopTiming:
        summary = run.summary()
        counts = status_counts(run.solver_status)
        return cls(
            solver=run.solver,
            solve=SolveStats.of(run.solve_time_s, run.iterations),
            status_counts=counts,
            converged_share=converged_share(counts),
            plan_source_counts=summary["plan_source_counts"],
            samples_inside_r_min=run.samples_inside_r_min,
            min_distance_at_samples_km=summary["min_distance_at_samples_km"],
            min_distance_continuous_km=summary["min_distance_continuous_km"],
            points_never_seen=run.points_never_seen,
            safety_failures=run.safety_failures(),
            inspection_failures=run.inspection_failures(),
            closed_loop_wall_s=run.wall_time_s,
            build_s=run.build_time_s,
        )


@dataclasses.dataclass
class RepeatedClosedLoop:
    """The project's closed loop run several times (the machine is noisy).

    ``run`` is the run of median wall time; the glue fraction is the median of the runs' own fractions (the
    median-wall run need not have the median fraction).
    """

    run: ClosedLoopTiming
    solver_fraction: float  # of the closed loop's wall time inside the solver, 1 - glue_fraction
    glue_fraction: float  # Simulator, logging and Python outside the solver, share of the wall time
    repeats_wall_s: list[float]
    repeats_glue_fraction: list[float]


@dataclasses.dataclass
class LoopComparison:
    """A comparison of J*: the project's program solved on the literal closed loop's inputs, step by step."""

    paired_median_speedup: float  # median literal solve / median project solve on the same inputs
    steps_both_converged: int
    max_relative_difference: float  # |J*_literal - J*_project| / |J*_project|
    # The same without the constant S tr(Gamma_0) both costs carry.
    max_relative_difference_excluding_S_tr_Gamma0: float
    max_first_thrust_difference_N: float  # max |beta_0 literal - beta_0 project|, any axis, N


@dataclasses.dataclass
class LiteralClosedLoop:
    """The paper's loop in numpy (ReferenceLoop) with the literal transcription deciding the thrust."""

    solver: str
    solve: SolveStats  # the solver call alone
    per_step_with_build: SolveStats  # build + solve (the literal program is new at every step)
    status_counts: dict[str, int]
    # Build, solve and the plant and covariance step of every step; not the project's solves that share the loop.
    closed_loop_wall_s: float
    value_comparison: dict[str, LoopComparison]  # "project_<solver>"


@dataclasses.dataclass
class ReferenceAccuracy:
    """A comparison of J* the other way round: the literal (IPOPT) on the project SNOPT closed loop's inputs."""

    steps: int
    status_counts: dict[str, int]  # the literal's
    steps_both_converged: int
    max_relative_difference: float  # of the reported J*, relative to the project's
    median_relative_difference: float
    # J of eq. 22 re-evaluated at the literal plan (ConstraintCheck.cost), relative to the project's J*.
    max_relative_difference_reevaluated: float
    largest_literal_improvement_reevaluated: float  # 0 where no literal plan beats the project's optimum
    max_first_thrust_difference_N: float


@dataclasses.dataclass
class StartStats:
    """One way of starting the project's program, replayed on the inputs of a closed loop."""

    solve: SolveStats
    status_counts: dict[str, int]


@dataclasses.dataclass
class WarmVersusCold:
    """Warm (the shifted plan) against cold starts of the project's program on the same inputs."""

    warm: StartStats  # the previous solve's plan shifted (cold after a failed solve)
    cold: StartStats  # the paper's zero-thrust guess at every step
    cold_zero_plan: StartStats  # an all-zero plan at every step
    # "approach" (t < APPROACH_END_S) and "station_keeping" -> start name -> median iterations.
    median_iterations_by_phase: dict[str, dict[str, float]]
    warm_to_cold_median_iterations: float
    warm_to_cold_median_time: float
    warm_to_cold_mean_iterations: float
    warm_to_cold_zero_plan_median_iterations: float
    warm_to_cold_zero_plan_median_time: float
    warm_to_cold_zero_plan_mean_iterations: float


@dataclasses.dataclass
class GrowthRow:
    """One size of a growth series: its solves, and the time per call where the series times the whole call."""

    size: int  # the horizon N or the number of points a
    solve: SolveStats
    status_counts: dict[str, int]
    median_call_ms: float  # the whole call (project: solve, channels, check; literal: build + solve); else NaN
    median_ms_converged_steps: float  # the steps at status 1 alone; NaN where none converged

    @classmethod
    def of(
        cls,
        size: int,
        solve_times_s: Sequence[float],
        iterations: Sequence[float],
        statuses: Sequence,
        call_times_s: Sequence[float] = (),
    ) -> GrowthRow:
        times = 1e3 * np.asarray(solve_times_s, float)
        converged = times[np.asarray(statuses, int) == SolverStatus.CONVERGED]
        return cls(
            size=size,
            solve=SolveStats.of(solve_times_s, iterations),
            status_counts=status_counts(statuses),
            median_call_ms=1e3 * float(np.median(call_times_s)) if len(call_times_s) else NAN,
            median_ms_converged_steps=float(np.median(converged)) if converged.size else NAN,
        )

    @classmethod
    def of_solutions(cls, size: int, solutions: Sequence[MpcSolution], call_times_s: Sequence[float] = ()) -> GrowthRow:
        return cls.of(
            size,
            [s.solve_time_s for s in solutions],
            [s.iterations for s in solutions],
            [s.status for s in solutions],
            call_times_s,
        )


@dataclasses.dataclass
class GrowthSeries:
    """A growth series: how a time grows with the size (the exponent p of time ~ size^p)."""

    size: str  # what the rows' size is: "horizon_steps" or "points"
    fitted_on: str  # the time growth_exponent is fitted on: "median_ms" (solve) or "median_call_ms"
    rows: list[GrowthRow]
    growth_exponent: float
    growth_exponent_solver_time: float  # of the median solve
    growth_exponent_per_iteration: float  # of the median time per iteration
    # Of the converged steps' median (a stalled step takes the iteration limit's time); NaN if a row has none.
    growth_exponent_converged_steps: float

    @classmethod
    def fit(cls, size: str, rows: list[GrowthRow], fitted_on: str = "median_ms") -> GrowthSeries:
        sizes = [r.size for r in rows]
        fitted = [r.median_call_ms if fitted_on == "median_call_ms" else r.solve.median_ms for r in rows]
        return cls(
            size=size,
            fitted_on=fitted_on,
            rows=rows,
            growth_exponent=growth_exponent(sizes, fitted),
            growth_exponent_solver_time=growth_exponent(sizes, [r.solve.median_ms for r in rows]),
            growth_exponent_per_iteration=growth_exponent(sizes, [r.solve.median_ms_per_iteration for r in rows]),
            growth_exponent_converged_steps=growth_exponent(sizes, [r.median_ms_converged_steps for r in rows]),
        )


@dataclasses.dataclass
class SafetyRun:
    """The paper's closed loop with one of the safety variants' mpc fields, its solve times pooled over runs."""

    variant: str  # a key of safety.SAFETY_VARIANTS
    solver: str
    runs: int
    solve: SolveStats  # pooled over the runs
    median_solve_ratio_to_paper: float  # median solve / the paper variant's with the same solver; NaN for it
    status_counts: dict[str, int]  # of the first run (as below)
    plan_source_counts: dict[str, int]
    min_distance_at_samples_km: float
    min_distance_continuous_km: float
    continuous_dip_km: float  # r_min - min_distance_continuous_km: how deep the continuous trajectory goes inside
    total_delta_v_m_s: float
    final_covariance_trace_km2: float
    build_s: float  # median over the runs


@dataclasses.dataclass
class FallbackRecheck:
    """The fallback re-check of every step (its cost, violations and holds), every feature off."""

    steps: int
    median_us: float
    max_us: float
    fraction_of_median_solve: float


@dataclasses.dataclass
class SafetyFeatures:
    runs: dict[str, SafetyRun]  # "<variant>_<solver>"
    fallback_recheck: FallbackRecheck


@dataclasses.dataclass
class PaperSection:
    """Table 1's scenario: the project's formulation against the literal transcription of eqs. 22-33."""

    steps: int  # of the closed loop
    min_distance_km: float  # r_min
    project: dict[str, RepeatedClosedLoop]  # solver ->
    literal: dict[str, LiteralClosedLoop]  # solver ->
    speedup_project_snopt_vs_literal_ipopt: float  # median solve per step, literal IPOPT / project SNOPT
    reference_accuracy: ReferenceAccuracy
    warm_versus_cold: dict[str, WarmVersusCold]  # solver (budget.warm_start_solvers) ->
    # "project_<solver>" (from x(t_0)), "project_<solver>_station_keeping", "literal_ipopt".
    horizon_growth: dict[str, GrowthSeries]
    point_growth: dict[str, GrowthSeries]  # "project_snopt", "literal_ipopt"
    safety: SafetyFeatures


@dataclasses.dataclass
class ValueComparison:
    """A comparison of J* on one problem: signed (J*_project - J*_literal) / |J*_literal| where both converged."""

    steps_both_converged: int
    max_relative_difference: float  # of the magnitudes
    median_relative_difference: float
    largest_project_improvement: float  # 0 where the project's optimum is nowhere cheaper than the literal's

    @classmethod
    def of(cls, differences: Sequence[float]) -> ValueComparison:
        magnitudes = np.abs(differences)
        return cls(
            steps_both_converged=len(differences),
            max_relative_difference=largest(magnitudes),
            median_relative_difference=float(np.median(magnitudes)) if len(differences) else NAN,
            largest_project_improvement=max(0.0, -min(differences)) if len(differences) else NAN,
        )


@dataclasses.dataclass
class LiteralAtStates:
    """The literal full-block transcription with one solver at states of the project's SNOPT closed loop."""

    solve: SolveStats
    per_step_with_build: SolveStats
    status_counts: dict[str, int]
    # "project_snopt_cold" (the same zero-thrust guess) and "project_snopt_from_literal_plan" (one optimum).
    value_comparison: dict[str, ValueComparison]


@dataclasses.dataclass
class GeometryLiteral:
    steps: list[int]  # the indices of the project SNOPT loop's steps solved
    project_snopt_loop_median_ms_at_these_steps: float
    project_snopt_cold_status_counts: dict[str, int]  # the project's program on the paper's problem, cold
    solvers: dict[str, LiteralAtStates]


@dataclasses.dataclass
class GeometryScenario:
    """One geometry scenario: the project's closed loops and the literal at their states."""

    project: dict[str, ClosedLoopTiming]  # solver ->
    literal: GeometryLiteral
    speedup_project_snopt_vs_literal_ipopt: float  # median solve; NaN where the literal IPOPT was not run


@dataclasses.dataclass
class GeometryPointGrowth:
    """The project's SNOPT closed loop on camera.yaml per point count (8 corners, then face points)."""

    series: GrowthSeries
    median_ratio_98_to_8: float  # NaN unless both counts ran


@dataclasses.dataclass
class GeometrySection:
    scenarios: dict[str, GeometryScenario]  # "camera", "sunlit"
    point_growth: GeometryPointGrowth


@dataclasses.dataclass
class ScenarioTiming:
    """The closed loop of one scenario file, per solver (``--scenario``)."""

    path: str
    duration_s: float
    steps: int
    loops: dict[str, ClosedLoopTiming]  # solver ->


@dataclasses.dataclass
class TargetVerdict:
    """A target judged on one report: the value read from its record field and whether it holds."""

    name: str
    field: str  # the dotted path in the report the value was read from
    comparison: str  # ">=", "<=", "<" or "=="
    threshold: float
    value: float
    held: bool | None  # None: not measured in this run (the value is NaN)
    meaning: str


@dataclasses.dataclass
class Machine:
    cpu: str
    cpus: int
    load_average_start: list[float]
    load_average_end: list[float]
    python: str
    drake: str


@dataclasses.dataclass
class BenchmarkReport:
    """One benchmark run: what ran, on which machine, its records and its targets' verdicts (bench.json)."""

    machine: Machine
    budget: Budget | None  # None for --scenario
    quick: bool  # the quick budget
    sections: list[str]  # the sections run ("paper", "geometry"), or ["scenario"]
    paper: PaperSection | None
    geometry: GeometrySection | None
    scenario: ScenarioTiming | None
    targets: list[TargetVerdict]
    benchmark_wall_s: float
