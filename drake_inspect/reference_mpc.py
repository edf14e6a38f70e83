"""The paper's MPC problem (eqs. 22-33) transcribed literally: the reference formulation.

This is the problem exactly as the paper writes it, kept to check and to time
the project's formulation (:class:`drake_inspect.mpc_program.InspectionMpcProgram`)
against:

* decision variables alpha_k (km, km/s), beta_k (N) and the paper's diagonal
  storage vector gamma_k (km^2, the 3a diagonal entries of Gamma_k; 24 for
  the cube's corners), k = 0..N, all unscaled;
* cost eq. 22 unscaled: sum_{k<N} beta_k^T R beta_k + S sum_{k<=N} 1^T gamma_k,
  R = r I_3 per N^2 (``control_weight_per_kN2`` * 1e-6);
* |H alpha_k| >= r_min and |H alpha_N| <= r_max as Euclidean norms, the
  infinity-norm thrust bound as per-axis bounds, and gamma_{k+1} from the
  Kalman filter per diagonal entry with the Joseph update (eqs. 18, 19, 21):
  gamma^- = gamma + w, K = gamma^- / (gamma^- + psi),
  gamma^+ = (1 - K)^2 gamma^- + K^2 psi, psi = zeta |r_{k+1}|^2 + eps;
* the program rebuilt at every call and no warm start: every solve starts
  from the paper's first-horizon guess, the current state propagated with
  zero thrust and the covariance propagated along it by the Kalman filter.

It is correct but slow (symbolic constraints evaluated by Drake, a fresh
program per call) and badly scaled (gamma spans 1 to 1e-8 km^2), which is
what the project's formulation fixes.  With IPOPT it gets one solver option
beyond Table 1's, obj_scaling_factor = 1 / (S Gamma_f), the unit the
project divides its cost by: the program itself stays literal.
"""

import os
import tempfile
import time

import numpy as np
import pydrake.symbolic as sym
from pydrake.solvers import IpoptSolver, MathematicalProgram, SnoptSolver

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
    require_channels_exact,
    resolve_solver,
    solver_options,
)
from drake_inspect.scenario import Scenario
from drake_inspect.validation import require_non_negative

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


def _build_program(
    state: np.ndarray,
    gamma_0: np.ndarray,
    A: np.ndarray,
    B: np.ndarray,
    model: MeasurementModel,
    w: float,
    params: MpcParams,
) -> tuple[MathematicalProgram, np.ndarray, np.ndarray, np.ndarray]:
    N, q = params.horizon_steps, gamma_0.size
    prog = MathematicalProgram()
    alpha = prog.NewContinuousVariables(N + 1, 6, "alpha")
    beta = prog.NewContinuousVariables(N, 3, "beta")
    gamma = prog.NewContinuousVariables(N + 1, q, "gamma")
    prog.AddBoundingBoxConstraint(state, state, alpha[0])  # eq. 23
    prog.AddBoundingBoxConstraint(gamma_0, gamma_0, gamma[0])  # Gamma_0 = P(t_i)
    for k in range(N):  # eq. 24
        prog.AddLinearEqualityConstraint(alpha[k + 1] - (A @ alpha[k] + B @ beta[k]), np.zeros(6))
    for k in range(N + 1):  # eq. 25
        r = alpha[k, :3]
        prog.AddConstraint(sym.sqrt(r @ r), params.min_distance_km, np.inf)
    r_N = alpha[N, :3]
    prog.AddConstraint(sym.sqrt(r_N @ r_N), 0.0, params.max_terminal_distance_km)  # eq. 26
    prog.AddBoundingBoxConstraint(-params.max_thrust_N, params.max_thrust_N, beta.reshape(-1))  # eq. 27
    for k in range(N):  # Psi_{k+1} and Gamma_{k+1} = F(Gamma_k, Psi_{k+1}) (eq. 32), one row per diagonal entry
        r = alpha[k + 1, :3]
        psi = model.isotropic_variance(r)
        prior = gamma[k] + w
        gain = prior / (prior + psi)
        posterior = (1.0 - gain) ** 2 * prior + gain**2 * psi
        for j in range(q):
            prog.AddConstraint(gamma[k + 1, j] - posterior[j], 0.0, 0.0)
    prog.AddLinearConstraint(np.ones((1, q)), [-np.inf], [params.terminal_covariance_trace_km2], gamma[N])  # eq. 33
    R = params.control_weight_per_kN2 * N2_PER_KN2
    for k in range(N):  # eq. 22
        prog.AddQuadraticCost(2.0 * R * np.eye(3), np.zeros(3), beta[k], is_convex=True)
    prog.AddLinearCost(np.full((N + 1) * q, params.covariance_weight_per_km2), 0.0, gamma.reshape(-1))
    return prog, alpha, beta, gamma


def solve_literal_transcription(
    state: np.ndarray,
    covariance_blocks: np.ndarray,
    scenario: Scenario,
    params: MpcParams | None = None,
    model: MeasurementModel | None = None,
) -> MpcSolution:
    """Builds eqs. 22-33 literally for ``state`` (km, km/s) and P(t_i) (a, 3, 3 blocks, km^2), and solves it.

    The plant, sensor, process noise and dt come from ``scenario``; ``params``
    (the scenario's ``mpc`` if None) sets the horizon, bounds, solver and its
    Table 1 options exactly as for the project's program; ``model`` (the
    scenario's if None) the measurement model.  ``solve_time_s`` is
    the solver call alone; building the program (every call) is not included.
    """
    params = scenario.mpc if params is None else params
    plant, time_step_s = scenario.plant, scenario.time_step_s
    model = MeasurementModel.from_scenario(scenario) if model is None else model
    # The paper's diagonal storage vector: the literal full-block transcription is not built yet.
    require_channels_exact(model, "the literal transcription")
    process_noise_km2 = scenario.estimator.process_noise_km2
    state = np.asarray(state, dtype=float).reshape(6)
    if not np.all(np.isfinite(state)):
        raise ValueError(f"state must be finite, got {state}")
    require_non_negative("process_noise_km2", process_noise_km2)
    params.validate()
    params = params.planning()
    solver_name = resolve_solver(params.solver)
    gamma_0 = diagonal_storage_vector(covariance_blocks)
    A, B = discretize_hcw(plant, time_step_s)
    N, q, w = params.horizon_steps, gamma_0.size, float(process_noise_km2)
    # Solvers can leave floating-point exception flags raised, which numpy then
    # reports on the next object-array (symbolic) arithmetic; the build has no floats to check.
    with np.errstate(all="ignore"):
        prog, alpha, beta, gamma = _build_program(state, gamma_0, A, B, model, w, params)

    guess = np.zeros(prog.num_vars())
    guess_states = [state]
    for _ in range(N):
        guess_states.append(A @ guess_states[-1])
    guess_states = np.array(guess_states)
    blocks = np.asarray(covariance_blocks, dtype=float).reshape(-1, 3, 3)
    guess_gamma = [gamma_0]
    for r in guess_states[1:, :3]:
        blocks = covariance_step(blocks, w, float(model.isotropic_variance(r)))
        guess_gamma.append(diagonal_storage_vector(blocks))
    prog.SetDecisionVariableValueInVector(alpha, guess_states, guess)
    prog.SetDecisionVariableValueInVector(gamma, np.array(guess_gamma), guess)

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

    gammas = np.array(result.GetSolution(gamma)).reshape(N + 1, q)
    plan = MpcPlan(
        states=np.array(result.GetSolution(alpha)).reshape(N + 1, 6),
        thrust_N=np.array(result.GetSolution(beta)).reshape(N, 3),
    )
    check = ConstraintCheck((A, B), model, w, params, time_step_s=time_step_s)
    solution_result = result.get_solution_result()
    violations, holds, status = check.assess(state, covariance_blocks, plan, map_solution_result(solution_result))
    value, trace = check.reported(status, covariance_blocks, plan, float(result.get_optimal_cost()), gammas.sum(axis=1))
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
