"""Times the MPC solve: the project's formulation against the literal transcription of eqs. 22-33.

One run, one machine, so every target is a ratio measured in the same run:

* the paper's closed loop, project formulation (Drake diagram, Simulator)
  and literal transcription (exact ZOH step + Kalman covariance step in numpy,
  the literal program deciding the thrust), each with SNOPT and IPOPT;
* J* of both formulations on the same (state, covariance) inputs: along each
  literal closed loop the project's program is solved at the states it visits,
  and the literal one (IPOPT) at the states of the project's SNOPT loop;
* warm (shifted plan) against cold (the paper's zero-thrust guess; an
  all-zero plan) starts of the project's program, replayed on the project's
  SNOPT closed loop;
* growth of the solve time with the horizon N (from the paper's x(t_0) and
  from station keeping) and with the number of points;
* the safety features on the paper run: keep-out between samples (K = 4)
  and passive safety against the paper's samples-only problem (K = 0), and
  the cost of re-checking the fallback at every step;
* geometry (issue 9): camera.yaml and sunlit.yaml (8 corners, N = 8), the
  project's closed loop with SNOPT and IPOPT; the literal full-block
  transcription with both solvers at states of the project's SNOPT loop
  (spread over the run), its J* against the project's program on the same
  problem; growth of the project's SNOPT loop with 8 corners, 26 and 98 face
  points on camera.yaml.

Writes ``bench.json`` into ``--output-dir`` and prints a table.  The paper
sections take about five minutes on two cores; ``--sections`` picks paper,
geometry or both.  ``--quick`` is a smoke run (six literal steps, four
steps per horizon and point count, the literal program up to N = 16; four
geometry steps, the literal at two of them, 8 and 26 points over two steps).
"""

import argparse
import dataclasses
import json
import logging
import os
import platform
import subprocess
import sys
import time
from importlib.metadata import version
from pathlib import Path

import numpy as np

from drake_inspect.cli.progress import ProgressBar
from drake_inspect.dynamics.hcw import discretize_hcw
from drake_inspect.estimation.kalman import vector_to_blocks
from drake_inspect.mpc.check import ConstraintCheck
from drake_inspect.mpc.literal import solve_literal_transcription
from drake_inspect.mpc.program import InspectionMpcProgram
from drake_inspect.mpc.solution import MpcPlan, MpcSolution, SolverStatus
from drake_inspect.scenario import Scenario, load_scenario
from drake_inspect.sensing.model import MeasurementModel
from drake_inspect.sensing.target import cube_face_points
from drake_inspect.sim.closed_loop import run_closed_loop
from drake_inspect.sim.reference_loop import ReferenceLoop

SOLVERS = ("snopt", "ipopt")
HORIZONS = (8, 16, 32, 64)
POINT_COUNTS = (8, 64, 512)
#: Targets of the issue, as ratios measured in one run.
MIN_SPEEDUP = 20.0
MAX_VALUE_RELATIVE_DIFFERENCE = 1e-6
MAX_WARM_TO_COLD_ITERATIONS = 0.5
MAX_GROWTH_EXPONENT = 1.0
MAX_GLUE_FRACTION = 0.2
#: Keep-out between samples (issue 10): with K = 4, median solve <= this times K = 0's, and the
#: continuous trajectory no more than MAX_CONTINUOUS_DIP_KM inside r_min.
MAX_BETWEEN_SAMPLES_SOLVE_RATIO = 1.5
MAX_CONTINUOUS_DIP_KM = 1e-3
#: The safety section's variants of the paper's mpc block; "paper" is the reference of the ratios.
SAFETY_VARIANTS = {
    "paper": {},
    "between_samples_4": {"keep_out_between_samples": 4},
    "between_samples_4_passive_300s": {"keep_out_between_samples": 4, "passive_safety_horizon_s": 300.0},
}
#: The geometry section (issue 9): its scenarios, the point counts of its growth series (8: the cube's
#: corners; more: cube_face_points) and its targets.
SCENARIOS = Path(__file__).resolve().parents[1] / "sims" / "scenarios"
GEOMETRY_SCENARIOS = ("camera", "sunlit")
GEOMETRY_POINT_COUNTS = (8, 26, 98)
MIN_GEOMETRY_CONVERGED_SHARE = 0.98
MAX_GEOMETRY_MEDIAN_SOLVE_MS = 25.0
MIN_GEOMETRY_SPEEDUP = 40.0
MAX_GEOMETRY_POINT_RATIO = 12.0
#: Sections of the benchmark: "paper" (Table 1's scenario, the sections above) and "geometry".
SECTIONS = ("paper", "geometry")
#: End of the paper run's approach, s: from here on the agent holds station near r_min, where
#: the zero-thrust guess is itself close to the optimum (the optimal thrust is ~0.01 N).
APPROACH_END_S = 600.0


@dataclasses.dataclass
class Budget:
    """How much of each measurement a run does."""

    literal_steps: int | None  # literal closed-loop steps; None: the whole run
    scaling_steps: int  # closed-loop steps per horizon / point count
    literal_scaling_steps: int  # literal solves per horizon / point count
    literal_point_counts: tuple[int, ...]
    literal_horizons: tuple[int, ...]
    closed_loop_repeats: int  # runs of each project closed loop (the machine is noisy)
    horizons: tuple[int, ...] = HORIZONS
    point_counts: tuple[int, ...] = POINT_COUNTS
    # The geometry section: closed-loop steps of camera.yaml and sunlit.yaml (None: their one orbit),
    # states of the project's SNOPT loop the literal solves, and the point-growth runs.
    geometry_steps: int | None = None
    geometry_literal_steps: int = 6
    geometry_point_steps: int = 10
    geometry_point_counts: tuple[int, ...] = GEOMETRY_POINT_COUNTS
    geometry_solvers: tuple[str, ...] = SOLVERS  # of the closed loops and the literal (SNOPT's loop is always run)


# The literal program at 512 points (12k variables) did not finish one IPOPT solve in six minutes; its
# solve time grows faster than linearly in N, so N = 64 is left out too.
FULL = Budget(None, 10, 1, (8, 64), (8, 16, 32), 5)
# 98 face points are left to the full run: with the full-block program one solve took minutes.
QUICK = Budget(
    6, 4, 1, (8, 64), (8, 16), 2, geometry_steps=4, geometry_literal_steps=2, geometry_point_steps=2,
    geometry_point_counts=(8, 26),
)  # fmt: skip


def cpu_name() -> str:
    try:
        for line in subprocess.run(["lscpu"], capture_output=True, text=True, check=True).stdout.splitlines():
            if line.startswith("Model name"):
                return line.split(":", 1)[1].strip()
    except (OSError, subprocess.CalledProcessError):
        pass
    return platform.processor() or "unknown"


def stats(solve_times_s, iterations) -> dict:
    """Per-step timing and iteration statistics (times in ms)."""
    t = 1e3 * np.asarray(solve_times_s, float)
    its = np.asarray(iterations, float)
    return {
        "steps": int(t.size),
        "median_ms": float(np.median(t)),
        "p90_ms": float(np.percentile(t, 90)),
        "max_ms": float(t.max()),
        "total_s": float(t.sum() / 1e3),
        "median_iterations": float(np.median(its)),
        "mean_iterations": float(its.mean()),
        # Per step, then the median: a step's time over its own iterations.
        "median_ms_per_iteration": float(np.median(t / np.maximum(its, 1.0))),
    }


def status_counts(statuses) -> dict:
    return {s.name: int(sum(1 for x in statuses if x == s)) for s in SolverStatus}


def growth_exponent(sizes, times) -> float:
    """p of the least-squares fit time ~ size^p (log-log); NaN with fewer than two sizes."""
    if len(set(sizes)) < 2:
        return float("nan")
    return float(np.polyfit(np.log(sizes), np.log(times), 1)[0])


def make_program(scenario: Scenario, solver: str, horizon: int | None = None, **mpc) -> InspectionMpcProgram:
    params = dataclasses.replace(scenario.mpc, solver=solver, **mpc)
    if horizon is not None:
        params.horizon_steps = horizon
    return InspectionMpcProgram(
        scenario.plant,
        MeasurementModel.from_scenario(scenario),
        scenario.estimator.process_noise_km2,
        params,
        scenario.time_step_s,
    )


def initial_blocks(scenario: Scenario, num_points: int) -> np.ndarray:
    return np.repeat(np.array(scenario.estimator.initial_covariance_km2)[None], num_points, axis=0)


def solve_warm(program: InspectionMpcProgram, state, blocks, previous: MpcSolution | None) -> MpcSolution:
    warm = previous is not None and previous.status in (SolverStatus.CONVERGED, SolverStatus.ITERATION_LIMIT)
    return program.solve(state, blocks, program.guesses.shifted(previous.plan, state) if warm else None)


def relative_difference(a: float, b: float) -> float:
    return abs(a - b) / abs(b)


# ---------------------------------------------------------------- measurements
def project_closed_loops(scenario: Scenario, budget: Budget) -> dict:
    """The Drake diagram, ``budget.closed_loop_repeats`` times.

    Per-step statistics are those of the run of median wall time; the glue
    fraction is the median of the runs' own fractions (the median-wall run
    need not have the median fraction).
    """
    runs = {}
    for solver in SOLVERS:
        repeats = [
            run_closed_loop(dataclasses.replace(scenario, mpc=dataclasses.replace(scenario.mpc, solver=solver)))
            for _ in range(budget.closed_loop_repeats)
        ]
        glue = [1.0 - float(r.solve_time_s.sum()) / r.wall_time_s for r in repeats]
        run = sorted(repeats, key=lambda r: r.wall_time_s)[len(repeats) // 2]
        runs[solver] = {
            **stats(run.solve_time_s, run.iterations),
            "status_counts": status_counts(run.solver_status),
            "closed_loop_wall_s": run.wall_time_s,
            # Built once before the clock starts (the literal transcription rebuilds at every step instead).
            "build_s": run.build_time_s,
            "solver_fraction": 1.0 - float(np.median(glue)),
            "glue_fraction": float(np.median(glue)),
            "repeats_wall_s": [r.wall_time_s for r in repeats],
            "repeats_glue_fraction": glue,
            "_run": run,
        }
    return runs


def literal_closed_loops(scenario: Scenario, budget: Budget) -> dict:
    """Literal program in the loop; the project's program solved on the same inputs at every step.

    The wall time counts the literal steps only (build, solve, plant and
    covariance step), not the project's solves that share the loop; those
    give a paired speedup on identical inputs.
    """
    loop = ReferenceLoop.from_scenario(scenario)
    steps = scenario.num_steps if budget.literal_steps is None else budget.literal_steps
    out = {}
    for solver in SOLVERS:
        params = dataclasses.replace(scenario.mpc, solver=solver)
        projects = {s: make_program(scenario, s) for s in SOLVERS}
        previous = dict.fromkeys(SOLVERS)
        state, blocks = np.array(scenario.initial_state), initial_blocks(scenario, 8)
        times, step_times, its, statuses, wall = [], [], [], [], 0.0
        project_times = {s: [] for s in SOLVERS}
        differences = {s: [] for s in SOLVERS}
        optimized_part_differences = {s: [] for s in SOLVERS}
        thrust_differences = {s: [] for s in SOLVERS}
        S = scenario.mpc.covariance_weight_per_km2
        for _ in range(steps):
            call = time.perf_counter()
            literal = solve_literal_transcription(state, blocks, scenario, params)
            step_times.append(time.perf_counter() - call)
            times.append(literal.solve_time_s)
            its.append(literal.iterations)
            statuses.append(literal.status)
            for s, program in projects.items():
                project = previous[s] = solve_warm(program, state, blocks, previous[s])
                project_times[s].append(project.solve_time_s)
                if literal.status == project.status == SolverStatus.CONVERGED:
                    constant = S * float(np.trace(blocks, axis1=1, axis2=2).sum())
                    differences[s].append(relative_difference(literal.value, project.value))
                    optimized_part_differences[s].append(
                        relative_difference(literal.value - constant, project.value - constant)
                    )
                    thrust_difference = np.abs(literal.plan.thrust_N[0] - project.plan.thrust_N[0]).max()
                    thrust_differences[s].append(float(thrust_difference))
            start = time.perf_counter()
            state, blocks = loop.step(state, blocks, literal.plan.thrust_N[0])
            wall += step_times[-1] + time.perf_counter() - start
        out[solver] = {
            **stats(times, its),
            "per_step_with_build": stats(step_times, its),
            "status_counts": status_counts(statuses),
            "closed_loop_wall_s": wall,
            "value_comparison": {
                f"project_{s}": {
                    "paired_median_speedup": float(np.median(times) / np.median(project_times[s])),
                    "steps_both_converged": len(differences[s]),
                    "max_relative_difference": float(max(differences[s], default=np.nan)),
                    "max_relative_difference_excluding_S_tr_Gamma0": float(
                        max(optimized_part_differences[s], default=np.nan)
                    ),
                    "max_first_thrust_difference_N": float(max(thrust_differences[s], default=np.nan)),
                }
                for s in SOLVERS
            },
        }
    return out


def reference_accuracy(scenario: Scenario, project_runs: dict, budget: Budget) -> dict:
    """The literal program (IPOPT) on the inputs of the project's SNOPT closed loop: J* the other way round.

    Also J of eq. 22 re-evaluated at the literal plan by full Kalman
    propagation: the literal's raw gamma rows meet their equality only to the
    absolute constraint tolerance, so its reported J* can be off where its own
    plan is not.
    """
    run = project_runs["snopt"]["_run"]
    steps = len(run.states) if budget.literal_steps is None else budget.literal_steps
    params = dataclasses.replace(scenario.mpc, solver="ipopt")
    check = ConstraintCheck(
        discretize_hcw(scenario.plant, scenario.time_step_s),
        MeasurementModel.from_scenario(scenario),
        scenario.estimator.process_noise_km2,
        scenario.mpc,
        time_step_s=scenario.time_step_s,
    )
    differences, reevaluated, thrust_differences, statuses = [], [], [], []
    for i in range(steps):
        blocks = vector_to_blocks(run.covariance_km2[i])
        literal = solve_literal_transcription(run.states[i], blocks, scenario, params)
        statuses.append(literal.status)
        if literal.status == run.solver_status[i] == SolverStatus.CONVERGED:
            differences.append(relative_difference(literal.value, run.value[i]))
            # Signed: > 0 where the literal plan is worse, < 0 where it beats the project's optimum.
            reevaluated.append((check.cost(blocks, literal.plan) - run.value[i]) / abs(run.value[i]))
            thrust_differences.append(float(np.abs(literal.plan.thrust_N[0] - run.commanded_thrust_N[i]).max()))
    return {
        "steps": steps,
        "status_counts": status_counts(statuses),
        "steps_both_converged": len(differences),
        "max_relative_difference": float(max(differences, default=np.nan)),
        "median_relative_difference": float(np.median(differences)) if differences else float("nan"),
        "max_relative_difference_reevaluated": float(max(np.abs(reevaluated), default=np.nan)),
        # 0 where no literal plan beats the project's optimum.
        "largest_literal_improvement_reevaluated": max(0.0, -min(reevaluated)) if reevaluated else float("nan"),
        "max_first_thrust_difference_N": float(max(thrust_differences, default=np.nan)),
    }


def cold_versus_warm(scenario: Scenario, project_runs: dict) -> dict:
    """The project's program replayed on the project's SNOPT closed loop, warm and cold."""
    run = project_runs["snopt"]["_run"]
    inputs = [(x, vector_to_blocks(p)) for x, p in zip(run.states, run.covariance_km2)]
    out = {}
    for solver in SOLVERS:
        program = make_program(scenario, solver)
        warm, previous = [], None
        for state, blocks in inputs:
            previous = solve_warm(program, state, blocks, previous)
            warm.append(previous)
        N = program.horizon_steps
        zero_plan = MpcPlan(states=np.zeros((N + 1, 6)), thrust_N=np.zeros((N, 3)))
        starts = {
            "warm": warm,
            # The paper's first-horizon guess, used at every step.
            "cold": [program.solve(state, blocks) for state, blocks in inputs],
            # No information at all: every state and thrust zero (the channels follow them).
            "cold_zero_plan": [program.solve(state, blocks, zero_plan) for state, blocks in inputs],
        }
        row = {}
        for name, solutions in starts.items():
            row[name] = stats([s.solve_time_s for s in solutions], [s.iterations for s in solutions])
            row[name]["status_counts"] = status_counts([s.status for s in solutions])
        approach = run.times_s < APPROACH_END_S
        row["median_iterations_by_phase"] = {}
        for phase, mask in (("approach", approach), ("station_keeping", ~approach)):
            row["median_iterations_by_phase"][phase] = {
                name: float(np.median(np.array([s.iterations for s in solutions])[mask]))
                for name, solutions in starts.items()
            }
        for cold in ("cold", "cold_zero_plan"):
            row[f"warm_to_{cold}_median_iterations"] = row["warm"]["median_iterations"] / row[cold]["median_iterations"]
            row[f"warm_to_{cold}_median_time"] = row["warm"]["median_ms"] / row[cold]["median_ms"]
            row[f"warm_to_{cold}_mean_iterations"] = row["warm"]["mean_iterations"] / row[cold]["mean_iterations"]
        out[solver] = row
    return out


def horizon_series(
    scenario: Scenario, solver: str, start: tuple[np.ndarray, np.ndarray], steps: int, horizons: tuple[int, ...]
) -> list[dict]:
    """The project's program warm-started along ``steps`` closed-loop steps from ``start`` (state, blocks), per N."""
    loop = ReferenceLoop.from_scenario(scenario)
    rows = []
    for N in horizons:
        program = make_program(scenario, solver, horizon=N)
        (state, blocks), previous, solutions = start, None, []
        for _ in range(steps):
            previous = solve_warm(program, state, blocks, previous)
            solutions.append(previous)
            state, blocks = loop.step(state, blocks, previous.plan.thrust_N[0])
        row = stats([s.solve_time_s for s in solutions], [s.iterations for s in solutions])
        row["horizon_steps"] = N
        row["median_ms_per_stage"] = row["median_ms"] / N
        row["status_counts"] = status_counts([s.status for s in solutions])
        converged = [1e3 * s.solve_time_s for s in solutions if s.status == SolverStatus.CONVERGED]
        row["median_ms_converged_steps"] = float(np.median(converged)) if converged else float("nan")
        rows.append(row)
    return rows


def horizon_scaling(scenario: Scenario, budget: Budget, project_runs: dict) -> dict:
    """Growth with N from the paper's x(t_0) (the approach, where the target is judged) and from station keeping.

    Station keeping starts at the project's SNOPT closed loop's first sample at or after
    APPROACH_END_S, already on the keep-out sphere: most of its distance constraints are
    active, so it shows the growth of converged solves apart from the approach's stalls.
    """
    run = project_runs["snopt"]["_run"]
    k = int(np.searchsorted(run.times_s, APPROACH_END_S))
    if k >= len(run.times_s):
        raise ValueError(f"the scenario must run past {APPROACH_END_S} s to measure station keeping")
    starts = {
        "": (np.array(scenario.initial_state), initial_blocks(scenario, 8)),
        "_station_keeping": (run.states[k], vector_to_blocks(run.covariance_km2[k])),
    }
    out = {
        f"project_{solver}{phase}": horizon_series(scenario, solver, start, budget.scaling_steps, budget.horizons)
        for solver in SOLVERS
        for phase, start in starts.items()
    }
    rows = []
    literal_params = dataclasses.replace(scenario.mpc, solver="ipopt")
    state, blocks = np.array(scenario.initial_state), initial_blocks(scenario, 8)
    for N in budget.literal_horizons:
        solutions = [
            solve_literal_transcription(state, blocks, scenario, dataclasses.replace(literal_params, horizon_steps=N))
            for _ in range(budget.literal_scaling_steps)
        ]
        row = stats([s.solve_time_s for s in solutions], [s.iterations for s in solutions])
        row.update(horizon_steps=N, median_ms_per_stage=row["median_ms"] / N)
        row["status_counts"] = status_counts([s.status for s in solutions])
        rows.append(row)
    out["literal_ipopt"] = rows
    return {name: growth_summary(series, "horizon_steps") for name, series in out.items()}


def growth_summary(series: list[dict], size_key: str, time_key: str = "median_ms") -> dict:
    """The rows of one scaling series and how their ``time_key`` grows with ``size_key``.

    Also the growth of the time per iteration and, where every row has
    converged steps, of the converged steps' median time (a horizon's stalled
    steps take the iteration limit's time, not the problem's).
    """
    sizes = [r[size_key] for r in series]
    converged = [r.get("median_ms_converged_steps", float("nan")) for r in series]
    return {
        "rows": series,
        "fitted_on": time_key,
        "growth_exponent": growth_exponent(sizes, [r[time_key] for r in series]),
        "growth_exponent_solver_time": growth_exponent(sizes, [r["median_ms"] for r in series]),
        "growth_exponent_per_iteration": growth_exponent(sizes, [r["median_ms_per_iteration"] for r in series]),
        "growth_exponent_converged_steps": (
            growth_exponent(sizes, converged) if np.all(np.isfinite(converged)) else float("nan")
        ),
    }


def safety_features(scenario: Scenario, budget: Budget) -> dict:
    """The paper's closed loop with each of SAFETY_VARIANTS, and the fallback re-check's cost.

    SNOPT's paper and K = 4 runs are repeated ``budget.closed_loop_repeats``
    times and their solve times pooled (the ratio target is judged on them);
    the other runs are one each.  The fallback re-check in full (cost_and_trace,
    violations and holds of the shifted plan, features off) is timed by
    replaying the paper run's steps.
    """
    out = {}
    for name, fields in SAFETY_VARIANTS.items():
        for solver in SOLVERS if name != "between_samples_4_passive_300s" else ("snopt",):
            repeats = (
                budget.closed_loop_repeats if solver == "snopt" and name != "between_samples_4_passive_300s" else 1
            )
            mpc = dataclasses.replace(scenario.mpc, solver=solver, **fields)
            runs = [run_closed_loop(dataclasses.replace(scenario, mpc=mpc)) for _ in range(repeats)]
            summary = runs[0].summary()
            row = stats(np.concatenate([r.solve_time_s for r in runs]), np.concatenate([r.iterations for r in runs]))
            row.update(
                runs=repeats,
                status_counts=status_counts(runs[0].solver_status),
                plan_source_counts=summary["plan_source_counts"],
                min_distance_at_samples_km=summary["min_distance_at_samples_km"],
                min_distance_continuous_km=summary["min_distance_continuous_km"],
                total_delta_v_m_s=summary["total_delta_v_m_s"],
                final_covariance_trace_km2=summary["final_covariance_trace_km2"],
                build_s=float(np.median([r.build_time_s for r in runs])),
            )
            out[f"{name}_{solver}"] = row
    for solver in SOLVERS:
        for name in SAFETY_VARIANTS:
            if name != "paper" and f"{name}_{solver}" in out:
                out[f"{name}_{solver}"]["median_solve_ratio_to_paper"] = (
                    out[f"{name}_{solver}"]["median_ms"] / out[f"paper_{solver}"]["median_ms"]
                )
    # The fallback re-check with every feature off: what each step pays beyond the solve.
    program = make_program(scenario, "snopt")
    state, blocks, previous, times, solves = np.array(scenario.initial_state), initial_blocks(scenario, 8), None, [], []
    loop = ReferenceLoop.from_scenario(scenario)
    for _ in range(scenario.num_steps):
        solution = solve_warm(program, state, blocks, previous)
        solves.append(solution.solve_time_s)
        if previous is not None:
            fallback = program.guesses.shifted(previous.plan, state)
            start = time.perf_counter()
            _, trace = program.check.cost_and_trace(blocks, fallback)
            program.check.holds(program.check.violations(state, blocks, fallback, trace))
            times.append(time.perf_counter() - start)
        previous = solution
        state, blocks = loop.step(state, blocks, solution.plan.thrust_N[0])
    out["fallback_recheck"] = {
        "steps": len(times),
        "median_us": 1e6 * float(np.median(times)),
        "max_us": 1e6 * float(np.max(times)) if times else float("nan"),
        "fraction_of_median_solve": float(np.median(times) / np.median(solves)) if times else float("nan"),
    }
    return out


def point_scaling(scenario: Scenario, budget: Budget) -> dict:
    """Points spread over the cube's faces, with Gamma_f and R scaled by a/8.

    Then J = (a/8) x Table 1's J of the average point, so every count has the
    same optimum and, divided by the program's cost unit S Gamma_f, the very
    same scaled program: the times measure size, not a different trade-off.
    With isotropic sensing the points' positions never enter the MPC, only
    their number: the project's program is one covariance channel of
    multiplicity 3a, the literal one carries 3a covariance variables per
    stage.  Growth is fitted on the time per call (the project: solve, the
    channels and the check of all a blocks; the literal: build and solve),
    the solver's share apart.
    """
    loop = ReferenceLoop.from_scenario(scenario)
    out = {"project_snopt": [], "literal_ipopt": []}
    for count in budget.point_counts:
        points = cube_face_points(scenario.sensor.cube_side_length_km, count)
        per_point = {
            "terminal_covariance_trace_km2": scenario.mpc.terminal_covariance_trace_km2 * count / 8,
            "control_weight_per_kN2": scenario.mpc.control_weight_per_kN2 * count / 8,
        }
        program = make_program(scenario, "snopt", **per_point)
        state, blocks, previous = np.array(scenario.initial_state), initial_blocks(scenario, len(points)), None
        solutions, calls, kalman = [], [], []
        for _ in range(budget.scaling_steps):
            start = time.perf_counter()
            previous = solve_warm(program, state, blocks, previous)
            calls.append(time.perf_counter() - start)
            solutions.append(previous)
            start = time.perf_counter()
            state, blocks = loop.step(state, blocks, previous.plan.thrust_N[0])
            kalman.append(time.perf_counter() - start)
        row = stats([s.solve_time_s for s in solutions], [s.iterations for s in solutions])
        row.update(
            points=count,
            median_solve_call_ms=1e3 * float(np.median(calls)),
            median_kalman_step_ms=1e3 * float(np.median(kalman)),
            status_counts=status_counts([s.status for s in solutions]),
        )
        out["project_snopt"].append(row)
        if count not in budget.literal_point_counts:
            continue
        params = dataclasses.replace(scenario.mpc, solver="ipopt", **per_point)
        state, blocks, solutions, calls = np.array(scenario.initial_state), initial_blocks(scenario, count), [], []
        for _ in range(budget.literal_scaling_steps):
            start = time.perf_counter()
            solutions.append(solve_literal_transcription(state, blocks, scenario, params))
            calls.append(time.perf_counter() - start)
        row = stats([s.solve_time_s for s in solutions], [s.iterations for s in solutions])
        row.update(
            points=count,
            covariance_variables_per_stage=3 * count,
            median_build_and_solve_ms=1e3 * float(np.median(calls)),
            status_counts=status_counts([s.status for s in solutions]),
        )
        out["literal_ipopt"].append(row)
    call_time = {"project_snopt": "median_solve_call_ms", "literal_ipopt": "median_build_and_solve_ms"}
    return {name: growth_summary(series, "points", call_time[name]) for name, series in out.items()}


# ------------------------------------------------------------------- geometry
def geometry_scenario(name: str, steps: int | None) -> Scenario:
    """sims/scenarios/NAME.yaml, cut to ``steps`` MPC steps (None: as written, one orbit)."""
    scenario = load_scenario(SCENARIOS / f"{name}.yaml")
    if steps is not None:
        scenario.duration_orbits = steps * scenario.time_step_s / scenario.plant.orbital_period_s
    return scenario


def spread_steps(count: int, steps: int) -> list[int]:
    """``count`` step indices spread over ``steps``: the middle of each of ``count`` equal parts (all, if fewer)."""
    count = min(count, steps)
    return [int((i + 0.5) * steps / count) for i in range(count)]


def geometry_closed_loop(scenario: Scenario, solver: str):
    """The project's closed loop (run_closed_loop) with ``solver``: (report row, run)."""
    run = run_closed_loop(dataclasses.replace(scenario, mpc=dataclasses.replace(scenario.mpc, solver=solver)))
    summary = run.summary()
    row = stats(run.solve_time_s, run.iterations)
    converged = int(np.count_nonzero(run.solver_status == SolverStatus.CONVERGED))
    row.update(
        status_counts=status_counts(run.solver_status),
        converged_share=converged / len(run.solver_status),
        samples_inside_r_min=run.samples_inside_r_min,
        min_distance_at_samples_km=summary["min_distance_at_samples_km"],
        plan_source_counts=summary["plan_source_counts"],
        points_never_seen=summary["points_never_seen"],
        closed_loop_wall_s=run.wall_time_s,
    )
    return row, run


def comparison_summary(differences: list[float]) -> dict:
    """Of signed (J*_project - J*_literal) / |J*_literal| over the steps where both converged."""
    magnitudes = np.abs(differences)
    return {
        "steps_both_converged": len(differences),
        "max_relative_difference": float(magnitudes.max()) if differences else float("nan"),
        "median_relative_difference": float(np.median(magnitudes)) if differences else float("nan"),
        # 0 where the project's optimum is nowhere cheaper than the literal's.
        "largest_project_improvement": max(0.0, -min(differences)) if differences else float("nan"),
    }


def signed_relative_difference(project: float, literal: float) -> float:
    return (project - literal) / abs(literal)


def geometry_literal(scenario: Scenario, run, budget: Budget) -> dict:
    """The literal full-block transcription at states of the project's SNOPT closed loop ``run``.

    At ``budget.geometry_literal_steps`` of its steps, spread over the run, the
    literal solves (x, P, t_i) as the controller saw them, with each solver;
    timed per step with its build (the program is new at every call) and
    solve alone.  J*: the literal states eqs. 22-33 only, so it is compared
    with the project's program on that same problem (no between-sample or
    passive-safety rows), solved with SNOPT on the same inputs, from the same
    zero-thrust guess ("cold") and from the literal's own plan: the gates make
    the problem non-convex, so from one guess the two can reach different
    local optima, and from the literal's plan the comparison is of one optimum.
    """
    steps = spread_steps(budget.geometry_literal_steps, len(run.times_s))
    paper_problem = {"keep_out_between_samples": 0, "passive_safety_horizon_s": 0.0}
    project = make_program(scenario, "snopt", **paper_problem)
    inputs = [(run.navigation_states[i], vector_to_blocks(run.covariance_km2[i]), float(run.times_s[i])) for i in steps]
    cold = [project.solve(state, blocks, time_s=t) for state, blocks, t in inputs]
    out = {
        "steps": steps,
        "project_snopt_loop_median_ms_at_these_steps": 1e3 * float(np.median(run.solve_time_s[steps])),
    }
    for solver in budget.geometry_solvers:
        params = dataclasses.replace(scenario.mpc, solver=solver, **paper_problem)
        solutions, calls, differences, same_optimum = [], [], [], []
        for (state, blocks, t), project_cold in zip(inputs, cold):
            start = time.perf_counter()
            literal = solve_literal_transcription(state, blocks, scenario, params, time_s=t)
            calls.append(time.perf_counter() - start)
            solutions.append(literal)
            if literal.status != SolverStatus.CONVERGED:
                continue
            if project_cold.status == SolverStatus.CONVERGED:
                differences.append(signed_relative_difference(project_cold.value, literal.value))
            from_literal = project.solve(state, blocks, literal.plan, time_s=t)
            if from_literal.status == SolverStatus.CONVERGED:
                same_optimum.append(signed_relative_difference(from_literal.value, literal.value))
        row = stats([s.solve_time_s for s in solutions], [s.iterations for s in solutions])
        row.update(
            per_step_with_build=stats(calls, [s.iterations for s in solutions]),
            status_counts=status_counts([s.status for s in solutions]),
            value_comparison={
                "project_snopt_cold": comparison_summary(differences),
                "project_snopt_from_literal_plan": comparison_summary(same_optimum),
            },
        )
        out[solver] = row
    out["project_snopt_cold_status_counts"] = status_counts([s.status for s in cold])
    return out


def point_target(scenario: Scenario, count: int) -> Scenario:
    """``scenario`` on the cube's corners (count 8) or ``count`` face points, with Gamma_f and R scaled by a/8.

    As in :func:`point_scaling`: the terminal bound and the thrust weight per point stay Table 1's.
    """
    target = dataclasses.replace(
        scenario.target, points="corners" if count == 8 else "face_points", num_face_points=count
    )
    mpc = dataclasses.replace(
        scenario.mpc,
        solver="snopt",
        terminal_covariance_trace_km2=scenario.mpc.terminal_covariance_trace_km2 * count / 8,
        control_weight_per_kN2=scenario.mpc.control_weight_per_kN2 * count / 8,
    )
    return dataclasses.replace(scenario, target=target, mpc=mpc)


def geometry_point_growth(budget: Budget, bar: ProgressBar) -> dict:
    """The project's SNOPT closed loop on camera.yaml, ``budget.geometry_point_steps`` steps, per point count."""
    base = geometry_scenario("camera", budget.geometry_point_steps)
    rows = []
    for count in budget.geometry_point_counts:
        row, _ = geometry_closed_loop(point_target(base, count), "snopt")
        row["points"] = count
        rows.append(row)
        bar.update()
    out = growth_summary(rows, "points")
    times = {row["points"]: row["median_ms"] for row in rows}
    out["median_ratio_98_to_8"] = times[98] / times[8] if {8, 98} <= set(times) else float("nan")
    return out


def geometry_section(budget: Budget, bar: ProgressBar) -> dict:
    """camera.yaml and sunlit.yaml: the project's closed loops, the literal at their states, point growth."""
    out = {}
    for name in GEOMETRY_SCENARIOS:
        scenario = geometry_scenario(name, budget.geometry_steps)
        project, runs = {}, {}
        for solver in dict.fromkeys(("snopt",) + tuple(budget.geometry_solvers)):
            project[solver], runs[solver] = geometry_closed_loop(scenario, solver)
            bar.update()
        out[name] = {"project": project, "literal": geometry_literal(scenario, runs["snopt"], budget)}
        bar.update()
    out["point_growth"] = geometry_point_growth(budget, bar)
    return out


def geometry_progress_units(budget: Budget) -> int:
    loops = len(set(("snopt",) + tuple(budget.geometry_solvers)))
    return len(GEOMETRY_SCENARIOS) * (loops + 1) + len(budget.geometry_point_counts)


# --------------------------------------------------------------------- report
def targets(report: dict) -> dict:
    """Each target's value and bound, and in "held" whether it holds (None: not measured in this run)."""
    out = {"held": {}}
    for present, section_targets in (("closed_loop", paper_targets), ("geometry", geometry_targets)):
        if present in report:
            found = section_targets(report)
            out["held"].update(found.pop("held"))
            out.update(found)
    return out


def geometry_targets(report: dict) -> dict:
    geometry, out, held = report["geometry"], {}, {}
    for name in GEOMETRY_SCENARIOS:
        project, literal = geometry[name]["project"]["snopt"], geometry[name]["literal"]
        speedup = literal["ipopt"]["median_ms"] / project["median_ms"] if "ipopt" in literal else float("nan")
        checks = {
            "converged_share_snopt": (project["converged_share"], f">= {MIN_GEOMETRY_CONVERGED_SHARE}"),
            "samples_inside_r_min_snopt": (project["samples_inside_r_min"], "== 0"),
            "median_solve_ms_snopt": (project["median_ms"], f"<= {MAX_GEOMETRY_MEDIAN_SOLVE_MS}"),
            "speedup_project_snopt_vs_literal_ipopt": (speedup, f">= {MIN_GEOMETRY_SPEEDUP}"),
        }
        for key, (value, target) in checks.items():
            out[f"geometry_{name}_{key}"] = {"value": value, "target": target}
        held[f"geometry_{name}_converged_share"] = project["converged_share"] >= MIN_GEOMETRY_CONVERGED_SHARE
        held[f"geometry_{name}_none_inside_r_min"] = project["samples_inside_r_min"] == 0
        held[f"geometry_{name}_median_solve"] = project["median_ms"] <= MAX_GEOMETRY_MEDIAN_SOLVE_MS
        held[f"geometry_{name}_speedup"] = None if np.isnan(speedup) else bool(speedup >= MIN_GEOMETRY_SPEEDUP)
    ratio = geometry["point_growth"]["median_ratio_98_to_8"]
    out["geometry_point_ratio_98_to_8_snopt"] = {"value": ratio, "target": f"<= {MAX_GEOMETRY_POINT_RATIO}"}
    held["geometry_point_ratio_98_to_8"] = None if np.isnan(ratio) else bool(ratio <= MAX_GEOMETRY_POINT_RATIO)
    out["held"] = held
    return out


def paper_targets(report: dict) -> dict:
    project, literal = report["closed_loop"]["project"], report["closed_loop"]["literal"]
    comparison = literal["ipopt"]["value_comparison"]["project_snopt"]
    accuracy = report["reference_accuracy"]
    speedup = literal["ipopt"]["median_ms"] / project["snopt"]["median_ms"]
    warm = report["cold_versus_warm"]["snopt"]["warm_to_cold_median_iterations"]
    warm_zero = report["cold_versus_warm"]["snopt"]["warm_to_cold_zero_plan_median_iterations"]
    horizon = report["horizon_scaling"]["project_snopt"]["growth_exponent"]
    horizon_station = report["horizon_scaling"]["project_snopt_station_keeping"]["growth_exponent"]
    points = report["point_scaling"]["project_snopt"]["growth_exponent"]
    glue = project["snopt"]["glue_fraction"]
    safety = report["safety"]
    between_ratio = safety["between_samples_4_snopt"]["median_solve_ratio_to_paper"]
    r_min = report["scenario_min_distance_km"]
    dip = r_min - safety["between_samples_4_snopt"]["min_distance_continuous_km"]
    return {
        "between_samples_median_solve_ratio_snopt": {
            "value": between_ratio,
            "target": f"<= {MAX_BETWEEN_SAMPLES_SOLVE_RATIO}",
        },
        "between_samples_continuous_dip_km_snopt": {"value": dip, "target": f"<= {MAX_CONTINUOUS_DIP_KM}"},
        "speedup_project_snopt_vs_literal_ipopt": {"value": speedup, "target": f">= {MIN_SPEEDUP}"},
        "max_relative_value_difference": {
            "value": comparison["max_relative_difference"],
            "target": f"<= {MAX_VALUE_RELATIVE_DIFFERENCE}",
        },
        "max_relative_value_difference_on_project_inputs": {
            "value": accuracy["max_relative_difference"],
            "target": f"<= {MAX_VALUE_RELATIVE_DIFFERENCE}",
        },
        "warm_to_cold_median_iterations_snopt": {"value": warm, "target": f"<= {MAX_WARM_TO_COLD_ITERATIONS}"},
        "warm_to_cold_zero_plan_median_iterations_snopt": {
            "value": warm_zero,
            "target": f"<= {MAX_WARM_TO_COLD_ITERATIONS}",
        },
        "horizon_growth_exponent_project_snopt": {"value": horizon, "target": f"<= {MAX_GROWTH_EXPONENT}"},
        "horizon_growth_exponent_project_snopt_station_keeping": {
            "value": horizon_station,
            "target": f"<= {MAX_GROWTH_EXPONENT}",
        },
        "point_growth_exponent_project_snopt": {"value": points, "target": f"<= {MAX_GROWTH_EXPONENT}"},
        "glue_fraction_project_snopt": {"value": glue, "target": f"< {MAX_GLUE_FRACTION}"},
        "held": {
            "speedup": speedup >= MIN_SPEEDUP,
            "value": comparison["max_relative_difference"] <= MAX_VALUE_RELATIVE_DIFFERENCE,
            "value_on_project_inputs": accuracy["max_relative_difference"] <= MAX_VALUE_RELATIVE_DIFFERENCE,
            "warm_start_vs_zero_thrust_guess": warm <= MAX_WARM_TO_COLD_ITERATIONS,
            "warm_start_vs_zero_plan": warm_zero <= MAX_WARM_TO_COLD_ITERATIONS,
            "horizon_growth": horizon <= MAX_GROWTH_EXPONENT,
            "horizon_growth_station_keeping": horizon_station <= MAX_GROWTH_EXPONENT,
            "point_growth": points <= MAX_GROWTH_EXPONENT,
            "glue": glue < MAX_GLUE_FRACTION,
            "between_samples_solve_ratio": between_ratio <= MAX_BETWEEN_SAMPLES_SOLVE_RATIO,
            "between_samples_continuous": dip <= MAX_CONTINUOUS_DIP_KM,
        },
    }


def print_table(report: dict) -> None:
    m = report["machine"]
    print(f"\nCPU: {m['cpu']} ({m['cpus']} cpus), load average {m['load_average_start']} -> {m['load_average_end']}")
    if "closed_loop" in report:
        print_paper(report)
    if "geometry" in report:
        print_geometry(report["geometry"])
    for name, t in report["targets"].items():
        if name != "held":
            print(f"  {name}: {t['value']:.3g} (target {t['target']})")
    words = {True: "held", False: "MISSED", None: "not measured"}
    print("targets: " + ", ".join(f"{k} {words[v]}" for k, v in report["targets"]["held"].items()))


def print_geometry(geometry: dict) -> None:
    header = (
        f"{'geometry closed loop':<24}{'median ms':>10}{'p90 ms':>10}{'max ms':>10}{'its':>6}  status 1   inside r_min"
    )
    print("\n" + header + "\n" + "-" * len(header))
    for name in GEOMETRY_SCENARIOS:
        for solver, r in geometry[name]["project"].items():
            print(
                f"{name + ' project ' + solver:<24}{r['median_ms']:>10.1f}{r['p90_ms']:>10.1f}{r['max_ms']:>10.1f}"
                f"{r['median_iterations']:>6.0f}  {r['converged_share']:>6.0%} of {r['steps']:<3}"
                f" {r['samples_inside_r_min']}"
            )
    for name in GEOMETRY_SCENARIOS:
        literal = geometry[name]["literal"]
        print(
            f"{name} literal at {len(literal['steps'])} steps {literal['steps']} of the project snopt loop "
            f"(its median there {literal['project_snopt_loop_median_ms_at_these_steps']:.1f} ms):"
        )
        for solver in (s for s in SOLVERS if s in literal):
            r, built = literal[solver], literal[solver]["per_step_with_build"]
            cold = r["value_comparison"]["project_snopt_cold"]
            warm = r["value_comparison"]["project_snopt_from_literal_plan"]
            print(
                f"  {solver}: solve median / p90 / max {r['median_ms']:.0f} / {r['p90_ms']:.0f} / {r['max_ms']:.0f}"
                " ms, "
                f"build + solve {built['median_ms']:.0f} / {built['p90_ms']:.0f} / {built['max_ms']:.0f} ms, "
                f"{r['median_iterations']:.0f} its, status 1 at {r['status_counts']['CONVERGED']}/{r['steps']}; "
                f"J* vs project snopt cold: max rel {cold['max_relative_difference']:.1e} "
                f"(median {cold['median_relative_difference']:.1e}) over {cold['steps_both_converged']}; "
                f"from the literal's plan: max rel {warm['max_relative_difference']:.1e} "
                f"(project cheaper by up to {warm['largest_project_improvement']:.1e}) "
                f"over {warm['steps_both_converged']}"
            )
    growth = geometry["point_growth"]
    cells = ", ".join(
        f"a={row['points']}: {row['median_ms']:.0f} ms ({row['converged_share']:.0%} status 1)"
        for row in growth["rows"]
    )
    print(f"points, camera project snopt, median solve per step: {cells}; 98/8 x{growth['median_ratio_98_to_8']:.1f}")


def print_paper(report: dict) -> None:
    header = f"{'closed loop':<22}{'median ms':>10}{'p90 ms':>9}{'max ms':>9}{'its':>6}{'wall s':>8}  converged/steps"
    print(header + "\n" + "-" * len(header))
    for formulation in ("project", "literal"):
        for solver, r in report["closed_loop"][formulation].items():
            converged = r["status_counts"]["CONVERGED"]
            print(
                f"{formulation + ' ' + solver:<22}{r['median_ms']:>10.2f}{r['p90_ms']:>9.2f}{r['max_ms']:>9.2f}"
                f"{r['median_iterations']:>6.0f}{r['closed_loop_wall_s']:>8.2f}  {converged}/{r['steps']}"
            )
    for solver in SOLVERS:
        r = report["closed_loop"]["literal"][solver]
        print(f"literal {solver}, build + solve per step: median {r['per_step_with_build']['median_ms']:.1f} ms")
    for solver in SOLVERS:
        for s, c in report["closed_loop"]["literal"][solver]["value_comparison"].items():
            print(
                f"J*: literal {solver} vs {s}: max rel diff {c['max_relative_difference']:.2e} "
                f"(without S tr Gamma_0: {c['max_relative_difference_excluding_S_tr_Gamma0']:.2e}), "
                f"max |du_0| {c['max_first_thrust_difference_N']:.1e} N over {c['steps_both_converged']} steps"
            )
    r = report["reference_accuracy"]
    print(
        f"J*: literal ipopt on the project snopt loop's inputs: max rel diff "
        f"{r['max_relative_difference']:.2e} (median {r['median_relative_difference']:.2e}; "
        f"J re-evaluated at the literal plans: {r['max_relative_difference_reevaluated']:.2e}, "
        f"literal better by at most {r['largest_literal_improvement_reevaluated']:.1e}), "
        f"max |du_0| {r['max_first_thrust_difference_N']:.1e} N over {r['steps_both_converged']}/{r['steps']} steps"
    )
    for s, c in report["closed_loop"]["literal"]["ipopt"]["value_comparison"].items():
        print(f"speedup of {s} over literal ipopt on the literal loop's inputs: x{c['paired_median_speedup']:.1f}")
    r = report["closed_loop"]["project"]["snopt"]
    repeats = ", ".join(f"{g:.0%}" for g in r["repeats_glue_fraction"])
    print(
        f"project snopt closed loop (median of {len(r['repeats_wall_s'])} runs): solver {r['solver_fraction']:.0%} "
        f"of wall, the rest {r['glue_fraction']:.0%} (runs: {repeats}); diagram build {1e3 * r['build_s']:.0f} ms "
        "before the clock starts"
    )
    for solver, r in report["cold_versus_warm"].items():
        cells = ", ".join(
            f"{name} {r[name]['median_iterations']:.0f} ({r[name]['median_ms']:.1f} ms)"
            for name in ("warm", "cold", "cold_zero_plan")
        )
        ratios = f"x{r['warm_to_cold_median_iterations']:.2f}, x{r['warm_to_cold_zero_plan_median_iterations']:.2f}"
        ratios += f" (means x{r['warm_to_cold_mean_iterations']:.2f})"
        by_phase = r["median_iterations_by_phase"].items()
        phases = "; ".join(f"{phase} warm {m['warm']:.0f} vs cold {m['cold']:.0f}" for phase, m in by_phase)
        print(f"{solver} median iterations: {cells}; warm/cold {ratios}")
        print(f"  by phase (approach: t < {APPROACH_END_S:.0f} s): {phases}")
    for name, r in report["horizon_scaling"].items():
        cells = ", ".join(
            f"N={row['horizon_steps']}: {row['median_ms']:.1f} ms ({row['median_ms_per_stage']:.2f}/stage, "
            f"{row['median_iterations']:.0f} its, {row['status_counts']['CONVERGED']}/{row['steps']} converged)"
            for row in r["rows"]
        )
        exponents = (
            f"{r['growth_exponent']:.2f} (per iteration {r['growth_exponent_per_iteration']:.2f}, "
            f"converged steps {r['growth_exponent_converged_steps']:.2f})"
        )
        print(f"horizon {name}: {cells}; exponent {exponents}")
    for name, r in report["point_scaling"].items():
        cells = ", ".join(
            f"a={row['points']}: {row[r['fitted_on']]:.1f} ms per call ({row['median_ms']:.1f} solving)"
            for row in r["rows"]
        )
        print(
            f"points {name}: {cells}; exponent {r['growth_exponent']:.2f} "
            f"(solver time {r['growth_exponent_solver_time']:.2f})"
        )
    for name, r in report["safety"].items():
        if name == "fallback_recheck":
            print(
                f"safety: fallback re-check per step median {r['median_us']:.0f} us (max {r['max_us']:.0f} us), "
                f"{r['fraction_of_median_solve']:.1%} of the median solve"
            )
            continue
        ratio = r.get("median_solve_ratio_to_paper")
        print(
            f"safety {name}: median {r['median_ms']:.2f} ms"
            + (f" (x{ratio:.2f} the paper's)" if ratio is not None else "")
            + f", p90 {r['p90_ms']:.1f} ms, {r['median_iterations']:.0f} its, {r['runs']} run(s); "
            f"min distance samples / continuous {1e3 * r['min_distance_at_samples_km']:.2f} / "
            f"{1e3 * r['min_distance_continuous_km']:.2f} m; "
            f"delta-v {r['total_delta_v_m_s']:.2f} m/s; status {r['status_counts']}; plans {r['plan_source_counts']}"
        )


def run_benchmark(scenario: Scenario, budget: Budget, sections: tuple[str, ...] = SECTIONS) -> dict:
    """Every measurement of the module docstring in ``sections``, and the targets; JSON-ready (times in ms, s).

    ``scenario`` is the paper section's; the geometry section reads its own from sims/scenarios.
    """
    unknown = set(sections) - set(SECTIONS)
    if unknown or not sections:
        raise ValueError(f"sections must be a non-empty subset of {SECTIONS}, got {sections}")
    report = {
        "machine": {
            "cpu": cpu_name(),
            "cpus": os.cpu_count(),
            "load_average_start": [round(x, 2) for x in os.getloadavg()],
            "python": platform.python_version(),
            "drake": version("drake"),
        },
        "budget": dataclasses.asdict(budget),
        "sections": list(sections),
    }
    start = time.perf_counter()
    paper = "paper" in sections
    bar = ProgressBar(7 * paper + geometry_progress_units(budget) * ("geometry" in sections), "benchmark sections")
    if paper:
        report["scenario_min_distance_km"] = scenario.mpc.min_distance_km
        project = project_closed_loops(scenario, budget)
        bar.update()
        report["closed_loop"] = {"project": project, "literal": literal_closed_loops(scenario, budget)}
        bar.update()
        report["reference_accuracy"] = reference_accuracy(scenario, project, budget)
        bar.update()
        report["cold_versus_warm"] = cold_versus_warm(scenario, project)
        bar.update()
        report["horizon_scaling"] = horizon_scaling(scenario, budget, project)
        bar.update()
        report["point_scaling"] = point_scaling(scenario, budget)
        bar.update()
        report["safety"] = safety_features(scenario, budget)
        bar.update()
        for r in project.values():
            del r["_run"]
    if "geometry" in sections:
        report["geometry"] = geometry_section(budget, bar)
    bar.close()
    report["targets"] = targets(report)
    report["machine"]["load_average_end"] = [round(x, 2) for x in os.getloadavg()]
    report["benchmark_wall_s"] = time.perf_counter() - start
    return report


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--output-dir", type=Path, default=Path("output/benchmarks"))
    parser.add_argument("--quick", action="store_true", help="smoke run: fewer steps, smaller literal problems")
    parser.add_argument(
        "--sections", nargs="+", choices=SECTIONS, default=list(SECTIONS), help="which sections to run (default all)"
    )
    args = parser.parse_args(argv)
    # IPOPT's iteration-limit warning would print hundreds of times (long horizons, literal steps);
    # every limit is counted in the report's status_counts instead.
    logging.getLogger("drake").setLevel(logging.ERROR)
    report = run_benchmark(Scenario(), QUICK if args.quick else FULL, tuple(args.sections))
    report["quick"] = args.quick
    args.output_dir.mkdir(parents=True, exist_ok=True)
    path = args.output_dir / "bench.json"
    with open(path, "w") as stream:
        json.dump(report, stream, indent=2)
    print_table(report)
    print(f"wrote {path} ({report['benchmark_wall_s']:.0f} s)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
