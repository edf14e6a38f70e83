"""The information-aware MPC problem (eqs. 22-33) as a Drake MathematicalProgram, built once and updated.

Each solve only moves bounds (the current state and, for the channels, the covariance channels and
their multiplicities) and the initial guess.  The program is composed of:

* the motion: alpha_k, beta_k, eqs. 23-24, velocities carried in m/s;
* an objective (:mod:`~drake_inspect.mpc.objectives`): inspection, minimum thrust or recovery;
* the keep-out rows: eq. 25 at k = 1..N, and the between-sample and passive-safety rows
  (:mod:`~drake_inspect.mpc.keep_out`);
* the terminal distance, eq. 26 (recovery: soft, with the one-orbit coast), and with
  ``mpc.terminal_set: nmt`` the set of natural motion (:mod:`~drake_inspect.mpc.terminal_set`);
* a covariance prediction (:mod:`~drake_inspect.mpc.prediction`): eigenvalue channels where they are
  exact, full blocks elsewhere;
* the cost, eq. 22, divided by S Gamma_f (O(1) at station keeping).

Conditioning: distance constraints are divided by the bound squared, the terminal covariance
constraint by Gamma_f, the cost by S Gamma_f.  None of this changes the optimum; J* is reported
unscaled and includes the constant S tr(Gamma_0).  Eq. 25 at k = 0 bounds alpha_0 = x(t_i), a fixed
variable: a constant row that stalls interior-point solvers on the sphere, so it is left to the
independent check (:class:`~drake_inspect.mpc.check.ConstraintCheck`), which sees all k = 0..N.
"""

from __future__ import annotations

import dataclasses
import os
import tempfile
import time

import numpy as np
from pydrake.solvers import MathematicalProgram, QuadraticConstraint

from drake_inspect.dynamics.hcw import HcwPlantParams, discretize_hcw
from drake_inspect.mpc.check import ConstraintCheck
from drake_inspect.mpc.guesses import PlanGuesses
from drake_inspect.mpc.keep_out import coast_position_maps, safety_rows
from drake_inspect.mpc.objectives import COAST_KEEP_OUT, OBJECTIVES
from drake_inspect.mpc.params import N2_PER_KN2, VELOCITY_UNIT_KM_S, MpcParams, cost_scale
from drake_inspect.mpc.prediction import BlockCovariance, ChannelCovariance
from drake_inspect.mpc.solution import MpcPlan, MpcSolution, better_solution
from drake_inspect.mpc.solvers import backend, resolve_solver
from drake_inspect.mpc.solvers.base import ProgramHints, SolverPrintFile, map_solution_result
from drake_inspect.mpc.terminal_covariance import covariance_reach_km
from drake_inspect.mpc.terminal_set import terminal_set
from drake_inspect.sensing.model import MeasurementModel
from drake_inspect.validation import require_choice, require_non_negative, require_positive, require_positive_int


class InspectionMpcProgram:
    """Builds the paper's MPC problem once and solves it for new data.

    Args:
        plant: orbit and agent mass (km^3/s^2, km, kg).
        model: the measurement model the program predicts with; its noise, gates and target enter only
            through the model's methods.
        process_noise_km2: w, km^2 per step (W = w I).
        params: horizon, weights, bounds, solver, safety rows and prediction.
        time_step_s: dt, s.
        num_covariance_channels: C, how many distinct eigenvalues of P(t_i) the program tracks (1 for the
            paper's P(t_0) = I_24; the channel formulation only).
        objective: a key of :data:`~drake_inspect.mpc.objectives.OBJECTIVES`: "inspection" (eq. 22),
            "min_thrust_bound" or "recovery" (see that module).

    With ``params.keep_out_between_samples`` K > 0 every objective also keeps |r| >= r_min at
    t_k + j dt/(K+1), j = 1..K, k = 0..N-1 (positions by exact ZOH sub-steps, linear in alpha_k and
    beta_k, rows quadratic like eq. 25); with ``params.passive_safety_horizon_s`` T_p > 0 the zero-thrust
    drift from alpha_k, k = 1..N, at t_k + j dt/(K+1), j = 1..ceil(T_p (K+1)/dt), too (alpha_0 is the
    measured state, which no plan can change).  See :class:`~drake_inspect.mpc.keep_out.SafetyRows`.
    """

    def __init__(
        self,
        plant: HcwPlantParams,
        model: MeasurementModel,
        process_noise_km2: float,
        params: MpcParams,
        time_step_s: float,
        num_covariance_channels: int = 1,
        objective: str = "inspection",
    ):
        require_choice("objective", objective, list(OBJECTIVES))
        self.objective = OBJECTIVES[objective]()
        plant.validate()
        if not isinstance(model, MeasurementModel):
            raise ValueError(f"model must be a MeasurementModel (MeasurementModel.from_scenario), got {model!r}")
        require_non_negative("estimator.process_noise_km2", process_noise_km2)
        params.validate()
        # With mpc.predict_shadow off the program, its guesses and its check all see no shadow.
        self.model = model if params.predict_shadow else model.blind_to_shadow()
        require_positive("time_step_s", time_step_s)
        require_positive_int("num_covariance_channels", num_covariance_channels)
        # The margin is applied here, once, so every row, guess, recovery and check of the program sees it.
        self.params = dataclasses.replace(params.planning())
        self.solver_name = resolve_solver(params.solver)
        self._w = float(process_noise_km2)
        self._time_step_s = float(time_step_s)
        self._A, self._B = discretize_hcw(plant, time_step_s)
        # The eigenvalue channels where they are exact; full 3x3 blocks per point elsewhere.
        if self.model.channels_exact:
            self.prediction = ChannelCovariance(self.model, self._w, self.params, num_covariance_channels)
        else:
            self.prediction = BlockCovariance(self.model, self._w, self.params, time_step_s)
        self.full_blocks = self.prediction.full_blocks
        self._safety = safety_rows(plant, self.params, time_step_s)
        self._coast = coast_position_maps(plant) if self.objective.bounds_coast else None
        # mpc.terminal_set nmt: the check always sees the set; the rows are the objective's to take.
        natural_motion = terminal_set(plant, self.params, covariance_reach_km(self.model, self._w, self.params))
        self._terminal = natural_motion if self.objective.natural_motion_terminal else None
        self.check = ConstraintCheck(
            (self._A, self._B),
            self.model,
            self._w,
            self.params,
            self._safety,
            time_step_s=time_step_s,
            state_min_distance_km=params.min_distance_km,
            terminal_set=natural_motion,
        )
        self.guesses = PlanGuesses(
            (self._A, self._B),
            self.model,
            self.params,
            time_step_s,
            self.prediction.horizon if self.full_blocks else None,
        )
        self._build()
        # Positions of the variables in the program's vector, so that solve() writes guesses and reads
        # solutions by index rather than by Variable lookup.
        self._index = {
            name: np.array(self._prog.FindDecisionVariableIndices(variables.reshape(-1)))
            for name, variables in self._variables.items()
        }
        solver = backend(self.solver_name)
        self._solver = solver.make()
        self._workdir = tempfile.TemporaryDirectory(prefix="drake_inspect_")
        self._print_file = SolverPrintFile(os.path.join(self._workdir.name, "solver.out"), solver)
        hints = ProgramHints(
            num_variables=self._prog.num_vars(),
            full_blocks=self.full_blocks,
            free_thrust_bound=self.objective.free_thrust_bound,
        )
        self._options = solver.options(self.params, self._print_file.path, hints)

    def set_solver_option(self, name: str, value: float | int | str) -> None:
        """Sets one of the solver's own options (e.g. SNOPT's "Major print level") on top of the project's."""
        self._options.SetOption(self._solver.solver_id(), name, value)

    @classmethod
    def from_scenario(cls, scenario, model: MeasurementModel | None = None, **kwargs) -> InspectionMpcProgram:
        """The program of a :class:`~drake_inspect.scenario.Scenario` (its plant, model, w, mpc and dt).

        ``model`` defaults to the scenario's own; keyword arguments go to the constructor
        (``num_covariance_channels``, ``objective``).
        """
        model = MeasurementModel.from_scenario(scenario) if model is None else model
        return cls(
            scenario.plant, model, scenario.estimator.process_noise_km2, scenario.mpc, scenario.time_step_s, **kwargs
        )

    # ------------------------------------------------------------------ build
    def _build(self) -> None:
        p = self.params
        N = p.horizon_steps
        unit = self.prediction.position_unit_km
        # Program state = plant state / this, entry by entry (velocity in m/s).
        self._state_unit = np.array([unit] * 3 + [VELOCITY_UNIT_KM_S] * 3)
        D = np.diag(self._state_unit)
        A_scaled = np.linalg.solve(D, self._A @ D)
        B_scaled = np.linalg.solve(D, self._B)
        S = p.covariance_weight_per_km2
        self._cost_scale = cost_scale(p)

        prog = MathematicalProgram()
        xi = prog.NewContinuousVariables(N + 1, 6, "xi")
        u = prog.NewContinuousVariables(N, 3, "u")
        self._variables = {"xi": xi, "u": u}
        self._initial_state = prog.AddBoundingBoxConstraint(np.zeros(6), np.zeros(6), xi[0])
        self._variables.update(self.prediction.add_variables(prog))
        dynamics = np.hstack([A_scaled, B_scaled, -np.eye(6)])
        for k in range(N):
            prog.AddLinearEqualityConstraint(dynamics, np.zeros(6), np.concatenate([xi[k], u[k], xi[k + 1]]))
        self.objective.add_thrust_rows(prog, u, p)
        self._slacks = self.objective.add_slacks(prog, p, self._cost_scale)

        # Every distance row's Q is a Gram matrix (padded with zeros for a slack): positive semidefinite.
        psd = QuadraticConstraint.HessianType.kPositiveSemidefinite

        def outside(Q: np.ndarray, variables: np.ndarray, group: str) -> None:
            # 0.5 z'Qz >= 1 (hard), or 0.5 z'Qz + slack >= 1 where the objective made the group soft.
            if group in self._slacks:
                Q = np.pad(Q, ((0, 1), (0, 1)))
                b = np.zeros(len(Q))
                b[-1] = 1.0
                prog.AddQuadraticConstraint(Q, b, 1.0, np.inf, np.append(variables, self._slacks[group]), psd)
            else:
                prog.AddQuadraticConstraint(Q, np.zeros(len(Q)), 1.0, np.inf, variables, psd)

        for k in range(1, N + 1):
            outside(2.0 * np.eye(3) * unit**2 / p.min_distance_km**2, xi[k, :3], "min_distance")
        if self._safety is not None:
            # The same rows on the program's variables: [xi_k; u_k] = blockdiag(D^-1, I) [alpha_k; beta_k].
            unscale = np.diag(np.concatenate([self._state_unit, np.ones(3)]))
            for M in self._safety.between_samples:
                Q = 2.0 * (M @ unscale).T @ (M @ unscale) / p.min_distance_km**2
                for k in range(N):
                    outside(Q, np.concatenate([xi[k], u[k]]), "between_samples_distance")
            for M in self._safety.passive:
                Q = 2.0 * (M @ D).T @ (M @ D) / p.min_distance_km**2
                for k in range(1, N + 1):
                    outside(Q, xi[k], "passive_safety_distance")
        terminal = 2.0 * np.eye(3) * unit**2 / p.max_terminal_distance_km**2
        if "terminal_distance" in self._slacks:
            # |r_N|^2 / r_max^2 - slack <= 1.
            slack = self._slacks["terminal_distance"]
            prog.AddQuadraticConstraint(
                np.pad(terminal, ((0, 1), (0, 1))),
                np.array([0, 0, 0, -1.0]),
                -np.inf,
                1.0,
                np.append(xi[N, :3], slack),
                psd,
            )
        else:
            prog.AddQuadraticConstraint(terminal, np.zeros(3), -np.inf, 1.0, xi[N, :3], psd)
        if self._coast is not None:
            # The zero-thrust coast from alpha_N over one orbit: inside r_max (with the terminal distance's
            # slack) and outside r_min (its own).
            slack = self._slacks["terminal_distance"]
            for M in self._coast:
                gram = 2.0 * (M @ D).T @ (M @ D)
                prog.AddQuadraticConstraint(
                    np.pad(gram / p.max_terminal_distance_km**2, ((0, 1), (0, 1))),
                    np.append(np.zeros(6), -1.0),
                    -np.inf,
                    1.0,
                    np.append(xi[N], slack),
                    psd,
                )
                outside(gram / p.min_distance_km**2, xi[N], COAST_KEEP_OUT)
        if self._terminal is not None:
            self._terminal.add_rows(prog, xi[N], self._state_unit)
        self.prediction.add_rows(prog, xi, self._slacks.get("terminal_covariance"))

        R = p.control_weight_per_kN2 * N2_PER_KN2
        if self.objective.weighs_eq22 and R > 0:
            for k in range(N):
                prog.AddQuadraticCost(2.0 * self._cost_scale * R * np.eye(3), np.zeros(3), u[k], is_convex=True)
        if self.objective.weighs_eq22 and S > 0:
            self.prediction.add_cost(prog, xi, self._cost_scale * S)
        self._prog = prog

    # ------------------------------------------------------------- accessors
    @property
    def prog(self) -> MathematicalProgram:
        """The underlying program (for inspection; do not add to it)."""
        return self._prog

    @property
    def horizon_steps(self) -> int:
        return self.params.horizon_steps

    @property
    def num_covariance_channels(self) -> int:
        return self.prediction.num_channels

    @property
    def time_step_s(self) -> float:
        return self._time_step_s

    @property
    def dynamics_matrices(self) -> tuple[np.ndarray, np.ndarray]:
        """(A_d, B_d) of the prediction model, km, km/s, N."""
        return self._A.copy(), self._B.copy()

    # ----------------------------------------------------------------- solve
    def solve(
        self, state: np.ndarray, covariance_blocks: np.ndarray, guess: MpcPlan | None = None, time_s: float = 0.0
    ) -> MpcSolution:
        """Solves the horizon from ``state`` (km, km/s) and P(t_i) as (a, 3, 3) blocks (km^2) at t_i = ``time_s`` (s).

        The time places the sun and the target's pose along the horizon (full blocks only).  With
        ``mpc.seek_hidden_points`` a second solve may start from the seek guess
        (:meth:`~drake_inspect.mpc.guesses.PlanGuesses.seek`); the better solution is returned
        (:func:`~drake_inspect.mpc.solution.better_solution`), with both solves' time and iterations.
        """
        solution = self._solve(state, covariance_blocks, guess, time_s)
        seek = self.guesses.seek(state, covariance_blocks, solution.plan) if self.objective.seeks else None
        if seek is None:
            return solution
        other = self._solve(state, covariance_blocks, seek, time_s)
        return dataclasses.replace(
            better_solution(solution, other),
            solve_time_s=solution.solve_time_s + other.solve_time_s,
            # -1 (unknown) stays unknown.
            iterations=solution.iterations + other.iterations
            if min(solution.iterations, other.iterations) >= 0
            else -1,
        )

    def _solve(
        self, state: np.ndarray, covariance_blocks: np.ndarray, guess: MpcPlan | None, time_s: float
    ) -> MpcSolution:
        state = np.asarray(state, dtype=float).reshape(6)
        if not np.isfinite(state).all():
            raise ValueError(f"state must be finite, got {state}")
        covariance_blocks = np.asarray(covariance_blocks, dtype=float).reshape(-1, 3, 3)
        eigenvalue_count = self.prediction.start(covariance_blocks, time_s)
        if guess is None:
            guess = self.objective.default_guess(self.guesses, state, eigenvalue_count, time_s)
        scaled_state = state / self._state_unit
        self._initial_state.evaluator().set_bounds(scaled_state, scaled_state)

        index = self._index
        prog = self._prog
        initial_guess = np.zeros(prog.num_vars())
        guess_states = guess.states.copy()
        guess_states[0] = state
        initial_guess[index["xi"]] = (guess_states / self._state_unit).reshape(-1)
        initial_guess[index["u"]] = np.asarray(guess.thrust_N, dtype=float).reshape(-1)
        guess_terminal = self.prediction.guess(initial_guess, index, guess_states)
        self.objective.guess_extra(prog, initial_guess, guess, self.params)
        if self._slacks:
            self._guess_slacks(initial_guess, MpcPlan(guess_states, guess.thrust_N, time_s), guess_terminal)

        start = time.perf_counter()
        result = self._solver.Solve(prog, initial_guess, self._options)
        solve_time = time.perf_counter() - start

        solution = result.get_x_val()
        states = solution[index["xi"]].reshape(-1, 6) * self._state_unit
        thrust = solution[index["u"]].reshape(-1, 3)
        trace, initial_trace = self.prediction.traces(solution, index, states)
        value = result.get_optimal_cost() / self._cost_scale + self.params.covariance_weight_per_km2 * initial_trace
        plan = MpcPlan(states=states, thrust_N=thrust, start_time_s=float(time_s))
        solution_result = result.get_solution_result()
        violations, holds, status = self.check.assess(
            state, covariance_blocks, plan, map_solution_result(solution_result), self.objective.ignored_groups
        )
        value, trace = self.objective.report(self.check, status, covariance_blocks, plan, value, trace, result)
        return MpcSolution(
            plan=plan,
            covariance_trace_km2=trace,
            value=float(value),
            status=status,
            solver=self.solver_name,
            solve_time_s=solve_time,
            iterations=self._print_file.read_iterations(),
            solution_result=solution_result.name,
            violations=violations,
            holds=holds,
        )

    def _guess_slacks(self, initial_guess: np.ndarray, guess: MpcPlan, guess_terminal: float) -> None:
        # Each slack starts at its group's scaled violation along the guess, so the guess is feasible.
        p = self.params
        excess = self.check.scaled_excess(guess, guess_terminal)
        if self._coast is not None:
            coast = np.einsum("jab,b->ja", self._coast, guess.states[-1])
            squared = np.einsum("ja,ja->j", coast, coast)
            excess["terminal_distance"] = max(
                excess["terminal_distance"], squared.max() / p.max_terminal_distance_km**2 - 1
            )
            excess[COAST_KEEP_OUT] = 1 - squared.min() / p.min_distance_km**2
        for name, slack in self._slacks.items():
            self._prog.SetDecisionVariableValueInVector(slack, max(0.0, excess.get(name, 0.0)), initial_guess)
