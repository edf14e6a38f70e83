"""Periodic information-aware MPC controller (eqs. 22-33) as a Drake system: a thin adapter around the programs."""

from __future__ import annotations

import numpy as np
from pydrake.systems.framework import BasicVector, LeafSystem

from drake_inspect.estimation.kalman import vector_to_blocks
from drake_inspect.mpc.certificate import StepTerms, certify, step_terms
from drake_inspect.mpc.channels import channels_needed
from drake_inspect.mpc.program import InspectionMpcProgram
from drake_inspect.mpc.safety import choose_plan
from drake_inspect.mpc.solution import MpcPlan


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
        - certificate

    At each t_i = i dt it solves

        min  sum_{k<N} [beta_k^T R beta_k + S tr Gamma_k] + S tr Gamma_N
        s.t. alpha_0 = x(t_i), alpha_{k+1} = A_d alpha_k + B_d beta_k,
             |r_k| >= r_min (k = 0..N), |r_N| <= r_max, |beta_k|_inf <= u_max,
             Gamma_0 = P(t_i), Gamma_{k+1} = F(Gamma_k, V(alpha_{k+1})),
             tr Gamma_N <= Gamma_f

    with ``program`` (:class:`~drake_inspect.mpc.program.InspectionMpcProgram`, built once), follows the
    plan the safety policy chooses (:func:`~drake_inspect.mpc.safety.choose_plan`: the solve, the
    fallback, ``recovery``'s plan or a last resort) and applies its beta_0, saturated at +-u_max, until
    t_{i+1}.  All outputs come from the discrete state, so they change only at t_i and the controller has
    no direct feedthrough: a logger sampling at t_i (before that instant's updates) sees the outputs of
    the step at t_{i-1}.

    The warm start lives in the Context (the planned_states/planned_thrust
    state and a validity flag): the first solve starts from the zero-thrust
    propagation, later ones from the previous plan shifted by one step with
    zero thrust appended, which is also the fallback.  One diagram can therefore be simulated many times.

    ``solver_status`` always reports the main solve (fmincon numbering,
    checked independently), whatever plan is followed.

    Outputs: ``thrust`` (3, N, the command: beta_0 of the plan followed); ``value`` eq. 22 of the plan
    followed (includes S tr Gamma_0: J* where the solve converged and was followed, else
    ConstraintCheck.cost of the plan followed); ``solver_status`` (NaN before
    the first solve); ``solve_time`` (s) and ``iterations`` of the main solve
    (a recovery solve, where one runs, comes on top); ``planned_states`` ((N+1)*6, km and
    km/s, row k = alpha_k), ``planned_thrust`` (N*3, N) and
    ``planned_covariance_trace`` (N+1, km^2) of the plan followed;
    ``plan_source`` (:class:`~drake_inspect.mpc.safety.PlanSource` number; NaN before the first solve);
    ``certificate`` (4: shifted_feasible, value_decrease, tail_bound, certified of the step t_{i-1} -> t_i,
    :class:`~drake_inspect.mpc.certificate.Certificate`; NaN at the first step).  The certificate of t_i
    uses what the step at t_{i-1} left in the Context (J(i-1), l_{i-1} and its tail term, from P(t_{i-1}))
    and the check of its shifted plan from x(t_i) and P(t_i): both read before the update at t_i writes.

    Args:
        program: the inspection program the controller solves (its horizon, dt, bounds and model).
        recovery: the always-solvable program of the safety policy's step 3
            (``objective="recovery"``, same plant, model and parameters); built once, solved only at
            steps where no candidate passes.
    """

    def __init__(self, program: InspectionMpcProgram, recovery: InspectionMpcProgram):
        super().__init__()
        if program.objective.name != "inspection" or recovery.objective.name != "recovery":
            raise ValueError(
                "InspectionMpcController needs an 'inspection' program and a 'recovery' program, got "
                f"{program.objective.name!r} and {recovery.objective.name!r}"
            )
        if recovery.horizon_steps != program.horizon_steps or recovery.model is not program.model:
            raise ValueError("the recovery program must share the main program's horizon and measurement model")
        self._program = program
        self._recovery = recovery
        self._period = program.time_step_s
        N = program.horizon_steps
        num_points = program.model.num_points
        self._max_thrust = program.params.max_thrust_N
        self._state_matrix = program.dynamics_matrices[0]  # A_d: the certificate's coast step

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
        # J(i), l_i and the tail term of the plan followed at t_i: the next step's certificate needs them.
        self._step_terms_index = state(3)
        self._certificate_index = state(4)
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
        self._certificate_port = self.DeclareStateOutputPort("certificate", self._certificate_index)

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

    def get_certificate_output_port(self):
        return self._certificate_port

    @classmethod
    def from_scenario(cls, scenario, model=None) -> InspectionMpcController:
        """The controller of a :class:`~drake_inspect.scenario.Scenario`: both programs built from it.

        ``model`` is the measurement model (the scenario's own by default); pass the sensor's to share one.
        """
        channels = channels_needed(np.array(scenario.estimator.initial_covariance_km2)[None])
        program = InspectionMpcProgram.from_scenario(scenario, model, num_covariance_channels=channels)
        recovery = InspectionMpcProgram.from_scenario(
            scenario, program.model, num_covariance_channels=channels, objective="recovery"
        )
        return cls(program, recovery)

    def _update(self, context, discrete_state):
        state = self._state_port.Eval(context)
        blocks = vector_to_blocks(self._covariance_port.Eval(context))
        program = self._program
        time = context.get_time()
        fallback = previous_terms = None
        if context.get_discrete_state(self._warm_start_valid_index).GetAtIndex(0) > 0:
            previous_terms = StepTerms.from_vector(context.get_discrete_state(self._step_terms_index).get_value())
            previous = MpcPlan(
                states=context.get_discrete_state(self._plan_states_index).get_value().reshape(-1, 6),
                thrust_N=context.get_discrete_state(self._plan_thrust_index).get_value().reshape(-1, 3),
                start_time_s=time - self._period,
            )
            fallback = program.guesses.shifted(previous, state)
        solution = program.solve(state, blocks, fallback, time)
        choice = choose_plan(
            state,
            blocks,
            time,
            solution,
            fallback,
            program.check,
            program.guesses,
            lambda: self._recovery.solve(state, blocks, fallback, time),
        )
        source, plan, value, trace = choice.source, choice.plan, choice.value, choice.trace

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
        put(self._certificate_index, certify(previous_terms, value, choice.fallback_passes, program.params).as_vector())
        put(self._step_terms_index, step_terms(program.check, self._state_matrix, blocks, plan, value).as_vector())
        # The plan followed, whatever its source, is the next step's warm start and fallback candidate.
        put_scalar(self._warm_start_valid_index, 1.0)
