"""Periodic information-aware MPC controller (eqs. 22-33) as a Drake system."""

from __future__ import annotations

import enum

import numpy as np
from pydrake.systems.framework import BasicVector, LeafSystem

from drake_inspect.covariance_estimator import EstimatorParams
from drake_inspect.hcw_plant import HcwPlantParams
from drake_inspect.kalman import vector_to_blocks
from drake_inspect.measurement_model import MeasurementModel, SensorParams
from drake_inspect.mpc_program import STATE_GROUPS, InspectionMpcProgram, MpcParams, MpcPlan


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


class InspectionMpcController(LeafSystem):
    """Solves the paper's finite-horizon problem every dt and holds the first thrust.

    .. pydrake_system::

        name: InspectionMpcController
        input_ports:
        - state
        - covariance
        output_ports:
        - thrust
        - value
        - solver_status
        - solve_time
        - iterations
        - planned_states
        - planned_thrust
        - planned_covariance_trace
        - plan_source

    At each t_i = i dt it solves

        min  sum_{k<N} [beta_k^T R beta_k + S tr Gamma_k] + S tr Gamma_N
        s.t. alpha_0 = x(t_i), alpha_{k+1} = A_d alpha_k + B_d beta_k,
             |r_k| >= r_min (k = 0..N), |r_N| <= r_max, |beta_k|_inf <= u_max,
             Gamma_0 = P(t_i), Gamma_{k+1} = F(Gamma_k, V(alpha_{k+1})),
             tr Gamma_N <= Gamma_f

    with the program of :class:`~drake_inspect.mpc_program.InspectionMpcProgram`
    (built once), and applies beta_0, saturated at +-u_max, until t_{i+1}.
    All outputs come from the discrete state, so they change only at t_i and
    the controller has no direct feedthrough.

    The warm start lives in the Context (the planned_states/planned_thrust
    state and a validity flag): the first solve starts from the zero-thrust
    propagation, later ones from the previous plan shifted by one step with
    zero thrust appended.  One diagram can therefore be simulated many times.

    Safety policy (every step; a failed or infeasible solve is a normal event):

    1. Candidates: the new solve's plan, and the fallback, the plan followed at
       t_{i-1} shifted by one step (zero thrust appended) and re-propagated
       from x(t_i).  Each counts only if it passes the independent
       :class:`~drake_inspect.mpc_program.ConstraintCheck` from the CURRENT
       state and P(t_i): every constraint group within tolerance, including
       the between-sample and passive-safety rows when they are on, but not the
       measured state's own keep-out (k = 0, which no plan changes; it still
       counts in solver_status).  A fallback that passed at t_{i-1} but no
       longer does is not followed.
    2. Of the candidates that pass, the cheaper by eq. 22 is followed (the
       solve's J*, or eq. 22 re-evaluated by ConstraintCheck.cost where it did
       not converge, against ConstraintCheck.cost of the fallback); a tie goes
       to the new solve.  ``plan_source`` says "solved" or "fallback".
    3. If neither passes: the recovery program (``objective="recovery"`` of
       InspectionMpcProgram, built once beside the main one), which always has
       a solution where the next N samples can stay outside r_min: the
       dynamics, the thrust bound and the keep-out rows at the samples stay
       hard; terminal distance, terminal covariance and the between-sample and
       passive-safety rows are soft with exact L1 penalties, and the zero-thrust
       coast from alpha_N over one orbit is softly kept inside r_max and outside
       r_min, so from outside the feasible region it steers back toward it
       without an N dt horizon's myopia (from 20 km at rest it kills HCW's
       secular drift, then closes in).  Warm-started from the fallback.  If its
       plan passes its hard rows: "recovery".
    4. Last resort, if even recovery's plan breaks its hard rows (a solver
       failure, or a state from which r_min cannot be kept at the next
       samples, e.g. closing fast from inside a few metres): every candidate's
       thrust (the new solve's, the fallback's, recovery's, and an escape plan
       that thrusts radially away from the target at u_max on the largest
       axis) is clipped to +-u_max, re-propagated from x(t_i), and the one whose
       samples k = 1..N come least inside r_min is followed (ties in that
       order): "last_resort".  Nothing is left unfollowed and nothing is
       applied unchecked; sims/inspection_diagram.py exits with code 3 when a
       run spends too many steps in recovery or the agent is inside r_min at a
       sample.

    ``solver_status`` always reports the main solve (fmincon numbering,
    checked independently), whatever plan is followed.

    Outputs: ``thrust`` (3, N); ``value`` eq. 22 of the plan followed (includes
    S tr Gamma_0: J* where the solve converged and was followed, else
    ConstraintCheck.cost of the plan followed); ``solver_status`` (NaN before
    the first solve); ``solve_time`` (s) and ``iterations`` of the main solve
    (a recovery solve, where one runs, comes on top); ``planned_states`` ((N+1)*6, km and
    km/s, row k = alpha_k), ``planned_thrust`` (N*3, N) and
    ``planned_covariance_trace`` (N+1, km^2) of the plan followed;
    ``plan_source`` (:class:`PlanSource` number; NaN before the first solve).

    Args:
        plant: orbit and agent mass (km^3/s^2, km, kg).
        sensor: the measurement model the controller predicts with (noise,
            gates, target), or sensor parameters of one on the default target;
            the main and the recovery program share it.
        estimator: process noise w (km^2) the controller predicts with.
        params: horizon, weights (R per kN^2, S per km^2), bounds (km, N,
            km^2) and solver.
        time_step_s: dt, s.
        num_points: a, the points whose 3x3 covariance blocks arrive on the
            covariance port (9a entries).
        num_covariance_channels: distinct eigenvalues of P the program tracks.
    """

    def __init__(
        self,
        plant: HcwPlantParams | None = None,
        sensor: MeasurementModel | SensorParams | None = None,
        estimator: EstimatorParams | None = None,
        params: MpcParams | None = None,
        time_step_s: float = 60.0,
        num_points: int = 8,
        num_covariance_channels: int = 1,
    ):
        super().__init__()
        estimator = estimator if estimator is not None else EstimatorParams()
        program_args = (
            plant if plant is not None else HcwPlantParams(),
            MeasurementModel.of(sensor),
            estimator.process_noise_km2,
            params if params is not None else MpcParams(),
            time_step_s,
            num_covariance_channels,
        )
        self._program = InspectionMpcProgram(*program_args)
        # Built once too: it is solved only at steps where no candidate passes.
        self._recovery = InspectionMpcProgram(*program_args, objective="recovery")
        self._period = float(time_step_s)
        N = self._program.horizon_steps
        self._max_thrust = self._program.params.max_thrust_N

        self._state_port = self.DeclareVectorInputPort(name="state", size=6)
        self._covariance_port = self.DeclareVectorInputPort(name="covariance", size=9 * num_points)

        def state(size, value=np.nan):
            return self.DeclareDiscreteState(BasicVector(np.full(size, value, dtype=float)))

        self._thrust_index = state(3, 0.0)
        self._value_index = state(1)
        self._status_index = state(1)
        self._solve_time_index = state(1)
        self._iterations_index = state(1)
        self._plan_states_index = state((N + 1) * 6)
        self._plan_thrust_index = state(N * 3)
        self._plan_trace_index = state(N + 1)
        self._plan_source_index = state(1)
        self._warm_start_valid_index = state(1, 0.0)
        self.DeclarePeriodicDiscreteUpdateEvent(self._period, 0.0, self._update)

        self._thrust_port = self.DeclareStateOutputPort("thrust", self._thrust_index)
        self._value_port = self.DeclareStateOutputPort("value", self._value_index)
        self._status_port = self.DeclareStateOutputPort("solver_status", self._status_index)
        self._solve_time_port = self.DeclareStateOutputPort("solve_time", self._solve_time_index)
        self._iterations_port = self.DeclareStateOutputPort("iterations", self._iterations_index)
        self._plan_states_port = self.DeclareStateOutputPort("planned_states", self._plan_states_index)
        self._plan_thrust_port = self.DeclareStateOutputPort("planned_thrust", self._plan_thrust_index)
        self._plan_trace_port = self.DeclareStateOutputPort("planned_covariance_trace", self._plan_trace_index)
        self._plan_source_port = self.DeclareStateOutputPort("plan_source", self._plan_source_index)

    @property
    def program(self) -> InspectionMpcProgram:
        return self._program

    @property
    def recovery_program(self) -> InspectionMpcProgram:
        """The always-solvable program of the safety policy's step 3."""
        return self._recovery

    def get_state_input_port(self):
        return self._state_port

    def get_covariance_input_port(self):
        return self._covariance_port

    def get_thrust_output_port(self):
        return self._thrust_port

    def get_value_output_port(self):
        return self._value_port

    def get_solver_status_output_port(self):
        return self._status_port

    def get_solve_time_output_port(self):
        return self._solve_time_port

    def get_iterations_output_port(self):
        return self._iterations_port

    def get_planned_states_output_port(self):
        return self._plan_states_port

    def get_planned_thrust_output_port(self):
        return self._plan_thrust_port

    def get_planned_covariance_trace_output_port(self):
        return self._plan_trace_port

    def get_plan_source_output_port(self):
        return self._plan_source_port

    def _update(self, context, discrete_state):
        state = self._state_port.Eval(context)
        blocks = vector_to_blocks(self._covariance_port.Eval(context))
        program, check = self._program, self._program.check
        time = context.get_time()
        fallback = None
        if context.get_discrete_state(self._warm_start_valid_index).GetAtIndex(0) > 0:
            previous = MpcPlan(
                states=context.get_discrete_state(self._plan_states_index).get_value().reshape(-1, 6),
                thrust_N=context.get_discrete_state(self._plan_thrust_index).get_value().reshape(-1, 3),
                start_time_s=time - self._period,
            )
            fallback = program.shifted_plan(previous, state)
        solution = program.solve(state, blocks, fallback, time)
        source, plan, value, trace = None, None, None, None
        if solution.plan_passes:
            source, plan, value, trace = PlanSource.SOLVED, solution.plan, solution.value, solution.covariance_trace_km2
        if fallback is not None:
            # Its cost first: where the solve passed and is no dearer, the fallback's check can be skipped.
            cost, fallback_trace = check.cost_and_trace(blocks, fallback)
            if source is None or cost < value:
                violations = check.violations(state, blocks, fallback, fallback_trace)
                if all(check.holds(violations, STATE_GROUPS).values()):
                    source, plan, value, trace = PlanSource.FALLBACK, fallback, cost, fallback_trace
        if source is None:
            recovery = self._recovery.solve(state, blocks, fallback, time)
            if all(recovery.holds.values()):
                # Recovery reports eq. 22 re-evaluated at its plan (its own objective is the penalty's).
                source, plan, value, trace = (
                    PlanSource.RECOVERY,
                    recovery.plan,
                    recovery.value,
                    recovery.covariance_trace_km2,
                )
            else:
                source = PlanSource.LAST_RESORT
                candidates = [recovery.plan, solution.plan] + ([fallback] if fallback is not None else [])
                plan = self._least_keep_out_violation(state, candidates + [self._escape_plan(state, time)], time)
                value, trace = check.cost_and_trace(blocks, plan)

        def put(index, values):
            discrete_state.get_mutable_vector(index).SetFromVector(values.reshape(-1))

        def put_scalar(index, value):
            discrete_state.get_mutable_vector(index).SetAtIndex(0, float(value))

        put(self._thrust_index, np.clip(plan.thrust_N[0], -self._max_thrust, self._max_thrust))
        put_scalar(self._value_index, value)
        put_scalar(self._status_index, int(solution.status))
        put_scalar(self._solve_time_index, solution.solve_time_s)
        put_scalar(self._iterations_index, solution.iterations)
        put(self._plan_states_index, plan.states)
        put(self._plan_thrust_index, plan.thrust_N)
        put(self._plan_trace_index, trace)
        put_scalar(self._plan_source_index, int(source))
        # The plan followed, whatever its source, is the next step's warm start and fallback candidate.
        put_scalar(self._warm_start_valid_index, 1.0)

    def _escape_plan(self, state: np.ndarray, time_s: float) -> MpcPlan:
        """Thrust radially away from the target, u_max on the largest axis, over the whole horizon."""
        distance = np.linalg.norm(state[:3])
        direction = state[:3] / distance if distance > 0 else np.array([1.0, 0.0, 0.0])
        thrust = np.tile(self._max_thrust * direction / np.abs(direction).max(), (self._program.horizon_steps, 1))
        return self._program.plan_from_thrust(state, thrust, time_s)

    def _least_keep_out_violation(self, state: np.ndarray, candidates: list[MpcPlan], time_s: float) -> MpcPlan:
        """The candidate whose thrust, clipped and re-propagated from ``state``, comes least inside r_min at k >= 1."""
        r_min = self._program.params.min_distance_km
        best, best_violation = None, np.inf
        for candidate in candidates:
            thrust = np.clip(np.nan_to_num(candidate.thrust_N), -self._max_thrust, self._max_thrust)
            plan = self._program.plan_from_thrust(state, thrust, time_s)
            violation = max(0.0, r_min - float(np.linalg.norm(plan.states[1:, :3], axis=1).min()))
            if violation < best_violation:
                best, best_violation = plan, violation
        return best
