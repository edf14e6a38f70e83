"""The program's three objectives: the paper's inspection cost, the mesh's minimum thrust, and recovery.

Each says how the thrust bound enters, which constraint groups get slacks, which groups its status
ignores, what its default guess is and what value it reports; the program (:mod:`~drake_inspect.mpc.program`)
builds the rest the same way for all three.

* ``inspection``: eq. 22 under eqs. 23-33 (with the soft terminal bound's sigma where asked).
* ``min_thrust_bound``: every constraint, but the per-axis thrust bound a variable u to minimize, so
  the optimum u* is the smallest u_max for which the horizon is feasible (the value is u*, in N).  Its
  default guess is the approach plan, not zero thrust.
* ``recovery``: the controller's always-solvable program.  The dynamics, the thrust bound and eq. 25 at
  the samples stay hard; the terminal distance, the terminal covariance and the between-sample and
  passive-safety rows (:data:`SOFT_GROUPS`) get one slack each, penalized exactly (L1 over the groups,
  each slack the group's largest scaled violation) with :data:`RECOVERY_PENALTY` on top of eq. 22.  It
  also bounds the zero-thrust coast from alpha_N over one orbit, softly: inside r_max (with the
  terminal distance) and outside r_min (a slack of its own).  So from outside the feasible region it
  steers back toward it without the myopia of an N dt horizon.  Its value is eq. 22 re-evaluated at
  the plan (ConstraintCheck.cost), its status is checked on the hard rows only.
"""

from __future__ import annotations

import numpy as np
from pydrake.solvers import MathematicalProgram

from drake_inspect.mpc.check import ConstraintCheck
from drake_inspect.mpc.params import MpcParams
from drake_inspect.mpc.solution import MpcPlan, SolverStatus
from drake_inspect.mpc.terminal_set import TERMINAL_SET_GROUPS

#: Constraint groups the "recovery" objective makes soft (exact penalties); the rest stay hard.
SOFT_GROUPS = ("terminal_distance", "terminal_covariance", "between_samples_distance", "passive_safety_distance")
#: Weight of each soft group's slack in the "recovery" objective, per unit of the scaled constraint
#: (1 = the bound itself), against eq. 22 divided by S Gamma_f (O(1) at station keeping).  An L1
#: penalty is exact: where the soft rows can be met, their slacks are zero at the optimum once the
#: weight exceeds the rows' multipliers; where they cannot, the optimum is the least total violation.
RECOVERY_PENALTY = 1e3
#: Recovery-only slack of the coast's keep-out rows.
COAST_KEEP_OUT = "coast_keep_out"


class Inspection:
    """Eq. 22 under eqs. 23-33, the paper's problem."""

    name = "inspection"
    ignored_groups: tuple[str, ...] = ()
    weighs_eq22 = True
    bounds_coast = False
    # With mpc.terminal_set nmt, the rows of the set of natural motion (hard).
    natural_motion_terminal = True
    free_thrust_bound = False
    # mpc.seek_hidden_points may start a second solve (the inspection cost only).
    seeks = True

    def add_thrust_rows(self, prog: MathematicalProgram, u: np.ndarray, params: MpcParams) -> None:
        prog.AddBoundingBoxConstraint(-params.max_thrust_N, params.max_thrust_N, u.reshape(-1))

    def add_slacks(self, prog: MathematicalProgram, params: MpcParams, cost_scale: float) -> dict:
        if not params.soft_terminal:
            return {}
        # sigma of the soft terminal bound: S Gamma_f rho_s sigma in J, rho_s sigma in the scaled cost.
        sigma = prog.NewContinuousVariables(1, "terminal_slack")[0]
        prog.AddBoundingBoxConstraint(0.0, np.inf, sigma)
        weight = (
            cost_scale * params.covariance_weight_per_km2 * params.terminal_covariance_trace_km2
        ) * params.terminal_slack_weight
        prog.AddLinearCost(np.array([weight]), 0.0, np.array([sigma]))
        return {"terminal_covariance": sigma}

    def default_guess(self, guesses, state: np.ndarray, eigenvalue_count: float, time_s: float) -> MpcPlan:
        return guesses.zero_thrust(state, time_s)

    def guess_extra(self, prog, initial_guess: np.ndarray, guess: MpcPlan, params: MpcParams) -> None:
        """Initial values of the objective's own variables (none here)."""

    def report(
        self,
        check: ConstraintCheck,
        status: SolverStatus,
        blocks: np.ndarray,
        plan: MpcPlan,
        value: float,
        trace: np.ndarray,
        result,
    ) -> tuple[float, np.ndarray]:
        """(value, tr Gamma_k) reported for a solve whose eq. 22 at the optimum is ``value``."""
        return check.reported(status, blocks, plan, value, trace)


class MinThrustBound(Inspection):
    """Every constraint, with the per-axis thrust bound the variable to minimize (the value is u*, N)."""

    name = "min_thrust_bound"
    ignored_groups = ("thrust",)
    weighs_eq22 = False
    free_thrust_bound = True
    seeks = False

    def add_thrust_rows(self, prog: MathematicalProgram, u: np.ndarray, params: MpcParams) -> None:
        bound = prog.NewContinuousVariables(1, "thrust_bound")
        self._thrust_bound = bound
        # -u <= beta <= u per axis; u is bounded only to keep the solver's box finite.
        flat = u.reshape(-1)
        ones = np.ones((flat.size, 1))
        lower, upper = np.zeros(flat.size), np.full(flat.size, np.inf)
        both = np.concatenate([flat, bound])
        prog.AddLinearConstraint(np.hstack([np.eye(flat.size), ones]), lower, upper, both)
        prog.AddLinearConstraint(np.hstack([-np.eye(flat.size), ones]), lower, upper, both)
        prog.AddBoundingBoxConstraint(0.0, 1e6, bound)
        prog.AddQuadraticCost(2.0 * np.eye(1), np.zeros(1), bound, is_convex=True)

    def add_slacks(self, prog: MathematicalProgram, params: MpcParams, cost_scale: float) -> dict:
        return {}

    def default_guess(self, guesses, state: np.ndarray, eigenvalue_count: float, time_s: float) -> MpcPlan:
        return guesses.approach(state, eigenvalue_count, time_s)

    def guess_extra(self, prog, initial_guess: np.ndarray, guess: MpcPlan, params: MpcParams) -> None:
        bound_guess = max(float(np.abs(guess.thrust_N).max()), params.max_thrust_N)
        prog.SetDecisionVariableValueInVector(self._thrust_bound, [bound_guess], initial_guess)

    def report(self, check, status, blocks, plan, value, trace, result) -> tuple[float, np.ndarray]:
        return result.GetSolution(self._thrust_bound)[0], trace


class Recovery(Inspection):
    """Dynamics, thrust and eq. 25 at the samples hard; the rest soft with exact L1 penalties; the coast bounded."""

    name = "recovery"
    # The set of natural motion is not among its rows (it must stay solvable; its soft coast rows
    # steer toward the set), so its status ignores the set's groups too.
    ignored_groups = SOFT_GROUPS + ("initial_distance",) + TERMINAL_SET_GROUPS
    bounds_coast = True
    natural_motion_terminal = False
    seeks = False

    def add_slacks(self, prog: MathematicalProgram, params: MpcParams, cost_scale: float) -> dict:
        # One slack per soft group, >= 0, penalized linearly: an exact (L1) penalty.
        slacks = {name: prog.NewContinuousVariables(1, name)[0] for name in SOFT_GROUPS + (COAST_KEEP_OUT,)}
        values = np.array(list(slacks.values()))
        prog.AddBoundingBoxConstraint(0.0, np.inf, values)
        prog.AddLinearCost(np.full(len(values), RECOVERY_PENALTY), 0.0, values)
        return slacks

    def report(self, check, status, blocks, plan, value, trace, result) -> tuple[float, np.ndarray]:
        # The penalty objective is no plan's eq. 22; the value is.
        return check.cost_and_trace(blocks, plan)


#: The objectives by name.
OBJECTIVES = {objective.name: objective for objective in (Inspection, MinThrustBound, Recovery)}
