"""The safety policy: which plan the controller follows at a step, as a pure function of the candidates.

A failed or infeasible solve is a normal event.  At every step:

1. Candidates: the new solve's plan, and the fallback, the plan followed at t_{i-1} shifted by one step
   (zero thrust appended) and re-propagated from x(t_i).  Each counts only if it passes the independent
   :class:`~drake_inspect.mpc.check.ConstraintCheck` from the CURRENT state and P(t_i): every constraint
   group within tolerance, including the between-sample and passive-safety rows when they are on, but
   not the measured state's own keep-out (k = 0, which no plan changes; it still counts in
   solver_status).  A fallback that passed at t_{i-1} but no longer does is not followed.
   The fallback's verdict is returned whatever is followed: it is the certificate's shifted_feasible
   (:mod:`~drake_inspect.mpc.certificate`).
2. Of the candidates that pass, the cheaper by eq. 22 is followed (the solve's J*, or eq. 22
   re-evaluated by ConstraintCheck.cost where it did not converge, against ConstraintCheck.cost of the
   fallback); a tie goes to the new solve: "solved" or "fallback".
3. If neither passes: the recovery program's plan (``objective="recovery"``), warm-started from the
   fallback, if it passes its hard rows: "recovery".
4. Last resort, if even recovery's plan breaks its hard rows (a solver failure, or a state from which
   r_min cannot be kept at the next samples): every candidate's thrust (the new solve's, the
   fallback's, recovery's, and an escape plan that thrusts radially away from the target at u_max on
   the largest axis) is clipped to +-u_max, re-propagated from x(t_i), and the one whose samples
   k = 1..N come least inside r_min is followed (ties in that order): "last_resort".
"""

from __future__ import annotations

import dataclasses
import enum
from collections.abc import Callable

import numpy as np

from drake_inspect.mpc.check import ConstraintCheck
from drake_inspect.mpc.guesses import PlanGuesses
from drake_inspect.mpc.solution import STATE_GROUPS, MpcPlan, MpcSolution


class PlanSource(enum.IntEnum):
    """Which plan the controller followed at a step (the ``plan_source`` port holds the number)."""

    SOLVED = 0  # the new solve's plan: it passed the check and was not dearer than the fallback
    FALLBACK = 1  # the previous followed plan, shifted: it passed the check and was cheaper (or the only one)
    RECOVERY = 2  # neither passed; the recovery program's plan, which passed its hard rows
    LAST_RESORT = 3  # recovery's plan broke its hard rows too; the candidate with the least keep-out violation

    @property
    def word(self) -> str:
        """The name trajectory.csv and summary.json use: solved, fallback, recovery, last_resort."""
        return self.name.lower()


@dataclasses.dataclass(frozen=True)
class PlanChoice:
    """The plan a step follows and what it is worth."""

    source: PlanSource
    plan: MpcPlan
    value: float  # eq. 22 of the plan (J* where the solve converged and was followed)
    trace: np.ndarray  # (N+1,) km^2: tr(Gamma_k) along the plan
    # Whether the fallback (the previous followed plan, shifted) passes the check; None at the first step.
    fallback_passes: bool | None = None


def choose_plan(
    state: np.ndarray,
    covariance_blocks: np.ndarray,
    time_s: float,
    solution: MpcSolution,
    fallback: MpcPlan | None,
    check: ConstraintCheck,
    guesses: PlanGuesses,
    recover: Callable[[], MpcSolution],
) -> PlanChoice:
    """The plan to follow at t_i = ``time_s`` from x(t_i) = ``state`` and P(t_i) (module docstring).

    Args:
        state: x(t_i), km and km/s.
        covariance_blocks: P(t_i), (a, 3, 3) km^2.
        time_s: t_i, s.
        solution: the new solve.
        fallback: the previous followed plan, shifted and re-propagated from x(t_i); None at the first step.
        check: the independent check (the main program's).
        guesses: the main program's plans from thrust (their bounds are the planning bounds).
        recover: solves the recovery program; called only where no candidate passes.
    """
    if solution.plan_passes:
        choice = PlanChoice(PlanSource.SOLVED, solution.plan, solution.value, solution.covariance_trace_km2)
    else:
        choice = None
    fallback_passes = None
    if fallback is not None:
        # Checked whatever the solve gave: its verdict is the certificate's (the trace is reused, so
        # the check adds no second covariance propagation).
        cost, fallback_trace = check.cost_and_trace(covariance_blocks, fallback)
        violations = check.violations(state, covariance_blocks, fallback, fallback_trace)
        fallback_passes = all(check.holds(violations, STATE_GROUPS).values())
        if fallback_passes and (choice is None or cost < choice.value):
            choice = PlanChoice(PlanSource.FALLBACK, fallback, cost, fallback_trace)
    if choice is not None:
        return dataclasses.replace(choice, fallback_passes=fallback_passes)
    recovery = recover()
    if all(recovery.holds.values()):
        # Recovery reports eq. 22 re-evaluated at its plan (its own objective is the penalty's).
        return PlanChoice(
            PlanSource.RECOVERY, recovery.plan, recovery.value, recovery.covariance_trace_km2, fallback_passes
        )
    candidates = [recovery.plan, solution.plan] + ([fallback] if fallback is not None else [])
    plan = least_keep_out_violation(state, candidates + [escape_plan(state, time_s, guesses)], time_s, guesses)
    value, trace = check.cost_and_trace(covariance_blocks, plan)
    return PlanChoice(PlanSource.LAST_RESORT, plan, value, trace, fallback_passes)


def escape_plan(state: np.ndarray, time_s: float, guesses: PlanGuesses) -> MpcPlan:
    """Thrust radially away from the target, u_max on the largest axis, over the whole horizon."""
    u_max = guesses.params.max_thrust_N
    distance = np.linalg.norm(state[:3])
    direction = state[:3] / distance if distance > 0 else np.array([1.0, 0.0, 0.0])
    thrust = np.tile(u_max * direction / np.abs(direction).max(), (guesses.params.horizon_steps, 1))
    return guesses.from_thrust(state, thrust, time_s)


def least_keep_out_violation(
    state: np.ndarray, candidates: list[MpcPlan], time_s: float, guesses: PlanGuesses
) -> MpcPlan:
    """The candidate whose thrust, clipped and re-propagated from ``state``, comes least inside r_min at k >= 1."""
    r_min, u_max = guesses.params.min_distance_km, guesses.params.max_thrust_N
    best, best_violation = None, np.inf
    for candidate in candidates:
        thrust = np.clip(np.nan_to_num(candidate.thrust_N), -u_max, u_max)
        plan = guesses.from_thrust(state, thrust, time_s)
        violation = max(0.0, r_min - float(np.linalg.norm(plan.states[1:, :3], axis=1).min()))
        if violation < best_violation:
            best, best_violation = plan, violation
    return best
