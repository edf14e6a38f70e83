"""Growth series of the paper section: the solve time against the horizon N and against the number of points."""

from __future__ import annotations

import time

import numpy as np

from drake_inspect.estimation.kalman import vector_to_blocks
from drake_inspect.mpc.literal import solve_literal_transcription
from drake_inspect.mpc.solution import MpcSolution
from drake_inspect.scenario import Scenario
from drake_inspect.sim.closed_loop import ClosedLoopRun
from drake_inspect.sim.reference_loop import ReferenceLoop
from drake_inspect.studies.benchmark.budget import SOLVERS, Budget
from drake_inspect.studies.benchmark.programs import (
    APPROACH_END_S,
    initial_blocks,
    make_program,
    warm_or_cold,
    with_mpc,
)
from drake_inspect.studies.benchmark.records import GrowthRow, GrowthSeries


def warm_started_loop(
    scenario: Scenario, solver: str, start: tuple[np.ndarray, np.ndarray], steps: int, **mpc
) -> tuple[list[MpcSolution], list[float]]:
    """The project's program (mpc fields ``mpc``) warm-started along ``steps`` steps of the reference loop from
    ``start`` (state, blocks): its solutions and the time of each whole solve call, s."""
    program = make_program(scenario, solver, **mpc)
    calls = []

    def solve(state, blocks, previous, time_s):
        call = time.perf_counter()
        solution = warm_or_cold(program, state, blocks, previous, time_s)
        calls.append(time.perf_counter() - call)
        return solution

    history = ReferenceLoop.from_scenario(scenario).run(*start, steps, solve, scenario.time_step_s)
    return [step.solution for step in history], calls


def literal_repeats(
    scenario: Scenario, blocks: np.ndarray, repeats: int, **mpc
) -> tuple[list[MpcSolution], list[float]]:
    """The literal program (IPOPT, mpc fields ``mpc``) at x(t_0), ``repeats`` times: solutions, build + solve times."""
    params = with_mpc(scenario, "ipopt", **mpc).mpc
    solutions, calls = [], []
    for _ in range(repeats):
        start = time.perf_counter()
        solutions.append(solve_literal_transcription(scenario.initial_state, blocks, scenario, params))
        calls.append(time.perf_counter() - start)
    return solutions, calls


def horizon_growth(scenario: Scenario, run: ClosedLoopRun, budget: Budget) -> dict[str, GrowthSeries]:
    """Growth with N from the paper's x(t_0) (the approach, where the target is judged) and from station keeping.

    Station keeping starts at the project's SNOPT closed loop ``run``'s first sample at or after
    APPROACH_END_S, already on the keep-out sphere: most of its distance constraints are active, so it
    shows the growth of converged solves apart from the approach's stalls.  The literal (IPOPT) is solved
    ``budget.literal_scaling_steps`` times from x(t_0) per N in ``budget.literal_horizons``.
    """
    k = int(np.searchsorted(run.times_s, APPROACH_END_S))
    if k >= len(run.times_s):
        raise ValueError(f"the paper run must last past {APPROACH_END_S} s to measure station keeping")
    points = run.covariance_km2.shape[1] // 9
    starts = {
        "": (np.array(scenario.initial_state), initial_blocks(scenario, points)),
        "_station_keeping": (run.states[k], vector_to_blocks(run.covariance_km2[k])),
    }
    out = {}
    for solver in SOLVERS:
        for phase, start in starts.items():
            rows = []
            for N in budget.horizons:
                solutions, _ = warm_started_loop(scenario, solver, start, budget.scaling_steps, horizon_steps=N)
                rows.append(GrowthRow.of_solutions(N, solutions))
            out[f"project_{solver}{phase}"] = GrowthSeries.fit("horizon_steps", rows)
    rows = []
    for N in budget.literal_horizons:
        solutions, _ = literal_repeats(scenario, starts[""][1], budget.literal_scaling_steps, horizon_steps=N)
        rows.append(GrowthRow.of_solutions(N, solutions))
    out["literal_ipopt"] = GrowthSeries.fit("horizon_steps", rows)
    return out


def point_growth(scenario: Scenario, budget: Budget) -> dict[str, GrowthSeries]:
    """Growth with the number of points a, with Gamma_f and R scaled by a/8.

    Then J = (a/8) x Table 1's J of the average point, so every count has the same optimum and, divided by
    the program's cost unit S Gamma_f, the very same scaled program: the times measure size, not a
    different trade-off.  With isotropic sensing the points' positions never enter the MPC, only their
    number: the project's program is one covariance channel of multiplicity 3a, the literal one carries 3a
    covariance variables per stage.  Growth is fitted on the time per call (the project: solve, the
    channels and the check of all a blocks; the literal: build and solve), the solver's share apart.
    """
    project, literal = [], []
    for count in budget.point_counts:
        per_point = {
            "terminal_covariance_trace_km2": scenario.mpc.terminal_covariance_trace_km2 * count / 8,
            "control_weight_per_kN2": scenario.mpc.control_weight_per_kN2 * count / 8,
        }
        blocks = initial_blocks(scenario, count)
        start = (np.array(scenario.initial_state), blocks)
        solutions, calls = warm_started_loop(scenario, "snopt", start, budget.scaling_steps, **per_point)
        project.append(GrowthRow.of_solutions(count, solutions, calls))
        if count in budget.literal_point_counts:
            solutions, calls = literal_repeats(scenario, blocks, budget.literal_scaling_steps, **per_point)
            literal.append(GrowthRow.of_solutions(count, solutions, calls))
    return {
        "project_snopt": GrowthSeries.fit("points", project, "median_call_ms"),
        "literal_ipopt": GrowthSeries.fit("points", literal, "median_call_ms"),
    }
