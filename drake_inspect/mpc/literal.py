"""The paper's MPC problem (eqs. 22-33) transcribed literally: the reference formulation.

This is the problem exactly as the paper writes it, kept to check and to time
the project's formulation (:class:`drake_inspect.mpc.program.InspectionMpcProgram`)
against.  Common to both storages:

* decision variables alpha_k (km, km/s) and beta_k (N), unscaled;
* cost eq. 22 unscaled: sum_{k<N} beta_k^T R beta_k + S sum_{k<=N} tr(Gamma_k),
  R = r I_3 per N^2 (``control_weight_per_kN2`` * 1e-6), k = 0 included (a constant);
* |H alpha_k| >= r_min, k = 0..N, and |H alpha_N| <= r_max as Euclidean norms
  (eqs. 25, 26), the infinity-norm thrust bound as per-axis bounds (eq. 27);
* the terminal bound sum tr(Gamma_N) <= Gamma_f (eq. 33), or, where
  ``mpc.terminal_covariance_bound`` is "soft", <= Gamma_f (1 + sigma) with
  sigma >= 0 and S Gamma_f rho_s sigma added to J;
* the program rebuilt at every call and no warm start: every solve starts
  from the paper's first-horizon guess, the current state propagated with
  zero thrust and the covariance propagated along it.

The covariance, by the model:

* channels exact (isotropic noise, no gate, fixed target): the paper's
  diagonal storage vector gamma_k (km^2, the 3a diagonal entries of Gamma_k;
  24 for the cube's corners) and the Kalman filter per diagonal entry with
  the Joseph update (eqs. 18, 19, 21): gamma^- = gamma + w,
  K = gamma^- / (gamma^- + psi), gamma^+ = (1 - K)^2 gamma^- + K^2 psi,
  psi = zeta |r_{k+1}|^2 + eps, each row a symbolic expression;
* every other model: every point's block Gamma_{k,j} as its 6 upper entries
  (km^2, unscaled) and eq. 32 per stage as the equality rows
  Gamma_{k+1,j} = F(Gamma_{k,j}, r_{k+1}) with the model's smooth gates
  (:class:`FullBlockRows`: one row per stage,
  evaluated in numpy with its analytic Jacobian; the noise and the gates
  are the model's own methods).  Not literal here: the paper states eq. 32
  with C = I and V = v I only; the smooth update (``mpc.visibility_update``,
  "weighted" P+ = P- - gamma P- (gamma P- + V)^-1 P- or "expected"
  P+ = P- - gamma P- (P- + V)^-1 P-) is issue 9's prediction, and the
  sun and target pose at t_i + k dt need t_i (``time_s``).  The guess's
  blocks are :func:`~drake_inspect.mpc.reference.propagate_blocks` along the
  zero-thrust states, and its sigma the slack they need.

It is correct but slow (symbolic constraints or Python rows, a fresh program
per call) and badly scaled (the covariance spans 1 to 1e-8 km^2), which is
what the project's formulation fixes.  With IPOPT it gets one solver option
beyond Table 1's, obj_scaling_factor = 1 / (S Gamma_f), the unit the project
divides its cost by: the program itself stays literal.  Its plans are judged
by the same :class:`~drake_inspect.mpc.check.ConstraintCheck` as the
project's (eqs. 23-33 only: no between-sample or passive-safety rows).
"""

from __future__ import annotations

import os
import tempfile
import time
from typing import TYPE_CHECKING

import numpy as np
import pydrake.symbolic as sym
from pydrake.solvers import MathematicalProgram

from drake_inspect.dynamics.hcw import discretize_hcw
from drake_inspect.estimation.kalman import covariance_step, predict, smooth_update_derivatives, smooth_update_gain
from drake_inspect.mpc.check import ConstraintCheck
from drake_inspect.mpc.horizon import SmoothPrediction, with_analytic_jacobian
from drake_inspect.mpc.params import N2_PER_KN2, MpcParams, cost_scale, terminal_slack
from drake_inspect.mpc.reference import propagate_blocks
from drake_inspect.mpc.solution import MpcPlan, MpcSolution
from drake_inspect.mpc.solvers import backend, resolve_solver
from drake_inspect.mpc.solvers.base import ProgramHints, SolverPrintFile, map_solution_result
from drake_inspect.sensing.model import MeasurementModel
from drake_inspect.validation import require_finite, require_non_negative

if TYPE_CHECKING:  # the scenario sits above the programs; this module only reads its fields
    from drake_inspect.scenario import Scenario

#: Upper-triangle entries (row, column) of a 3x3 block, the order its six variables take.
UPPER = ((0, 0), (0, 1), (0, 2), (1, 1), (1, 2), (2, 2))
_ROWS = np.array([i for i, _ in UPPER])
_COLUMNS = np.array([j for _, j in UPPER])
#: Positions of the diagonal entries (0,0), (1,1), (2,2) in :data:`UPPER`.
DIAGONAL = np.array([0, 3, 5])
#: The symmetric basis E_e: a block's change for a unit change of its entry e.
_BASIS = np.zeros((6, 3, 3))
for _e, (_i, _j) in enumerate(UPPER):
    _BASIS[_e, _i, _j] = _BASIS[_e, _j, _i] = 1.0


def to_upper(blocks: np.ndarray) -> np.ndarray:
    """(..., 3, 3) -> (..., 6), the entries of :data:`UPPER`."""
    return blocks[..., _ROWS, _COLUMNS]


def from_upper(entries: np.ndarray) -> np.ndarray:
    """(..., 6) -> (..., 3, 3) symmetric."""
    return np.einsum("...e,eab->...ab", entries, _BASIS)


class FullBlockRows(SmoothPrediction):
    """Every point's block as decision variables and eq. 32 as one equality row per stage: the literal's covariance.

    The variables are the blocks' upper triangles in km^2, unscaled, as the
    literal transcription states them; the stage map (module docstring):
    "weighted": dP+ = G^T dP- G - d gamma X^T V X + gamma X^T dV X, X = (gamma P- + V)^-1 P-,
    G = I - gamma X; "expected": dP+ = (1 - gamma) dP- + gamma G^T dP- G - d gamma P- X + gamma X^T dV X,
    X = (P- + V)^-1 P-, G = I - X; its Jacobian analytic.

    Args: those of :class:`~drake_inspect.mpc.horizon.SmoothPrediction`.
    """

    def _jacobian_entries(self) -> None:
        # Jacobian positions of d residual_{j,e} / d z_k[j, e'] (a, 6, 6) and of d / d z_{k+1}[j, e] (a, 6).
        a = self._a = self.model.num_points
        point, out, into = np.meshgrid(np.arange(a), np.arange(6), np.arange(6), indexing="ij")
        self._current_entries = ((6 * point + out).reshape(-1), (3 + 6 * point + into).reshape(-1))
        entries = np.arange(6 * a)
        self._following_entries = (entries, 3 + 6 * a + entries)

    def add(self, prog: MathematicalProgram, positions: np.ndarray) -> np.ndarray:
        """Adds the block variables z (N+1, a, 6) km^2 and the N stage rows on ``positions`` (N+1, 3 km variables).

        :meth:`place` then sets the stages' times before the rows are evaluated.
        """
        self._jacobian_entries()
        N, a = self._N, self._a
        z = prog.NewContinuousVariables((N + 1) * a * 6, "P").reshape(N + 1, a, 6)
        self.variables = z
        self._prior = prog.AddBoundingBoxConstraint(np.zeros(6 * a), np.zeros(6 * a), z[0].reshape(-1))
        for k in range(N):
            prog.AddConstraint(
                self._stage(k),
                np.zeros(6 * a),
                np.zeros(6 * a),
                np.concatenate([positions[k + 1], z[k].reshape(-1), z[k + 1].reshape(-1)]),
                description=f"covariance_{k}",
            )
        return z

    def place(self, start_time_s: float) -> None:
        """The target's pose and the sun of every stage, at t_i + k dt, t_i = ``start_time_s`` (s)."""
        self._geometry = [self.model.geometry(start_time_s + k * self._dt) for k in range(self._N + 1)]

    def fix_prior(self, blocks: np.ndarray) -> None:
        """Gamma_0 = P(t_i), (a, 3, 3) km^2."""
        first = to_upper(np.asarray(blocks, dtype=float).reshape(-1, 3, 3)).reshape(-1)
        self._prior.evaluator().set_bounds(first, first)

    def _stage(self, k: int):
        return with_analytic_jacobian(lambda x, with_jacobian: self.stage_residual(k, x, with_jacobian))

    def stage_residual(self, k: int, x: np.ndarray, with_jacobian: bool) -> tuple[np.ndarray, np.ndarray | None]:
        """z_{k+1} - F(z_k, r_{k+1}) for x = [r_{k+1}, z_k, z_{k+1}], and its Jacobian (6a, 3 + 12a)."""
        a = self._a
        r = x[:3]
        current = x[3 : 3 + 6 * a].reshape(a, 6)
        following = x[3 + 6 * a :].reshape(a, 6)
        geometry = self._geometry[k + 1]
        prior = predict(from_upper(current), self._w, self._rotation)
        noise = self.model.noise_covariance(r, geometry.points)
        weight, weight_gradient = self.model.visibility_weight_gradient(r, geometry, self._smoothing)
        posterior, gain = smooth_update_gain(prior, noise, weight, self._update)
        residual = (following - to_upper(posterior)).reshape(-1)
        if not with_jacobian:
            return residual, None
        noise_gradient = self.model.noise_covariance_gradient(r, geometry.points)
        derivatives = smooth_update_derivatives(
            prior, gain, noise, noise_gradient, weight, weight_gradient, self._update
        )
        # d F / d z_k[e] = share T E_e T^T + (1 - share) A E_e A^T, T = congruence A, A = A_theta.
        rotation = np.eye(3) if self._rotation is None else self._rotation
        T = derivatives.congruence @ rotation
        share = derivatives.share[:, None, None, None]
        by_entry = share * np.einsum("jab,ebc,jdc->jead", T, _BASIS, T)
        if self._update == "expected":
            by_entry = by_entry + (1.0 - share) * np.einsum("ab,ebc,dc->ead", rotation, _BASIS, rotation)[None]
        by_position = derivatives.by_position
        by_entry = by_entry[:, :, _ROWS, _COLUMNS]  # (a, e_in, e_out)
        by_position = by_position[:, _ROWS, _COLUMNS, :]  # (a, e_out, i)
        jacobian = np.zeros((6 * a, 3 + 12 * a))
        jacobian[:, :3] = -by_position.reshape(6 * a, 3)
        rows, columns = self._current_entries
        jacobian[rows, columns] = -by_entry.swapaxes(1, 2).reshape(-1)
        rows, columns = self._following_entries
        jacobian[rows, columns] = 1.0
        return residual, jacobian


#: Off-diagonal covariance entries, relative to the largest diagonal one, that the diagonal storage still accepts.
_OFF_DIAGONAL_TOLERANCE = 1e-9


def diagonal_storage_vector(covariance_blocks: np.ndarray) -> np.ndarray:
    """The paper's gamma: the diagonal entries of each 3x3 block, point by point (3a,), km^2.

    Raises ValueError if a block is not diagonal: the paper's storage vector
    (the equation after eq. 33) assumes the filter keeps it so.
    """
    blocks = np.asarray(covariance_blocks, dtype=float).reshape(-1, 3, 3)
    diagonal = np.diagonal(blocks, axis1=1, axis2=2)
    off_diagonal = blocks - diagonal[:, :, None] * np.eye(3)
    if not np.all(np.isfinite(blocks)) or np.abs(off_diagonal).max() > _OFF_DIAGONAL_TOLERANCE * np.abs(diagonal).max():
        raise ValueError("the literal transcription stores only diagonal covariance blocks")
    return diagonal.reshape(-1).copy()


def _add_motion(
    prog: MathematicalProgram, state: np.ndarray, A: np.ndarray, B: np.ndarray, params: MpcParams
) -> tuple[np.ndarray, np.ndarray]:
    """alpha_k (N+1, 6) km, km/s and beta_k (N, 3) N with eqs. 23-27."""
    N = params.horizon_steps
    alpha = prog.NewContinuousVariables(N + 1, 6, "alpha")
    beta = prog.NewContinuousVariables(N, 3, "beta")
    prog.AddBoundingBoxConstraint(state, state, alpha[0])  # eq. 23
    for k in range(N):  # eq. 24
        prog.AddLinearEqualityConstraint(alpha[k + 1] - (A @ alpha[k] + B @ beta[k]), np.zeros(6))
    for k in range(N + 1):  # eq. 25
        r = alpha[k, :3]
        prog.AddConstraint(sym.sqrt(r @ r), params.min_distance_km, np.inf)
    r_N = alpha[N, :3]
    prog.AddConstraint(sym.sqrt(r_N @ r_N), 0.0, params.max_terminal_distance_km)  # eq. 26
    prog.AddBoundingBoxConstraint(-params.max_thrust_N, params.max_thrust_N, beta.reshape(-1))  # eq. 27
    return alpha, beta


def _add_terminal_and_cost(
    prog: MathematicalProgram, beta: np.ndarray, diagonals: np.ndarray, params: MpcParams
) -> np.ndarray | None:
    """Eq. 33 and eq. 22 on beta_k and the covariance's diagonal entries (N+1, q) km^2; the soft bound's sigma or None.

    Soft (``mpc.terminal_covariance_bound``): tr(Gamma_N) <= Gamma_f (1 + sigma), sigma >= 0,
    and S Gamma_f rho_s sigma in J.
    """
    S, bound = params.covariance_weight_per_km2, params.terminal_covariance_trace_km2
    terminal, sigma = diagonals[-1], None
    if params.soft_terminal:
        sigma = prog.NewContinuousVariables(1, "sigma")
        prog.AddBoundingBoxConstraint(0.0, np.inf, sigma)
        row = np.append(np.ones(terminal.size), -bound)[None]
        prog.AddLinearConstraint(row, [-np.inf], [bound], np.append(terminal, sigma))
    else:
        prog.AddLinearConstraint(np.ones((1, terminal.size)), [-np.inf], [bound], terminal)  # eq. 33
    R = params.control_weight_per_kN2 * N2_PER_KN2
    for k in range(params.horizon_steps):  # eq. 22
        prog.AddQuadraticCost(2.0 * R * np.eye(3), np.zeros(3), beta[k], is_convex=True)
    prog.AddLinearCost(np.full(diagonals.size, S), 0.0, diagonals.reshape(-1))
    if sigma is not None:
        prog.AddLinearCost(np.array([S * bound * params.terminal_slack_weight]), 0.0, sigma)
    return sigma


def _add_diagonal_covariance(
    prog: MathematicalProgram,
    alpha: np.ndarray,
    gamma_0: np.ndarray,
    model: MeasurementModel,
    w: float,
    params: MpcParams,
) -> np.ndarray:
    """The paper's storage vector gamma_k (N+1, 3a) km^2 and eq. 32 per diagonal entry (Joseph form)."""
    N, q = params.horizon_steps, gamma_0.size
    gamma = prog.NewContinuousVariables(N + 1, q, "gamma")
    prog.AddBoundingBoxConstraint(gamma_0, gamma_0, gamma[0])  # Gamma_0 = P(t_i)
    for k in range(N):  # Psi_{k+1} and Gamma_{k+1} = F(Gamma_k, Psi_{k+1}) (eq. 32), one row per diagonal entry
        r = alpha[k + 1, :3]
        psi = model.isotropic_variance(r)
        prior = gamma[k] + w
        gain = prior / (prior + psi)
        posterior = (1.0 - gain) ** 2 * prior + gain**2 * psi
        for j in range(q):
            prog.AddConstraint(gamma[k + 1, j] - posterior[j], 0.0, 0.0)
    return gamma


def solve_literal_transcription(
    state: np.ndarray,
    covariance_blocks: np.ndarray,
    scenario: Scenario,
    params: MpcParams | None = None,
    model: MeasurementModel | None = None,
    time_s: float = 0.0,
) -> MpcSolution:
    """Builds eqs. 22-33 literally for ``state`` (km, km/s) and P(t_i) (a, 3, 3 blocks, km^2), and solves it.

    The plant, sensor, process noise and dt come from ``scenario``; ``params``
    (the scenario's ``mpc`` if None) sets the horizon, bounds, solver and its
    Table 1 options exactly as for the project's program; ``model`` (the
    scenario's if None) the measurement model; ``time_s`` is t_i (s), which
    places the sun and the target's pose along the horizon (full blocks only).
    The diagonal storage vector where the model's channels are exact, every
    point's full block elsewhere (module docstring).  ``solve_time_s`` is the
    solver call alone; building the program (every call) is not included.
    """
    params = scenario.mpc if params is None else params
    plant, time_step_s = scenario.plant, scenario.time_step_s
    model = MeasurementModel.from_scenario(scenario) if model is None else model
    process_noise_km2 = scenario.estimator.process_noise_km2
    state = np.asarray(state, dtype=float).reshape(6)
    if not np.all(np.isfinite(state)):
        raise ValueError(f"state must be finite, got {state}")
    require_finite("time_s", time_s)
    require_non_negative("process_noise_km2", process_noise_km2)
    params.validate()
    # The measured state is judged against the true r_min, the plan against r_min + delta_r (ConstraintCheck).
    state_min_distance_km = params.min_distance_km
    params = params.planning()
    solver_name = resolve_solver(params.solver)
    blocks = np.asarray(covariance_blocks, dtype=float).reshape(-1, 3, 3)
    full_blocks = not model.channels_exact
    # The diagonal storage serves any number of points (eq. 16 does not depend on where they are).
    if full_blocks and len(blocks) != model.num_points:
        raise ValueError(f"covariance has {len(blocks)} blocks, the model {model.num_points} points")
    A, B = discretize_hcw(plant, time_step_s)
    N, w = params.horizon_steps, float(process_noise_km2)
    guess_states = [state]
    for _ in range(N):
        guess_states.append(A @ guess_states[-1])
    guess_states = np.array(guess_states)

    prog = MathematicalProgram()
    # Solvers can leave floating-point exception flags raised, which numpy then
    # reports on the next object-array (symbolic) arithmetic; the build has no floats to check.
    with np.errstate(all="ignore"):
        alpha, beta = _add_motion(prog, state, A, B, params)
        if full_blocks:
            rows = FullBlockRows(model, w, N, time_step_s, params.smoothing, params.visibility_update)
            covariance = rows.add(prog, alpha[:, :3])  # (N+1, a, 6): the upper triangles, km^2
            rows.place(time_s)
            rows.fix_prior(blocks)
            diagonals = covariance[:, :, DIAGONAL].reshape(N + 1, -1)
            guess_covariance = to_upper(
                propagate_blocks(
                    model,
                    blocks,
                    guess_states[1:, :3],
                    time_s,
                    time_step_s,
                    w,
                    params.smoothing,
                    params.visibility_update,
                )
            )
        else:
            gamma_0 = diagonal_storage_vector(blocks)
            covariance = diagonals = _add_diagonal_covariance(prog, alpha, gamma_0, model, w, params)
            guess_gamma, guess_blocks = [gamma_0], blocks
            for r in guess_states[1:, :3]:
                guess_blocks = covariance_step(guess_blocks, w, float(model.isotropic_variance(r)))
                guess_gamma.append(diagonal_storage_vector(guess_blocks))
            guess_covariance = np.array(guess_gamma)
        sigma = _add_terminal_and_cost(prog, beta, diagonals, params)

    guess = np.zeros(prog.num_vars())
    prog.SetDecisionVariableValueInVector(alpha, guess_states, guess)
    prog.SetDecisionVariableValueInVector(covariance.reshape(N + 1, -1), guess_covariance.reshape(N + 1, -1), guess)
    if sigma is not None:
        # The slack the guess needs, so the guess meets the soft bound.
        guess_terminal = float(guess_covariance[-1][..., DIAGONAL].sum()) if full_blocks else guess_covariance[-1].sum()
        prog.SetDecisionVariableValueInVector(sigma, [terminal_slack(guess_terminal, params)], guess)
    solver = backend(solver_name)
    with tempfile.TemporaryDirectory(prefix="drake_inspect_literal_") as workdir:
        print_file = os.path.join(workdir, "solver.out")
        # The literal problem stays unscaled; a solver that can is told the objective's unit, the factor
        # the project divides its cost by (IPOPT's obj_scaling_factor).
        hints = ProgramHints(num_variables=prog.num_vars(), objective_scale=cost_scale(params))
        options = solver.options(params, print_file, hints)
        start = time.perf_counter()
        result = solver.make().Solve(prog, guess, options)
        solve_time = time.perf_counter() - start
        iterations = SolverPrintFile(print_file, solver).read_iterations()

    plan = MpcPlan(
        states=np.array(result.GetSolution(alpha)).reshape(N + 1, 6),
        thrust_N=np.array(result.GetSolution(beta)).reshape(N, 3),
        start_time_s=float(time_s),
    )
    traces = np.array(result.GetSolution(diagonals)).reshape(N + 1, -1).sum(axis=1)
    check = ConstraintCheck(
        (A, B), model, w, params, time_step_s=time_step_s, state_min_distance_km=state_min_distance_km
    )
    solution_result = result.get_solution_result()
    violations, holds, status = check.assess(state, blocks, plan, map_solution_result(solution_result))
    value, trace = check.reported(status, blocks, plan, float(result.get_optimal_cost()), traces)
    return MpcSolution(
        plan=plan,
        covariance_trace_km2=trace,
        value=float(value),
        status=status,
        solver=solver_name,
        solve_time_s=solve_time,
        iterations=iterations,
        solution_result=solution_result.name,
        violations=violations,
        holds=holds,
    )
