"""A closed loop's solves again, each from what the controller had at t_i, under the same or another program.

Step i (i >= 1) starts from x(t_i) as the controller saw it, P(t_i) and the plan followed at t_(i-1) shifted by
one step, which is the controller's warm start whenever its previous plan was followed, so that the same
program replays the loop's iteration counts exactly.  Another program (other mpc fields, other solver options)
then measures what a change does to the same solves without the closed loop moving off the same states.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable, Sequence

import numpy as np

from drake_inspect.estimation.kalman import vector_to_blocks
from drake_inspect.mpc.program import InspectionMpcProgram
from drake_inspect.mpc.solution import MpcPlan, SolverStatus
from drake_inspect.sim.closed_loop import ClosedLoopRun


@dataclasses.dataclass
class ReplayedSolves:
    """The replayed steps, their iteration counts against the loop's, and how they ended."""

    steps: list[int]  # i
    iterations: list[int]  # major (SNOPT) / outer (IPOPT) iterations of the replayed solve (-1: unknown)
    recorded_iterations: list[int]  # the closed loop's at the same steps
    converged: list[bool]  # status 1
    solve_time_s: list[float]  # s

    @property
    def median_iterations(self) -> float:
        return float(np.median(self.iterations))

    @property
    def recorded_median_iterations(self) -> float:
        return float(np.median(self.recorded_iterations))

    def summary(self) -> dict:
        return {
            "steps": len(self.steps),
            "median_iterations": self.median_iterations,
            "mean_iterations": float(np.mean(self.iterations)),
            "recorded_median_iterations": self.recorded_median_iterations,
            "converged": int(sum(self.converged)),
            "solve_time_median_ms": 1e3 * float(np.median(self.solve_time_s)),
            "same_iterations_as_recorded": int(sum(a == b for a, b in zip(self.iterations, self.recorded_iterations))),
        }


def replay_solves(
    run: ClosedLoopRun,
    program: InspectionMpcProgram,
    steps: Sequence[int] | None = None,
    progress: Callable[[int, int], None] | None = None,
) -> ReplayedSolves:
    """Solves ``program`` at each of ``steps`` (default 1 .. M-1) of ``run`` from the shifted previous plan.

    Raises ValueError for a step outside 1 .. M-1 (step 0 has no previous plan) or a program whose horizon
    differs from the run's (the shifted plan would not fit it).
    """
    count = len(run.times_s)
    steps = list(range(1, count)) if steps is None else [int(i) for i in steps]
    bad = [i for i in steps if not 1 <= i < count]
    if bad or not steps:
        raise ValueError(f"steps must be a non-empty list within 1 .. {count - 1} (the run's), got {bad or steps}")
    if program.horizon_steps != run.planned_thrust_N.shape[1]:
        raise ValueError(
            f"the program's horizon ({program.horizon_steps}) must be the run's ({run.planned_thrust_N.shape[1]})"
        )
    replayed = ReplayedSolves([], [], [], [], [])
    for done, i in enumerate(steps):
        previous = MpcPlan(run.planned_states[i - 1], run.planned_thrust_N[i - 1], float(run.times_s[i - 1]))
        state = run.navigation_states[i]
        guess = program.guesses.shifted(previous, state)
        solution = program.solve(state, vector_to_blocks(run.covariance_km2[i]), guess, float(run.times_s[i]))
        replayed.steps.append(i)
        replayed.iterations.append(int(solution.iterations))
        replayed.recorded_iterations.append(int(run.iterations[i]))
        replayed.converged.append(solution.status == SolverStatus.CONVERGED)
        replayed.solve_time_s.append(float(solution.solve_time_s))
        if progress is not None:
            progress(done + 1, len(steps))
    return replayed
