"""Periodic information-aware MPC controller (eqs. 22-33) as a Drake system."""

from __future__ import annotations

import numpy as np
from pydrake.systems.framework import BasicVector, LeafSystem

from drake_inspect.covariance_estimator import EstimatorParams
from drake_inspect.hcw_plant import HcwPlantParams
from drake_inspect.kalman import vector_to_blocks
from drake_inspect.mpc_program import InspectionMpcProgram, MpcParams, MpcPlan
from drake_inspect.target_sensor import SensorParams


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

    Where a solve returns a plan that breaks a constraint (checked
    independently of the solver), the controller follows the previous
    feasible plan, shifted, instead; ``solver_status`` still reports the
    failure, and the planned_* outputs show the plan being followed.

    Outputs: ``thrust`` (3, N); ``value`` J* (eq. 22, includes S tr Gamma_0;
    where the solve did not converge, eq. 22 re-evaluated at the plan followed);
    ``solver_status`` (fmincon numbering, see SolverStatus; NaN before the
    first solve); ``solve_time`` (s); ``iterations``; ``planned_states``
    ((N+1)*6, km and km/s, row k = alpha_k); ``planned_thrust`` (N*3, N);
    ``planned_covariance_trace`` (N+1, km^2).

    Args:
        plant: orbit and agent mass (km^3/s^2, km, kg).
        sensor: noise model the controller predicts with (zeta, eps in km^2).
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
        sensor: SensorParams | None = None,
        estimator: EstimatorParams | None = None,
        params: MpcParams | None = None,
        time_step_s: float = 60.0,
        num_points: int = 8,
        num_covariance_channels: int = 1,
    ):
        super().__init__()
        estimator = estimator if estimator is not None else EstimatorParams()
        self._program = InspectionMpcProgram(
            plant if plant is not None else HcwPlantParams(),
            sensor if sensor is not None else SensorParams(),
            estimator.process_noise_km2,
            params if params is not None else MpcParams(),
            time_step_s,
            num_covariance_channels,
        )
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

    @property
    def program(self) -> InspectionMpcProgram:
        return self._program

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

    def _update(self, context, discrete_state):
        state = self._state_port.Eval(context)
        blocks = vector_to_blocks(self._covariance_port.Eval(context))
        guess = None
        if context.get_discrete_state(self._warm_start_valid_index).GetAtIndex(0) > 0:
            previous = MpcPlan(
                states=context.get_discrete_state(self._plan_states_index).get_value().reshape(-1, 6),
                thrust_N=context.get_discrete_state(self._plan_thrust_index).get_value().reshape(-1, 3),
            )
            guess = self._program.shifted_plan(previous, state)
        solution = self._program.solve(state, blocks, guess)
        plan, trace, value = solution.plan, solution.covariance_trace_km2, solution.value
        feasible = all(solution.holds.values())
        if not feasible and guess is not None:
            # A failed solve's plan may break constraints (enter the keep-out
            # sphere, say); the last feasible plan, shifted, keeps its first
            # N - 1 steps feasible, so follow it and say so in solver_status.
            # value then is the cost of the plan followed, not of the rejected one.
            plan = guess
            value, trace = self._program.check.cost_and_trace(blocks, guess)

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
        # A feasible plan in the state warm-starts the next solve and is the fallback.
        put_scalar(self._warm_start_valid_index, 1.0 if feasible or guess is not None else 0.0)
