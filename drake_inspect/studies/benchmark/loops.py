"""The paper section's closed loops: the project's (the Drake diagram) and the literal's (the numpy reference
loop), and the literal solved on the project loop's inputs (reference accuracy)."""

from __future__ import annotations

import time

import numpy as np

from drake_inspect.dynamics.hcw import discretize_hcw
from drake_inspect.estimation.kalman import vector_to_blocks
from drake_inspect.mpc.check import ConstraintCheck
from drake_inspect.mpc.literal import solve_literal_transcription
from drake_inspect.mpc.solution import SolverStatus
from drake_inspect.scenario import Scenario
from drake_inspect.sensing.model import MeasurementModel
from drake_inspect.sim.closed_loop import ClosedLoopRun, run_closed_loop
from drake_inspect.sim.reference_loop import ReferenceLoop
from drake_inspect.studies.benchmark.budget import SOLVERS, Budget
from drake_inspect.studies.benchmark.programs import (
    initial_blocks,
    make_program,
    relative_difference,
    warm_or_cold,
    with_mpc,
)
from drake_inspect.studies.benchmark.records import (
    ClosedLoopTiming,
    LiteralClosedLoop,
    LoopComparison,
    ReferenceAccuracy,
    RepeatedClosedLoop,
    SolveStats,
    largest,
    status_counts,
)


def project_closed_loop(scenario: Scenario, solver: str, repeats: int) -> tuple[RepeatedClosedLoop, ClosedLoopRun]:
    """The Drake diagram with ``solver``, ``repeats`` times: its record and the run of median wall time."""
    runs = [run_closed_loop(with_mpc(scenario, solver)) for _ in range(repeats)]
    glue = [1.0 - float(r.solve_time_s.sum()) / r.wall_time_s for r in runs]
    run = sorted(runs, key=lambda r: r.wall_time_s)[len(runs) // 2]
    record = RepeatedClosedLoop(
        run=ClosedLoopTiming.of(run),
        solver_fraction=1.0 - float(np.median(glue)),
        glue_fraction=float(np.median(glue)),
        repeats_wall_s=[r.wall_time_s for r in runs],
        repeats_glue_fraction=glue,
    )
    return record, run


def literal_closed_loop(scenario: Scenario, solver: str, budget: Budget) -> LiteralClosedLoop:
    """The literal program with ``solver`` deciding the thrust of the reference loop; the project's program
    (every solver, warm-started) solved on the same inputs at every step.

    The wall time counts the literal steps only (build, solve, plant and covariance step), not the project's
    solves that share the loop; those give a paired speedup on identical inputs.
    """
    params = with_mpc(scenario, solver).mpc
    projects = {s: make_program(scenario, s) for s in SOLVERS}
    previous = dict.fromkeys(SOLVERS)
    literals, calls, beside = [], [], 0.0
    project_times = {s: [] for s in SOLVERS}
    differences = {s: [] for s in SOLVERS}
    optimized_part_differences = {s: [] for s in SOLVERS}
    thrust_differences = {s: [] for s in SOLVERS}
    S = scenario.mpc.covariance_weight_per_km2

    def solve(state, blocks, _previous, time_s):
        nonlocal beside
        call = time.perf_counter()
        literal = solve_literal_transcription(state, blocks, scenario, params)
        calls.append(time.perf_counter() - call)
        literals.append(literal)
        start = time.perf_counter()
        for s, program in projects.items():
            project = previous[s] = warm_or_cold(program, state, blocks, previous[s], time_s)
            project_times[s].append(project.solve_time_s)
            if literal.status == project.status == SolverStatus.CONVERGED:
                # S tr(Gamma_0) is in both costs and no plan changes it.
                constant = S * float(np.trace(blocks, axis1=1, axis2=2).sum())
                differences[s].append(relative_difference(literal.value, project.value))
                optimized_part_differences[s].append(
                    relative_difference(literal.value - constant, project.value - constant)
                )
                thrust_differences[s].append(float(np.abs(literal.plan.thrust_N[0] - project.plan.thrust_N[0]).max()))
        beside += time.perf_counter() - start
        return literal

    steps = scenario.num_steps if budget.literal_steps is None else budget.literal_steps
    points = projects["snopt"].model.num_points
    start = time.perf_counter()
    ReferenceLoop.from_scenario(scenario).run(
        scenario.initial_state, initial_blocks(scenario, points), steps, solve, scenario.time_step_s
    )
    wall = time.perf_counter() - start - beside
    solve_stats = SolveStats.of_solutions(literals)
    return LiteralClosedLoop(
        solver=solver,
        solve=solve_stats,
        per_step_with_build=SolveStats.of(calls, [s.iterations for s in literals]),
        status_counts=status_counts(s.status for s in literals),
        closed_loop_wall_s=wall,
        value_comparison={
            f"project_{s}": LoopComparison(
                paired_median_speedup=solve_stats.median_ms / (1e3 * float(np.median(project_times[s]))),
                steps_both_converged=len(differences[s]),
                max_relative_difference=largest(differences[s]),
                max_relative_difference_excluding_S_tr_Gamma0=largest(optimized_part_differences[s]),
                max_first_thrust_difference_N=largest(thrust_differences[s]),
            )
            for s in SOLVERS
        },
    )


def reference_accuracy(scenario: Scenario, run: ClosedLoopRun, budget: Budget) -> ReferenceAccuracy:
    """The literal program (IPOPT) on the inputs of the project's SNOPT closed loop ``run``: J* the other way round.

    Also J of eq. 22 re-evaluated at the literal plan by full Kalman propagation (ConstraintCheck.cost): the
    literal's raw gamma rows meet their equality only to the absolute constraint tolerance, so its reported
    J* can be off where its own plan is not.
    """
    steps = len(run.states) if budget.literal_steps is None else min(budget.literal_steps, len(run.states))
    params = with_mpc(scenario, "ipopt").mpc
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
    return ReferenceAccuracy(
        steps=steps,
        status_counts=status_counts(statuses),
        steps_both_converged=len(differences),
        max_relative_difference=largest(differences),
        median_relative_difference=float(np.median(differences)) if differences else float("nan"),
        max_relative_difference_reevaluated=largest(np.abs(reevaluated)),
        largest_literal_improvement_reevaluated=max(0.0, -min(reevaluated)) if reevaluated else float("nan"),
        max_first_thrust_difference_N=largest(thrust_differences),
    )
