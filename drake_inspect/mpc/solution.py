"""What a solve returns: the plan, its status (fmincon's numbering) and the independent check's verdict."""

import dataclasses
import enum

import numpy as np

#: Constraint groups that say nothing about a plan (the measured state's own keep-out): a controller choosing
#: between plans leaves them out, and solver_status keeps them.
STATE_GROUPS = ("initial_distance",)


class SolverStatus(enum.IntEnum):
    """Solver outcome, numbered with MATLAB fmincon's exit-flag meaning."""

    CONVERGED = 1  # converged to a point that satisfies the constraints
    ITERATION_LIMIT = 0  # stopped at the iteration limit; may be feasible or not
    INFEASIBLE = -2  # converged to a point that violates the constraints
    UNBOUNDED = -3  # objective unbounded below
    FAILED = -4  # any other failure (numerical difficulty, invalid input, ...)


@dataclasses.dataclass
class MpcPlan:
    """A trajectory over the horizon: the warm start and the returned optimum."""

    states: np.ndarray  # (N+1, 6) km, km/s: alpha_0..alpha_N
    thrust_N: np.ndarray  # (N, 3) N: beta_0..beta_{N-1}
    start_time_s: float = 0.0  # t_i, s, of alpha_0: where the gates, the sun and the target's pose are taken


@dataclasses.dataclass
class MpcSolution:
    """What one solve returns."""

    plan: MpcPlan
    # (N+1,) km^2: tr(Gamma_k) as the program predicts it; where the solve did not converge,
    # by Kalman propagation along the plan (the program's covariance rows need not hold there).
    covariance_trace_km2: np.ndarray
    # J*, eq. 22, unscaled, including S tr(Gamma_0); where the solve did not converge, eq. 22
    # re-evaluated at the returned plan (ConstraintCheck.cost).  u* (N) for "min_thrust_bound".
    value: float
    status: SolverStatus
    solver: str
    solve_time_s: float  # wall time inside the solver call, s
    iterations: int  # major (SNOPT) or outer (IPOPT) iterations; -1 if unknown
    solution_result: str  # Drake's SolutionResult name, for diagnosis
    # Largest violation per constraint group at the returned plan, checked
    # independently of the solver (see ConstraintCheck.violations).
    violations: dict[str, float]
    # Per group of ``violations``: met within tolerance (ConstraintCheck.holds), without the
    # objective's ignored groups ("thrust" for "min_thrust_bound", the soft groups for "recovery").
    holds: dict[str, bool]

    @property
    def plan_passes(self) -> bool:
        """Every group of :attr:`holds` but the measured state's own (STATE_GROUPS) holds: the plan may be followed."""
        return all(holds for name, holds in self.holds.items() if name not in STATE_GROUPS)


def better_solution(first: MpcSolution, second: MpcSolution) -> MpcSolution:
    """Of two solves of one program, the one whose plan passes (:attr:`MpcSolution.plan_passes`), then the cheaper.

    Ties and two failures keep ``first``.
    """
    if first.plan_passes != second.plan_passes:
        return first if first.plan_passes else second
    return second if second.plan_passes and second.value < first.value else first
