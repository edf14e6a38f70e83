"""The safety features on the paper run: keep-out between samples, passive safety, and the fallback re-check."""

from __future__ import annotations

import time

import numpy as np

from drake_inspect.scenario import Scenario
from drake_inspect.sim.closed_loop import run_closed_loop
from drake_inspect.sim.reference_loop import ReferenceLoop
from drake_inspect.studies.benchmark.budget import SOLVERS, Budget
from drake_inspect.studies.benchmark.programs import initial_blocks, make_program, warm_or_cold, with_mpc
from drake_inspect.studies.benchmark.records import (
    FallbackRecheck,
    SafetyFeatures,
    SafetyRun,
    SolveStats,
    status_counts,
)

#: The variants of the paper's mpc block, and the solvers each runs with; "paper" is the ratios' reference.
SAFETY_VARIANTS: dict[str, tuple[dict, tuple[str, ...]]] = {
    "paper": ({}, SOLVERS),
    "between_samples_4": ({"keep_out_between_samples": 4}, SOLVERS),
    "between_samples_4_passive_300s": (
        {"keep_out_between_samples": 4, "passive_safety_horizon_s": 300.0},
        ("snopt",),
    ),
}
#: The variants whose SNOPT runs are repeated budget.closed_loop_repeats times (the ratio target is judged on
#: them, pooled); every other run is one.
REPEATED_VARIANTS = ("paper", "between_samples_4")


def safety_run(scenario: Scenario, variant: str, solver: str, repeats: int) -> SafetyRun:
    """The paper's closed loop with ``variant``'s mpc fields and ``solver``, ``repeats`` times."""
    fields, _ = SAFETY_VARIANTS[variant]
    runs = [run_closed_loop(with_mpc(scenario, solver, **fields)) for _ in range(repeats)]
    summary = runs[0].summary()
    return SafetyRun(
        variant=variant,
        solver=runs[0].solver,
        runs=repeats,
        solve=SolveStats.of(
            np.concatenate([r.solve_time_s for r in runs]), np.concatenate([r.iterations for r in runs])
        ),
        median_solve_ratio_to_paper=float("nan"),
        status_counts=status_counts(runs[0].solver_status),
        plan_source_counts=summary["plan_source_counts"],
        min_distance_at_samples_km=summary["min_distance_at_samples_km"],
        min_distance_continuous_km=summary["min_distance_continuous_km"],
        continuous_dip_km=scenario.mpc.min_distance_km - summary["min_distance_continuous_km"],
        total_delta_v_m_s=summary["total_delta_v_m_s"],
        final_covariance_trace_km2=summary["final_covariance_trace_km2"],
        build_s=float(np.median([r.build_time_s for r in runs])),
    )


def fallback_recheck(scenario: Scenario) -> FallbackRecheck:
    """The fallback re-check in full (cost_and_trace, violations and holds of the shifted plan), every feature
    off: what each step pays beyond the solve, timed along the reference loop of the paper run."""
    program = make_program(scenario, "snopt")
    times, solves = [], []

    def solve(state, blocks, previous, time_s):
        if previous is not None:
            fallback = program.guesses.shifted(previous.plan, state)
            start = time.perf_counter()
            _, trace = program.check.cost_and_trace(blocks, fallback)
            program.check.holds(program.check.violations(state, blocks, fallback, trace))
            times.append(time.perf_counter() - start)
        solution = warm_or_cold(program, state, blocks, previous, time_s)
        solves.append(solution.solve_time_s)
        return solution

    blocks = initial_blocks(scenario, program.model.num_points)
    loop = ReferenceLoop.from_scenario(scenario)
    loop.run(scenario.initial_state, blocks, scenario.num_steps, solve, scenario.time_step_s)
    return FallbackRecheck(
        steps=len(times),
        median_us=1e6 * float(np.median(times)) if times else float("nan"),
        max_us=1e6 * float(np.max(times)) if times else float("nan"),
        fraction_of_median_solve=float(np.median(times) / np.median(solves)) if times else float("nan"),
    )


def safety_features(scenario: Scenario, budget: Budget) -> SafetyFeatures:
    """The paper's closed loop with each of SAFETY_VARIANTS, and the fallback re-check's cost."""
    runs = {}
    for variant, (_, solvers) in SAFETY_VARIANTS.items():
        for solver in solvers:
            repeats = budget.closed_loop_repeats if solver == "snopt" and variant in REPEATED_VARIANTS else 1
            run = runs[f"{variant}_{solver}"] = safety_run(scenario, variant, solver, repeats)
            if variant != "paper":  # the first variant: its runs are there
                run.median_solve_ratio_to_paper = run.solve.median_ms / runs[f"paper_{solver}"].solve.median_ms
    return SafetyFeatures(runs=runs, fallback_recheck=fallback_recheck(scenario))
