"""Warm against cold starts of the project's program, replayed on the inputs of its SNOPT closed loop."""

from __future__ import annotations

import numpy as np

from drake_inspect.estimation.kalman import vector_to_blocks
from drake_inspect.mpc.solution import MpcPlan
from drake_inspect.scenario import Scenario
from drake_inspect.sim.closed_loop import ClosedLoopRun
from drake_inspect.studies.benchmark.programs import APPROACH_END_S, make_program, warm_or_cold
from drake_inspect.studies.benchmark.records import SolveStats, StartStats, WarmVersusCold, status_counts


def warm_versus_cold(scenario: Scenario, run: ClosedLoopRun, solver: str) -> WarmVersusCold:
    """The project's program with ``solver`` at every (x(t_i), P(t_i)) of ``run``: warm, cold and from zeros."""
    inputs = [(x, vector_to_blocks(p), float(t)) for x, p, t in zip(run.states, run.covariance_km2, run.times_s)]
    program = make_program(scenario, solver)
    warm, previous = [], None
    for state, blocks, t in inputs:
        previous = warm_or_cold(program, state, blocks, previous, t)
        warm.append(previous)
    N = program.horizon_steps
    zero_plan = MpcPlan(states=np.zeros((N + 1, 6)), thrust_N=np.zeros((N, 3)))
    starts = {
        "warm": warm,
        # The paper's first-horizon guess, used at every step.
        "cold": [program.solve(state, blocks, None, t) for state, blocks, t in inputs],
        # No information at all: every state and thrust zero (the channels follow them).
        "cold_zero_plan": [program.solve(state, blocks, zero_plan, t) for state, blocks, t in inputs],
    }
    stats = {
        name: StartStats(SolveStats.of_solutions(solutions), status_counts(s.status for s in solutions))
        for name, solutions in starts.items()
    }
    approach = run.times_s < APPROACH_END_S
    by_phase = {
        phase: {
            name: float(np.median(np.array([s.iterations for s in solutions])[mask])) if mask.any() else float("nan")
            for name, solutions in starts.items()
        }
        for phase, mask in (("approach", approach), ("station_keeping", ~approach))
    }
    warm_stats = stats["warm"].solve

    def ratio(cold: str, field: str) -> float:
        return getattr(warm_stats, field) / getattr(stats[cold].solve, field)

    return WarmVersusCold(
        warm=stats["warm"],
        cold=stats["cold"],
        cold_zero_plan=stats["cold_zero_plan"],
        median_iterations_by_phase=by_phase,
        warm_to_cold_median_iterations=ratio("cold", "median_iterations"),
        warm_to_cold_median_time=ratio("cold", "median_ms"),
        warm_to_cold_mean_iterations=ratio("cold", "mean_iterations"),
        warm_to_cold_zero_plan_median_iterations=ratio("cold_zero_plan", "median_iterations"),
        warm_to_cold_zero_plan_median_time=ratio("cold_zero_plan", "median_ms"),
        warm_to_cold_zero_plan_mean_iterations=ratio("cold_zero_plan", "mean_iterations"),
    )
