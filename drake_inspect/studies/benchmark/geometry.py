"""The geometry section (issue 9): camera.yaml and sunlit.yaml, 8 corners, N = 8.

The project's closed loop with each solver; the literal full-block transcription at states of the project's
SNOPT loop (spread over the run), its J* against the project's program on the same problem; growth of the
project's SNOPT loop with 8 corners and more face points on camera.yaml.
"""

from __future__ import annotations

import dataclasses
import time
from collections.abc import Callable
from pathlib import Path

import numpy as np

from drake_inspect.estimation.kalman import vector_to_blocks
from drake_inspect.mpc.literal import solve_literal_transcription
from drake_inspect.mpc.solution import SolverStatus
from drake_inspect.scenario import Scenario, load_scenario
from drake_inspect.sim.closed_loop import ClosedLoopRun, run_closed_loop
from drake_inspect.studies.benchmark.budget import Budget
from drake_inspect.studies.benchmark.programs import cut_to_steps, make_program, signed_relative_difference, with_mpc
from drake_inspect.studies.benchmark.records import (
    ClosedLoopTiming,
    GeometryLiteral,
    GeometryPointGrowth,
    GeometryScenario,
    GeometrySection,
    GrowthRow,
    GrowthSeries,
    LiteralAtStates,
    SolveStats,
    ValueComparison,
    status_counts,
)

#: The section's scenario files (NAME.yaml in the scenarios directory); the point growth runs on the first.
GEOMETRY_SCENARIOS = ("camera", "sunlit")
#: The literal's problem: eqs. 22-33 only, no between-sample or passive-safety rows.
PAPER_PROBLEM = {"keep_out_between_samples": 0, "passive_safety_horizon_s": 0.0}


def spread_steps(count: int, steps: int) -> list[int]:
    """``count`` step indices spread over ``steps``: the middle of each of ``count`` equal parts (all, if fewer)."""
    count = min(count, steps)
    return [int((i + 0.5) * steps / count) for i in range(count)]


def geometry_literal(scenario: Scenario, run: ClosedLoopRun, budget: Budget) -> GeometryLiteral:
    """The literal full-block transcription at states of the project's SNOPT closed loop ``run``.

    At ``budget.geometry_literal_steps`` of its steps, spread over the run, the literal solves (x, P, t_i)
    as the controller saw them, with each solver; timed per step with its build (the program is new at
    every call) and solve alone.  J*: the literal states eqs. 22-33 only, so it is compared with the
    project's program on that same problem (PAPER_PROBLEM), solved with SNOPT on the same inputs, from the
    same zero-thrust guess ("cold") and from the literal's own plan: the gates make the problem non-convex,
    so from one guess the two can reach different local optima, and from the literal's plan the comparison
    is of one optimum.
    """
    steps = spread_steps(budget.geometry_literal_steps, len(run.times_s))
    project = make_program(scenario, "snopt", **PAPER_PROBLEM)
    inputs = [(run.navigation_states[i], vector_to_blocks(run.covariance_km2[i]), float(run.times_s[i])) for i in steps]
    cold = [project.solve(state, blocks, time_s=t) for state, blocks, t in inputs]
    solvers = {}
    for solver in budget.geometry_solvers:
        params = with_mpc(scenario, solver, **PAPER_PROBLEM).mpc
        if budget.geometry_literal_max_iterations is not None:
            params.max_iterations = budget.geometry_literal_max_iterations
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
        solvers[solver] = LiteralAtStates(
            solve=SolveStats.of_solutions(solutions),
            per_step_with_build=SolveStats.of(calls, [s.iterations for s in solutions]),
            status_counts=status_counts(s.status for s in solutions),
            value_comparison={
                "project_snopt_cold": ValueComparison.of(differences),
                "project_snopt_from_literal_plan": ValueComparison.of(same_optimum),
            },
        )
    return GeometryLiteral(
        steps=steps,
        project_snopt_loop_median_ms_at_these_steps=1e3 * float(np.median(run.solve_time_s[steps])),
        project_snopt_cold_status_counts=status_counts(s.status for s in cold),
        solvers=solvers,
    )


def geometry_scenario(scenario: Scenario, budget: Budget, tick: Callable[[], None]) -> GeometryScenario:
    """One scenario: the project's closed loop with SNOPT (always) and ``budget.geometry_solvers``, the
    literal at states of its SNOPT loop."""
    scenario = cut_to_steps(scenario, budget.geometry_steps)
    project, runs = {}, {}
    for solver in dict.fromkeys(("snopt", *budget.geometry_solvers)):
        runs[solver] = run_closed_loop(with_mpc(scenario, solver))
        project[solver] = ClosedLoopTiming.of(runs[solver])
        tick()
    literal = geometry_literal(scenario, runs["snopt"], budget)
    tick()
    ipopt = literal.solvers.get("ipopt")
    speedup = ipopt.solve.median_ms / project["snopt"].solve.median_ms if ipopt is not None else float("nan")
    return GeometryScenario(project=project, literal=literal, speedup_project_snopt_vs_literal_ipopt=speedup)


def point_target(scenario: Scenario, count: int) -> Scenario:
    """``scenario`` on the cube's corners (count 8) or ``count`` face points, with Gamma_f and R scaled by a/8,
    as in the paper section's point growth: the terminal bound and the thrust weight per point stay Table 1's."""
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


def geometry_point_growth(scenario: Scenario, budget: Budget, tick: Callable[[], None]) -> GeometryPointGrowth:
    """The project's SNOPT closed loop on ``scenario``, ``budget.geometry_point_steps`` steps, per point count."""
    base = cut_to_steps(scenario, budget.geometry_point_steps)
    rows = []
    for count in budget.geometry_point_counts:
        run = run_closed_loop(point_target(base, count))
        rows.append(GrowthRow.of(count, run.solve_time_s, run.iterations, run.solver_status))
        tick()
    times = {row.size: row.solve.median_ms for row in rows}
    return GeometryPointGrowth(
        series=GrowthSeries.fit("points", rows),
        median_ratio_98_to_8=times[98] / times[8] if {8, 98} <= set(times) else float("nan"),
    )


def geometry_units(budget: Budget) -> int:
    """Progress units of :func:`geometry_section`: a closed loop, a literal, a point count each."""
    loops = len(dict.fromkeys(("snopt", *budget.geometry_solvers)))
    return len(GEOMETRY_SCENARIOS) * (loops + 1) + len(budget.geometry_point_counts)


def geometry_section(scenario_dir: Path, budget: Budget, tick: Callable[[], None] = lambda: None) -> GeometrySection:
    """GEOMETRY_SCENARIOS from ``scenario_dir`` (NAME.yaml): the project's closed loops, the literal at their
    states, the point growth on the first; ``tick()`` after each of :func:`geometry_units`."""
    scenarios = {name: load_scenario(Path(scenario_dir) / f"{name}.yaml") for name in GEOMETRY_SCENARIOS}
    return GeometrySection(
        scenarios={name: geometry_scenario(scenario, budget, tick) for name, scenario in scenarios.items()},
        point_growth=geometry_point_growth(scenarios[GEOMETRY_SCENARIOS[0]], budget, tick),
    )
