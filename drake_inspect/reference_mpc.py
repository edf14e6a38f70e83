"""The paper's MPC problem (eqs. 22-33) transcribed literally: the reference formulation.

This is the problem exactly as the paper writes it, kept to check and to time
the project's formulation (:class:`drake_inspect.mpc_program.InspectionMpcProgram`)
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
  (:class:`~drake_inspect.full_block.FullBlockRows`: one row per stage,
  evaluated in numpy with its analytic Jacobian; the noise and the gates
  are the model's own methods).  Not literal here: the paper states eq. 32
  with C = I and V = v I only; the smooth update (``mpc.visibility_update``,
  "weighted" P+ = P- - gamma P- (gamma P- + V)^-1 P- or "expected"
  P+ = P- - gamma P- (P- + V)^-1 P-) is issue 9's prediction, and the
  sun and target pose at t_i + k dt need t_i (``time_s``).  The guess's
  blocks are :func:`~drake_inspect.full_block.propagate_blocks` along the
  zero-thrust states, and its sigma the slack they need.

It is correct but slow (symbolic constraints or Python rows, a fresh program
per call) and badly scaled (the covariance spans 1 to 1e-8 km^2), which is
what the project's formulation fixes.  With IPOPT it gets one solver option
beyond Table 1's, obj_scaling_factor = 1 / (S Gamma_f), the unit the project
divides its cost by: the program itself stays literal.  Its plans are judged
by the same :class:`~drake_inspect.mpc_program.ConstraintCheck` as the
project's (eqs. 23-33 only: no between-sample or passive-safety rows).
"""

import os
import tempfile
import time

import numpy as np
import pydrake.symbolic as sym
from pydrake.solvers import IpoptSolver, MathematicalProgram, SnoptSolver

from drake_inspect.full_block import DIAGONAL, FullBlockRows, propagate_blocks, to_upper
from drake_inspect.hcw_plant import discretize_hcw
from drake_inspect.kalman import covariance_step
from drake_inspect.measurement_model import MeasurementModel
from drake_inspect.mpc_program import (
    N2_PER_KN2,
    ConstraintCheck,
    MpcParams,
    MpcPlan,
    MpcSolution,
    SolverPrintFile,
    cost_scale,
    map_solution_result,
    resolve_solver,
    solver_options,
    terminal_slack,
)
from drake_inspect.scenario import Scenario
from drake_inspect.validation import require_finite, require_non_negative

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
            rows = FullBlockRows(model, w, N, time_step_s, params.visibility_smoothing, params.visibility_update)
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
                    params.visibility_smoothing,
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
    solver = SnoptSolver() if solver_name == "snopt" else IpoptSolver()
    with tempfile.TemporaryDirectory(prefix="drake_inspect_literal_") as workdir:
        print_file = os.path.join(workdir, "solver.out")
        options = solver_options(params, solver_name, print_file, prog.num_vars())
        if solver_name == "ipopt":
            # The literal problem stays unscaled; IPOPT is told the objective's
            # unit, the factor the project divides its cost by.  Without it IPOPT
            # stops with J* up to 2e-3 (relative) above the optimum.
            options.SetOption(IpoptSolver.id(), "obj_scaling_factor", cost_scale(params))
        start = time.perf_counter()
        result = solver.Solve(prog, guess, options)
        solve_time = time.perf_counter() - start
        iterations = SolverPrintFile(print_file, solver_name).read_iterations()

    plan = MpcPlan(
        states=np.array(result.GetSolution(alpha)).reshape(N + 1, 6),
        thrust_N=np.array(result.GetSolution(beta)).reshape(N, 3),
        start_time_s=float(time_s),
    )
    traces = np.array(result.GetSolution(diagonals)).reshape(N + 1, -1).sum(axis=1)
    check = ConstraintCheck((A, B), model, w, params, time_step_s=time_step_s)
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
