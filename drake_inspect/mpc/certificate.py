"""The per-step certificate of recursive feasibility and of the value's decrease (docs/stability.md).

Eq. 22 as the program poses it (the paper's J_N, ConstraintCheck.cost):

    J(i) = sum_{k=0}^{N-1} [beta_k' R beta_k + S tr Gamma_{k|i}] + S tr Gamma_{N|i} + pen(tr Gamma_{N|i}),

with Gamma_{0|i} = P(t_i) and pen the soft terminal bound's S Gamma_f rho_s sigma (zero for the hard bound).
Its k = 0 terms are the stage cost applied at t_i, l_i = beta_0' R beta_0 + S tr P(t_i).

The candidate at t_{i+1} is the plan followed at t_i shifted by one step with one zero-thrust coast step
appended (the controller's fallback, :meth:`~drake_inspect.mpc.guesses.PlanGuesses.shifted`).  In the
nominal loop (the plant flies the model, the filter's P(t_{i+1}) is the prediction's Gamma_{1|i}) its
eq. 22 is term by term the tail of J(i) plus one coast stage:

    J_shift(i+1) = J(i) - l_i + S tr Gamma_{N+1|i} + pen(tr Gamma_{N+1|i}) - pen(tr Gamma_{N|i}),

with Gamma_{N+1|i} the reference propagation one coast step past alpha_N.  The controller follows the
cheaper of the new solve and the shifted plan wherever the shifted plan passes the check
(:func:`~drake_inspect.mpc.safety.choose_plan`), so J(i+1) <= J_shift(i+1) and

    value_decrease = J(i+1) - J(i) + l_i <= tail_bound = S tr Gamma_{N+1|i} + pen(Gamma_{N+1|i}) - pen(Gamma_{N|i}).

No terminal cost of this problem makes the tail <= 0 (S tr Gamma > 0 at every stage: the stage cost never
vanishes), so the bound is practical: with a terminal covariance that the coast keeps <= Gamma_f the tail
is <= S Gamma_f, and the average stage cost of the closed loop is <= S Gamma_f + (J(0) - J(M)) / M.
Where the truth filter's P(t_{i+1}) exceeds the prediction's Gamma_{1|i} (hard gates against the smooth
ones), J_shift exceeds the identity's value and a step can fail the certificate with the shifted plan
feasible: the certificate then says the theorem's assumption broke, not the solver.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from drake_inspect.mpc.check import CHECK_TOLERANCES, ConstraintCheck
from drake_inspect.mpc.params import MpcParams, control_cost, terminal_penalty
from drake_inspect.mpc.solution import MpcPlan


@dataclasses.dataclass(frozen=True)
class StepTerms:
    """What the plan followed at t_i leaves for the certificate of t_{i+1}."""

    value: float  # J(i), eq. 22 of the plan followed at t_i
    stage_cost: float  # l_i = beta_0' R beta_0 + S tr P(t_i), eq. 22's k = 0 terms
    tail_bound: float  # S tr Gamma_{N+1|i} + pen(Gamma_{N+1|i}) - pen(Gamma_{N|i}), the coast stage's share

    def as_vector(self) -> np.ndarray:
        return np.array([self.value, self.stage_cost, self.tail_bound])

    @classmethod
    def from_vector(cls, values: np.ndarray) -> StepTerms:
        return cls(*(float(v) for v in values))


@dataclasses.dataclass(frozen=True)
class Certificate:
    """The certificate of the step t_{i-1} -> t_i (NaN where undefined: the first step, a non-finite J)."""

    shifted_feasible: float  # 1 if the shifted plan passes the check at t_i, 0 if not, NaN at the first step
    value_decrease: float  # J(i) - J(i-1) + l_{i-1}
    tail_bound: float  # the tail term of StepTerms at t_{i-1}
    certified: float  # 1 if shifted_feasible and value_decrease <= tail_bound + value_tolerance, else 0

    def as_vector(self) -> np.ndarray:
        return np.array([self.shifted_feasible, self.value_decrease, self.tail_bound, self.certified])


#: The certificate of a step with no previous plan (the first step).
UNDEFINED = Certificate(np.nan, np.nan, np.nan, np.nan)


def stage_cost(params: MpcParams, thrust_N: np.ndarray, covariance_trace_km2: float) -> float:
    """beta' R beta + S tr Gamma (eq. 22's stage k, R = r I in N^-2 via the kN^-2 weight, S per km^2)."""
    return control_cost(thrust_N, params) + params.covariance_weight_per_km2 * float(covariance_trace_km2)


def coast_appended(plan: MpcPlan, state_matrix: np.ndarray) -> MpcPlan:
    """``plan`` with one zero-thrust step appended: alpha_{N+1} = A_d alpha_N (N+2 states, N+1 thrusts)."""
    states = np.vstack([plan.states, plan.states[-1] @ np.asarray(state_matrix).T])
    thrust = np.vstack([plan.thrust_N, np.zeros((1, 3))])
    return MpcPlan(states=states, thrust_N=thrust, start_time_s=plan.start_time_s)


def step_terms(
    check: ConstraintCheck, state_matrix: np.ndarray, covariance_blocks: np.ndarray, plan: MpcPlan, value: float
) -> StepTerms:
    """J(i), l_i and the tail term of the plan followed at t_i from P(t_i) = ``covariance_blocks``.

    Gamma_{N|i} and Gamma_{N+1|i} by the check's reference propagation (its covariance, not the program's
    rows) along ``plan`` with one coast step appended.
    """
    p = check.params
    traces = check.covariance_trace(covariance_blocks, coast_appended(plan, state_matrix))
    tail = p.covariance_weight_per_km2 * float(traces[-1])
    tail += terminal_penalty(traces[-1], p) - terminal_penalty(traces[-2], p)
    return StepTerms(float(value), stage_cost(p, plan.thrust_N[0], traces[0]), tail)


def value_tolerance(params: MpcParams, previous_value: float, value: float) -> float:
    """How far value_decrease may exceed tail_bound and still count as within the bound (eq. 22's units).

    The solver stops where the scaled problem is optimal and feasible to its optimality and constraint
    tolerances, so its J* and the check's eq. 22 of the same plan (the fallback's value) agree to that
    relative order; CHECK_TOLERANCES of it, as the check allows its constraints, of the larger J.
    """
    relative = CHECK_TOLERANCES * max(params.optimality_tolerance, params.constraint_tolerance)
    return relative * max(abs(previous_value), abs(value))


def certify(previous: StepTerms | None, value: float, shifted_feasible: bool | None, params: MpcParams) -> Certificate:
    """The certificate of the step to t_i, whose followed plan is worth J(i) = ``value``.

    ``previous`` are the StepTerms of t_{i-1} and ``shifted_feasible`` the check's verdict on the shifted plan
    at t_i (both None at the first step).
    """
    if previous is None or shifted_feasible is None:
        return UNDEFINED
    decrease = value - previous.value + previous.stage_cost
    if not np.isfinite(decrease):
        return Certificate(float(shifted_feasible), np.nan, previous.tail_bound, 0.0)
    within = decrease <= previous.tail_bound + value_tolerance(params, previous.value, value)
    return Certificate(float(shifted_feasible), decrease, previous.tail_bound, float(shifted_feasible and within))
