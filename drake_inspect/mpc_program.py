"""The information-aware MPC problem (eqs. 22-33) as a Drake MathematicalProgram.

The program is built once; each solve only moves bounds (the current state,
covariance and channel multiplicities) and the initial guess.

Formulation, and why it is exactly the paper's problem
-----------------------------------------------------
With A_theta = C = I, W = w I and V = v I, the covariance map F of eq. 32 keeps
every 3x3 block's eigenvectors and moves each eigenvalue lam by the scalar
recursion lam' = (lam + w) v / (lam + w + v) (see
:func:`drake_inspect.kalman.variance_step`).  tr(Gamma_k) is the sum of the
eigenvalues, so the trace along the horizon, hence cost and terminal
constraint, depends only on the distinct eigenvalues of P(t_i) and how often
each occurs.  Eigenvalues that are equal stay equal; the paper's P(t_0) = I_24
is one such "channel" of multiplicity 24.  The program carries C channels.

Conditioning: the covariance spans 1 to 1e-8 km^2 over a run, so each channel
is carried as s = ln(lam) (values 0 to -18, all derivatives O(1)); velocities
are carried in m/s instead of km/s; distance constraints are divided by the
bound squared, the terminal covariance constraint by Gamma_f, and the cost by
S Gamma_f (the covariance cost at the terminal bound).  None of this changes
the optimum; J* is reported unscaled and includes the constant S tr(Gamma_0).

Where the channels are not exact (anisotropic noise, visibility gates, a
tumbling target: ``MeasurementModel.channels_exact`` is False) the program
carries no covariance variables at all.  Given P(t_i), Gamma_1..Gamma_N are a
function of the planned positions alone, so the covariance cost and the
terminal row are evaluated by :class:`~drake_inspect.horizon_covariance.HorizonCovariance`
(every point's 3x3 block, the smooth gates, one adjoint pass for the
Jacobian).  That program's positions are carried in m: the gates turn over
metres at the keep-out radius, and in km the reduced Hessian is badly scaled.
"""

import dataclasses
import enum
import logging
import os
import re
import tempfile
import time

import numpy as np
import pydrake.symbolic as sym
from pydrake.solvers import (
    CommonSolverOption,
    IpoptSolver,
    MathematicalProgram,
    QuadraticConstraint,
    SnoptSolver,
    SolutionResult,
    SolverOptions,
)

from drake_inspect.full_block import propagate_blocks
from drake_inspect.hcw_plant import HcwPlantParams, discretize_hcw
from drake_inspect.horizon_covariance import HorizonCovariance, with_analytic_jacobian
from drake_inspect.kalman import SMOOTH_UPDATES, covariance_traces, is_diagonal, variance_step
from drake_inspect.measurement_model import MeasurementModel, SensorParams
from drake_inspect.validation import (
    require_choice,
    require_less,
    require_non_negative,
    require_non_negative_int,
    require_positive,
    require_positive_int,
)

SOLVERS = ("snopt", "ipopt")
OBJECTIVES = ("inspection", "min_thrust_bound", "recovery")
#: Constraint groups the "recovery" objective makes soft (exact penalties); the rest stay hard.
SOFT_GROUPS = ("terminal_distance", "terminal_covariance", "between_samples_distance", "passive_safety_distance")
#: Weight of each soft group's slack in the "recovery" objective, per unit of the scaled constraint
#: (1 = the bound itself), against eq. 22 divided by S Gamma_f (O(1) at station keeping).  An L1
#: penalty is exact: where the soft rows can be met, their slacks are zero at the optimum once the
#: weight exceeds the rows' multipliers; where they cannot, the optimum is the least total violation.
RECOVERY_PENALTY = 1e3
#: The "recovery" objective also soft-bounds the zero-thrust coast from alpha_N over one orbit T,
#: at T / this: inside r_max (in the terminal_distance group) and outside r_min (its own slack).
#: Under HCW a horizon of N dt cannot see the secular along-track drift (from 20 km at rest the
#: agent drifts ~100 km per orbit) nor a closing speed it cannot brake from: bounding the coast
#: makes recovery kill the drift and approach on a passively safe path.  87 s at the paper's orbit.
COAST_SAMPLES_PER_ORBIT = 64
#: Recovery-only slack of the coast's keep-out rows.
_COAST_KEEP_OUT = "coast_keep_out"
#: Constraint groups each objective's status and holds leave out: "min_thrust_bound" makes the
#: thrust bound its variable, "recovery" makes SOFT_GROUPS soft and judges only its plan (not the state).
IGNORED_GROUPS = {"inspection": (), "min_thrust_bound": ("thrust",), "recovery": SOFT_GROUPS + ("initial_distance",)}
#: Groups that say nothing about a plan (the measured state's own keep-out): a controller choosing
#: between plans leaves them out, and solver_status keeps them.
STATE_GROUPS = ("initial_distance",)
#: Drift samples per stage allowed for mpc.passive_safety_horizon_s (each one is a quadratic row).
MAX_PASSIVE_SAMPLES = 500
#: Thrust cost weights are given per kN^2; the program's thrust is in N.
N2_PER_KN2 = 1e-6
#: Decision variables hold velocity in m/s; the plant's is in km/s.
_VELOCITY_SCALE_KM_S = 1e-3
#: SNOPT "Major step limit" of the "min_thrust_bound" objective (default 2).
_MIN_THRUST_STEP_LIMIT = 0.02
#: A constraint holds if its violation is within this many constraint tolerances of its bound
#: (the solver's own tolerance applies to the scaled constraint, so it must count as holding).
CHECK_TOLERANCES = 10.0
#: SNOPT keeps a dense quasi-Newton Hessian up to this many variables.  Past about 100 its
#: default is a limited-memory one (10 updates), which from N = 24 on stalls at the iteration
#: limit: riding the keep-out sphere leaves ~2N nearly flat directions that 10 updates cannot
#: hold.  A dense one costs O(n^2) and more per iteration; past ~400 variables that outweighs
#: the iterations it saves (measured on the paper run: benchmarks/mpc_solve.py).
SNOPT_FULL_MEMORY_MAX_VARIABLES = 400
#: Decision variables of the full-block program hold positions in this unit (m).
_FULL_BLOCK_POSITION_UNIT_KM = 1e-3
#: SNOPT "Superbasics limit" (and so reduced Hessian dimension) of the full-block program.
_FULL_BLOCK_SUPERBASICS_LIMIT = 500
#: mpc.seek_hidden_points: a point whose smooth weight stays below this along the plan is out of sight.
SEEK_WEIGHT = 1e-2
#: Eigenvalues closer than this (relative) share a channel.
_CHANNEL_RELATIVE_TOLERANCE = 1e-9

_log = logging.getLogger("drake_inspect")
_warned_snopt_missing = False


class SolverStatus(enum.IntEnum):
    """Solver outcome, numbered with MATLAB fmincon's exit-flag meaning."""

    CONVERGED = 1  # converged to a point that satisfies the constraints
    ITERATION_LIMIT = 0  # stopped at the iteration limit; may be feasible or not
    INFEASIBLE = -2  # converged to a point that violates the constraints
    UNBOUNDED = -3  # objective unbounded below
    FAILED = -4  # any other failure (numerical difficulty, invalid input, ...)


@dataclasses.dataclass
class MpcParams:
    """The finite-horizon problem of eqs. 22-33 and its solver (Table 1)."""

    # N, steps of dt: prediction horizon length.
    horizon_steps: int = 8
    # R = r I_3 with thrust in kN (the paper's reading: 1.0 gives thrust near
    # 1 N through the approach).  Per N^2 this is r * 1e-6; the literal
    # "R = I_3 per N^2" reading is control_weight_per_kN2 = 1e6.
    control_weight_per_kN2: float = 1.0
    # S, per km^2: weight of tr(Gamma_k) in the cost (eq. 22).
    covariance_weight_per_km2: float = 10.0
    # r_min, km: keep-out radius at k = 0..N (eq. 25).
    min_distance_km: float = 0.05
    # r_max, km: terminal distance bound at k = N (eq. 26).
    max_terminal_distance_km: float = 1.5
    # u_max, N: per-axis thrust bound (eq. 27).
    max_thrust_N: float = 1.0
    # Gamma_f, km^2: bound on tr(Gamma_N) over all points (eq. 33).
    terminal_covariance_trace_km2: float = 5e-6
    # "snopt" (SQP, default) or "ipopt" (interior point).
    solver: str = "snopt"
    # Major (SNOPT) or outer (IPOPT) iteration limit (Table 1: 200).
    max_iterations: int = 200
    # Constraint tolerance on the scaled constraints (Table 1: 1e-6).
    constraint_tolerance: float = 1e-6
    # SNOPT "Major optimality tolerance" on the scaled problem.
    optimality_tolerance: float = 1e-6
    # IPOPT "tol", its overall scaled NLP error; 1e-6 lets IPOPT stop at the
    # iteration limit on steps that ride the keep-out sphere, 1e-8 does not.
    ipopt_tolerance: float = 1e-8
    # K: r_min also enforced at K sub-samples t_k + j dt/(K+1), j = 1..K, inside each interval
    # (exact ZOH positions, linear in alpha_k and beta_k); 0 = the paper's samples only (eq. 25).
    keep_out_between_samples: int = 0
    # T_p, s: the zero-thrust drift from each planned state alpha_k, k = 1..N, stays outside r_min
    # over [0, T_p], sampled every dt/(K+1); 0 = off (the paper).
    passive_safety_horizon_s: float = 0.0
    # delta_r, km: the controller plans with keep-out radius r_min + delta_r (every row, check and
    # recovery of the program), while safety is judged against r_min itself.  It absorbs what the
    # plan cannot see: navigation error (a few sigma of the radial position error) or a thrust
    # shortfall.  0 = the paper.
    keep_out_margin_km: float = 0.0
    # delta: each visibility gate's margin m becomes the weight sig(m / delta) in the prediction
    # (the full-block program only; the channel program has no gates).
    visibility_smoothing: float = 0.05
    # The prediction's update with the smooth weight gamma_j (full-block program only):
    # "weighted", P+ = P- - gamma P- (gamma P- + V)^-1 P- (the Kalman update with V / gamma); or
    # "expected", the conservative variant P+ = P- - gamma P- (P- + V)^-1 P-, the expected posterior
    # of a measurement taken with probability gamma (Sinopoli et al. 2004), never below "weighted".
    visibility_update: str = "weighted"
    # Where the plan ends with the terminal bound unmet and the point of largest tr(Gamma_N,j) out of
    # sight all along it (gamma_j < 1e-2: no gradient leads to it), solve again from a guess that ends
    # on that point's outward normal and keep the better plan (full-block program only; off = the paper).
    seek_hidden_points: bool = False
    # "hard": tr(Gamma_N) <= Gamma_f (eq. 33, the paper); "soft": <= Gamma_f (1 + sigma), sigma >= 0,
    # with S Gamma_f rho_s sigma added to J (where the hidden side cannot be reached within N dt).
    terminal_covariance_bound: str = "hard"
    # rho_s, dimensionless: weight of the soft bound's slack sigma.
    terminal_slack_weight: float = 1e3

    def validate(self, prefix: str = "mpc") -> None:
        require_positive_int(f"{prefix}.horizon_steps", self.horizon_steps)
        require_non_negative(f"{prefix}.control_weight_per_kN2", self.control_weight_per_kN2)
        require_non_negative(f"{prefix}.covariance_weight_per_km2", self.covariance_weight_per_km2)
        require_positive(f"{prefix}.min_distance_km", self.min_distance_km)
        require_positive(f"{prefix}.max_terminal_distance_km", self.max_terminal_distance_km)
        require_less(
            f"{prefix}.min_distance_km",
            self.min_distance_km,
            f"{prefix}.max_terminal_distance_km",
            self.max_terminal_distance_km,
        )
        require_positive(f"{prefix}.max_thrust_N", self.max_thrust_N)
        require_positive(f"{prefix}.terminal_covariance_trace_km2", self.terminal_covariance_trace_km2)
        require_choice(f"{prefix}.solver", self.solver, SOLVERS)
        require_positive_int(f"{prefix}.max_iterations", self.max_iterations)
        require_positive(f"{prefix}.constraint_tolerance", self.constraint_tolerance)
        require_positive(f"{prefix}.optimality_tolerance", self.optimality_tolerance)
        require_positive(f"{prefix}.ipopt_tolerance", self.ipopt_tolerance)
        require_non_negative_int(f"{prefix}.keep_out_between_samples", self.keep_out_between_samples)
        require_non_negative(f"{prefix}.passive_safety_horizon_s", self.passive_safety_horizon_s)
        require_non_negative(f"{prefix}.keep_out_margin_km", self.keep_out_margin_km)
        require_less(
            f"{prefix}.min_distance_km + {prefix}.keep_out_margin_km",
            self.min_distance_km + self.keep_out_margin_km,
            f"{prefix}.max_terminal_distance_km",
            self.max_terminal_distance_km,
        )
        require_positive(f"{prefix}.visibility_smoothing", self.visibility_smoothing)
        require_choice(f"{prefix}.visibility_update", self.visibility_update, list(SMOOTH_UPDATES))
        require_choice(f"{prefix}.terminal_covariance_bound", self.terminal_covariance_bound, ("hard", "soft"))
        require_positive(f"{prefix}.terminal_slack_weight", self.terminal_slack_weight)

    @property
    def soft_terminal(self) -> bool:
        return self.terminal_covariance_bound == "soft"

    def planning(self) -> "MpcParams":
        """The problem the controller solves: r_min grown by keep_out_margin_km (a copy; self if no margin)."""
        if self.keep_out_margin_km == 0:
            return self
        return dataclasses.replace(
            self, min_distance_km=self.min_distance_km + self.keep_out_margin_km, keep_out_margin_km=0.0
        )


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
    # objective's IGNORED_GROUPS ("thrust" for "min_thrust_bound", SOFT_GROUPS for "recovery").
    holds: dict[str, bool]

    @property
    def plan_passes(self) -> bool:
        """Every group of :attr:`holds` but the measured state's own (STATE_GROUPS) holds: the plan may be followed."""
        return all(holds for name, holds in self.holds.items() if name not in STATE_GROUPS)


def covariance_channels(covariance_blocks: np.ndarray, num_channels: int) -> tuple[np.ndarray, np.ndarray]:
    """Distinct eigenvalues of the blocks (km^2) and their multiplicities.

    Returns (variances, multiplicities), both of size ``num_channels``; unused
    channels get multiplicity 0.  Raises ValueError if there are more distinct
    eigenvalues than channels.
    """
    blocks = np.asarray(covariance_blocks, dtype=float).reshape(-1, 3, 3)
    if is_diagonal(blocks):
        # Diagonal blocks (the paper's filter keeps them so): their eigenvalues
        # are the diagonal, exactly as eigvalsh returns them, at a fraction of the cost.
        eigenvalues = np.diagonal(blocks, axis1=1, axis2=2).ravel()
    else:
        eigenvalues = np.linalg.eigvalsh(0.5 * (blocks + blocks.swapaxes(1, 2))).ravel()
    low, high = eigenvalues.min(), eigenvalues.max()
    if not (np.isfinite(high) and low > 0):
        raise ValueError("covariance must be finite and positive definite")
    if high - low <= _CHANNEL_RELATIVE_TOLERANCE * low:
        # The paper's case, once per solve: one eigenvalue, one channel.
        variances, multiplicities = np.full(num_channels, eigenvalues.sum() / eigenvalues.size), np.zeros(num_channels)
        multiplicities[0] = eigenvalues.size
        return variances, multiplicities
    eigenvalues = np.sort(eigenvalues)
    boundaries = np.flatnonzero(np.diff(eigenvalues) > _CHANNEL_RELATIVE_TOLERANCE * eigenvalues[1:]) + 1
    groups = np.split(eigenvalues, boundaries)
    if len(groups) > num_channels:
        raise ValueError(
            f"covariance has {len(groups)} distinct eigenvalues but the MPC program was built for "
            f"{num_channels} covariance channel(s); build it with covariance_channels >= {len(groups)}"
        )
    variances = np.full(num_channels, groups[-1].mean())
    multiplicities = np.zeros(num_channels)
    for c, group in enumerate(groups):
        variances[c] = group.mean()
        multiplicities[c] = group.size
    return variances, multiplicities


def channels_needed(covariance_blocks: np.ndarray) -> int:
    """How many covariance channels a program needs for a run starting from these blocks.

    Equal eigenvalues evolve identically and distinct ones stay distinct, so
    the distinct eigenvalues of P(t_0) are all the channels the whole run needs.
    """
    _, multiplicities = covariance_channels(covariance_blocks, 3 * len(np.asarray(covariance_blocks).reshape(-1, 3, 3)))
    return int(np.count_nonzero(multiplicities))


def _snopt_available() -> bool:
    return SnoptSolver().available() and SnoptSolver().enabled()


def cost_scale(params: MpcParams) -> float:
    """1 / (S Gamma_f): the covariance cost at the terminal bound, the objective's natural unit.

    J* runs from about 1e-2 to 1e-4 over the paper run; divided by S Gamma_f it
    is O(1), where the solvers' optimality tests are meaningful.
    """
    return 1.0 / (max(params.covariance_weight_per_km2, 1.0) * params.terminal_covariance_trace_km2)


def resolve_solver(name: str) -> str:
    """The solver that will run for ``name``: IPOPT where SNOPT is missing (said once)."""
    global _warned_snopt_missing
    require_choice("mpc.solver", name, SOLVERS)
    if name == "snopt" and not _snopt_available():
        if not _warned_snopt_missing:
            _log.warning("SNOPT is not available in this Drake build; using IPOPT instead")
            _warned_snopt_missing = True
        return "ipopt"
    return name


def map_solution_result(result: SolutionResult) -> SolverStatus:
    """Drake's SolutionResult -> the fmincon-numbered SolverStatus."""
    if result == SolutionResult.kSolutionFound:
        return SolverStatus.CONVERGED
    if result == SolutionResult.kIterationLimit:
        return SolverStatus.ITERATION_LIMIT
    if result in (SolutionResult.kInfeasibleConstraints, SolutionResult.kInfeasibleOrUnbounded):
        return SolverStatus.INFEASIBLE
    if result in (SolutionResult.kUnbounded, SolutionResult.kDualInfeasible):
        return SolverStatus.UNBOUNDED
    return SolverStatus.FAILED


def solver_options(params: MpcParams, solver_name: str, print_file: str, num_variables: int) -> SolverOptions:
    """Table 1's solver settings for ``solver_name`` ("snopt" or "ipopt"), printing to ``print_file``.

    ``num_variables`` (the program's) picks SNOPT's Hessian storage
    (:data:`SNOPT_FULL_MEMORY_MAX_VARIABLES`).

    The print file is where :class:`SolverPrintFile` finds the iteration count
    (neither solver's details report it).
    """
    require_choice("solver_name", solver_name, SOLVERS)
    p = params
    options = SolverOptions()
    if solver_name == "snopt":
        sid = SnoptSolver.id()
        options.SetOption(sid, "Major iterations limit", p.max_iterations)
        options.SetOption(sid, "Major feasibility tolerance", p.constraint_tolerance)
        options.SetOption(sid, "Major optimality tolerance", p.optimality_tolerance)
        # The exit summary, which holds the iteration count, is printed at any
        # level; the per-iteration log and the solution listing SNOPT writes by
        # default cost ~1.5 ms a solve.
        options.SetOption(sid, "Major print level", 0)
        options.SetOption(sid, "Minor print level", 0)
        options.SetOption(sid, "Solution", "No")
        if num_variables <= SNOPT_FULL_MEMORY_MAX_VARIABLES:
            options.SetOption(sid, "Hessian full memory", 0)
    else:
        sid = IpoptSolver.id()
        options.SetOption(sid, "max_iter", p.max_iterations)
        options.SetOption(sid, "tol", p.ipopt_tolerance)
        options.SetOption(sid, "constr_viol_tol", p.constraint_tolerance)
        # IPOPT may stop at an "acceptable" point, which Drake reports as solved;
        # by default such a point may violate constraints by 1e-2.
        options.SetOption(sid, "acceptable_constr_viol_tol", p.constraint_tolerance)
        # Keep variable bounds exact, so thrust never leaves [-u_max, u_max].
        options.SetOption(sid, "bound_relax_factor", 0.0)
        options.SetOption(sid, "print_level", 0)
        options.SetOption(sid, "sb", "yes")
    options.SetOption(CommonSolverOption.kPrintFileName, print_file)
    return options


class SolverPrintFile:
    """The solver's print file, where each solve's iteration count is read (neither solver's details report it).

    SNOPT appends to the file, so each read starts where the last one ended
    (removing the file per solve cost ~70 us a step); the file is restarted
    once it passes a megabyte.  IPOPT rewrites the file every solve, so it is
    removed after each read: a solve that wrote nothing then reads as -1, not
    as the previous solve's count.
    """

    _MAX_BYTES = 1 << 20

    def __init__(self, path: str, solver_name: str):
        require_choice("solver_name", solver_name, SOLVERS)
        self.path = path
        self._appends = solver_name == "snopt"
        self._pattern = re.compile(
            rb"No\. of major iterations\s+(\d+)" if self._appends else rb"Number of Iterations\.+:\s+(\d+)"
        )
        self._stream = None

    def read_iterations(self) -> int:
        """Major (SNOPT) or outer (IPOPT) iterations of the solve since the last call; -1 if unknown."""
        try:
            if self._appends:
                # Kept open between solves: SNOPT's appends show up on this handle (~30 us a solve saved).
                if self._stream is None:
                    self._stream = open(self.path, "rb")
                text = self._stream.read()
                if self._stream.tell() > self._MAX_BYTES:
                    self._restart()
            else:
                with open(self.path, "rb") as stream:
                    text = stream.read()
                os.remove(self.path)
        except OSError:
            return -1
        found = self._pattern.findall(text)
        return int(found[-1]) if found else -1

    def _restart(self) -> None:
        self._stream.close()
        self._stream = None
        os.remove(self.path)

    def __del__(self) -> None:
        if getattr(self, "_stream", None) is not None:
            self._stream.close()


def better_solution(first: MpcSolution, second: MpcSolution) -> MpcSolution:
    """Of two solves of one program, the one whose plan passes (:attr:`MpcSolution.plan_passes`), then the cheaper.

    Ties and two failures keep ``first``.
    """
    if first.plan_passes != second.plan_passes:
        return first if first.plan_passes else second
    return second if second.plan_passes and second.value < first.value else first


def terminal_slack(terminal_trace_km2: float, params: MpcParams) -> float:
    """sigma >= 0 of the soft terminal bound: max(0, tr(Gamma_N) / Gamma_f - 1)."""
    return max(0.0, float(terminal_trace_km2) / params.terminal_covariance_trace_km2 - 1.0)


def _stacked_propagation(A: np.ndarray, B: np.ndarray, N: int) -> tuple[np.ndarray, np.ndarray]:
    """(F, G) with [x_0; ...; x_N] = F x_0 + G [beta_0; ...; beta_{N-1}] for x' = A x + B beta."""
    powers = [np.eye(A.shape[0])]
    for _ in range(N):
        powers.append(A @ powers[-1])
    n, m = B.shape
    forced = np.zeros(((N + 1) * n, N * m))
    for k in range(1, N + 1):
        for j in range(k):
            forced[k * n : (k + 1) * n, j * m : (j + 1) * m] = powers[k - 1 - j] @ B
    return np.vstack(powers), forced


@dataclasses.dataclass(frozen=True)
class SafetyRows:
    """Position maps of the between-sample keep-out rows and the passive-safety rows, by exact ZOH.

    Both sample on the grid h = dt/(K+1), K = mpc.keep_out_between_samples.
    Shared by the program's rows and :class:`ConstraintCheck`, so both see the
    same positions.
    """

    # (K, 3, 9), km from (km, km/s, N): r(t_k + j h) = between_samples[j - 1] @ [alpha_k; beta_k], j = 1..K.
    between_samples: np.ndarray
    # (L, 3, 6), km from (km, km/s): zero-thrust drift r(t_k + j h) = passive[j - 1] @ alpha_k, j = 1..L,
    # L = ceil(T_p / h): the last sample is at or just past T_p.
    passive: np.ndarray
    sub_step_s: float  # h = dt/(K+1), s


def safety_rows(plant: HcwPlantParams, params: MpcParams, time_step_s: float) -> SafetyRows | None:
    """The rows of ``mpc.keep_out_between_samples`` and ``mpc.passive_safety_horizon_s``; None if both are off.

    Raises ValueError if the passive horizon needs more than MAX_PASSIVE_SAMPLES drift samples per stage.
    """
    K, horizon = params.keep_out_between_samples, params.passive_safety_horizon_s
    if K == 0 and horizon == 0:
        return None
    h = time_step_s / (K + 1)
    samples = int(np.ceil(horizon / h - 1e-9))
    if samples > MAX_PASSIVE_SAMPLES:
        raise ValueError(
            f"mpc.passive_safety_horizon_s = {horizon:g} s needs {samples} drift samples per stage at "
            f"dt/(K+1) = {h:g} s; at most {MAX_PASSIVE_SAMPLES} (shorten it or raise time_step_s)"
        )
    return SafetyRows(
        between_samples=sub_step_position_maps(plant, h, K),
        passive=sub_step_position_maps(plant, h, samples)[:, :, :6],
        sub_step_s=h,
    )


def sub_step_position_maps(plant: HcwPlantParams, step_s: float, count: int) -> np.ndarray:
    """(count, 3, 9): r(t + j h) = maps[j - 1] @ [x(t); beta], j = 1..count, h = ``step_s``, thrust beta held (ZOH).

    Exact: powers of the ZOH step of :func:`discretize_hcw`, x(t + j h) = A_h^j x(t) +
    (sum_{i<j} A_h^i) B_h beta.  Columns 0-5 alone are the zero-thrust drift.
    """
    A_h, B_h = discretize_hcw(plant, step_s)
    transition, forced, maps = np.eye(6), np.zeros((6, 3)), []
    for _ in range(count):
        forced = A_h @ forced + B_h
        transition = A_h @ transition
        maps.append(np.hstack([transition[:3], forced[:3]]))
    return np.array(maps).reshape(count, 3, 9)


class InspectionMpcProgram:
    """Builds the paper's MPC problem once and solves it for new data.

    Args:
        plant: orbit and agent mass (km^3/s^2, km, kg).
        sensor: the measurement model the program predicts with (or sensor
            parameters of one on the default target); its noise, gates and
            target enter only through the model's methods.
        process_noise_km2: w, km^2 per step (W = w I).
        params: horizon, weights, bounds and solver.
        time_step_s: dt, s.
        num_covariance_channels: C, how many distinct eigenvalues of P(t_i)
            the program tracks (1 for the paper's P(t_0) = I_24).
        objective: "inspection" for eq. 22; "min_thrust_bound" keeps every
            constraint but makes the per-axis thrust bound a variable u and
            minimizes it, so the optimum u* is the smallest u_max for which
            the horizon is feasible (the value is then u*, in N).  Its
            default guess is :meth:`approach_plan`, not zero thrust.
            "recovery" is the controller's always-solvable program: the
            dynamics, the thrust bound and eq. 25 at the samples stay hard;
            the terminal distance, the terminal covariance and the
            between-sample and passive-safety rows (:data:`SOFT_GROUPS`) get
            one slack each, penalized exactly (L1 over the groups, each slack
            the group's largest scaled violation) with RECOVERY_PENALTY on
            top of eq. 22.  It also bounds the zero-thrust coast from alpha_N
            over one orbit (COAST_SAMPLES_PER_ORBIT samples), softly: inside
            r_max (with the terminal distance) and outside r_min (a slack of
            its own).  So from outside the feasible region it steers back
            toward it without the myopia of an N dt horizon: it kills HCW's
            secular drift and closes in on a path it can brake from.  Its
            value is eq. 22 re-evaluated at the plan (ConstraintCheck.cost),
            its status is checked on the hard rows only.

    With ``params.keep_out_between_samples`` K > 0 every objective also keeps
    |r| >= r_min at t_k + j dt/(K+1), j = 1..K, k = 0..N-1 (positions by exact
    ZOH sub-steps, linear in alpha_k and beta_k, rows quadratic like eq. 25);
    with ``params.passive_safety_horizon_s`` T_p > 0 the zero-thrust drift from
    alpha_k, k = 1..N, at t_k + j dt/(K+1), j = 1..ceil(T_p (K+1)/dt), too
    (alpha_0 is the measured state, which no plan can change).  See
    :class:`SafetyRows`.
    """

    def __init__(
        self,
        plant: HcwPlantParams,
        sensor: MeasurementModel | SensorParams,
        process_noise_km2: float,
        params: MpcParams,
        time_step_s: float,
        num_covariance_channels: int = 1,
        objective: str = "inspection",
    ):
        require_choice("objective", objective, OBJECTIVES)
        self.objective = objective
        plant.validate()
        self.model = MeasurementModel.of(sensor)
        # The eigenvalue channels where they are exact; full 3x3 blocks per point elsewhere.
        self.full_blocks = not self.model.channels_exact
        self._position_unit_km = _FULL_BLOCK_POSITION_UNIT_KM if self.full_blocks else 1.0
        require_non_negative("estimator.process_noise_km2", process_noise_km2)
        params.validate()
        require_positive("time_step_s", time_step_s)
        require_positive_int("num_covariance_channels", num_covariance_channels)
        # The margin is applied here, once, so every row, guess, recovery and check of the program sees it.
        self.params = dataclasses.replace(params.planning())
        self.solver_name = resolve_solver(params.solver)
        self._w = float(process_noise_km2)
        self._A, self._B = discretize_hcw(plant, time_step_s)
        self._propagation = _stacked_propagation(self._A, self._B, params.horizon_steps)
        self._num_channels = num_covariance_channels
        self._safety = safety_rows(plant, self.params, time_step_s)
        self._coast = (
            sub_step_position_maps(plant, plant.orbital_period_s / COAST_SAMPLES_PER_ORBIT, COAST_SAMPLES_PER_ORBIT)[
                :, :, :6
            ]
            if objective == "recovery"
            else None
        )
        self.check = ConstraintCheck(
            (self._A, self._B), self.model, self._w, self.params, self._safety, time_step_s=time_step_s
        )
        self._time_step_s = float(time_step_s)
        self._build()
        # Positions of the variables in the program's vector, so that solve()
        # writes guesses and reads solutions by index rather than by Variable lookup.
        self._index = {
            name: np.array(self._prog.FindDecisionVariableIndices(variables.reshape(-1)))
            for name, variables in (("xi", self._xi), ("u", self._u), ("s", self._s), ("m", self._m))
            if variables is not None
        }
        self._solver = SnoptSolver() if self.solver_name == "snopt" else IpoptSolver()
        self._workdir = tempfile.TemporaryDirectory(prefix="drake_inspect_")
        self._print_file = SolverPrintFile(os.path.join(self._workdir.name, "solver.out"), self.solver_name)
        self._options = solver_options(self.params, self.solver_name, self._print_file.path, self._prog.num_vars())
        if self.full_blocks and self.solver_name == "snopt":
            # SNOPT's default reduced Hessian is capped at the nonlinear Jacobian variables + 1; uncapped it
            # took about a third fewer major iterations on replayed camera.yaml solves (README, "Which program").
            self._options.SetOption(SnoptSolver.id(), "Superbasics limit", _FULL_BLOCK_SUPERBASICS_LIMIT)
        if objective == "min_thrust_bound" and self.solver_name == "snopt":
            # With the thrust bound free, SNOPT's first quasi-Newton steps are
            # huge and leave the covariance constraint's region of validity
            # (u* in the hundreds of N, iteration limit); short steps converge.
            self._options.SetOption(SnoptSolver.id(), "Major step limit", _MIN_THRUST_STEP_LIMIT)

    # ------------------------------------------------------------------ build
    def _build(self) -> None:
        p = self.params
        N, C = p.horizon_steps, self._num_channels
        # Program state = plant state / this, entry by entry (velocity in m/s).
        self._state_unit = np.array([self._position_unit_km] * 3 + [_VELOCITY_SCALE_KM_S] * 3)
        D = np.diag(self._state_unit)
        A_scaled = np.linalg.solve(D, self._A @ D)
        B_scaled = np.linalg.solve(D, self._B)
        w = self._w
        S = p.covariance_weight_per_km2
        self._cost_scale = cost_scale(p)

        prog = MathematicalProgram()
        xi = prog.NewContinuousVariables(N + 1, 6, "xi")
        u = prog.NewContinuousVariables(N, 3, "u")
        self._xi, self._u = xi, u
        self._initial_state = prog.AddBoundingBoxConstraint(np.zeros(6), np.zeros(6), xi[0])
        if self.full_blocks:
            self._s = self._m = None
            self._horizon = HorizonCovariance(
                self.model, w, N, self._time_step_s, p.visibility_smoothing, p.visibility_update
            )
        else:
            s = prog.NewContinuousVariables(N + 1, C, "s")
            m = prog.NewContinuousVariables(C, "m")
            self._s, self._m = s, m
            self._initial_channels = prog.AddBoundingBoxConstraint(np.zeros(C), np.zeros(C), s[0])
            self._multiplicities = prog.AddBoundingBoxConstraint(np.zeros(C), np.zeros(C), m)
        dynamics = np.hstack([A_scaled, B_scaled, -np.eye(6)])
        for k in range(N):
            prog.AddLinearEqualityConstraint(dynamics, np.zeros(6), np.concatenate([xi[k], u[k], xi[k + 1]]))
        if self.objective != "min_thrust_bound":
            prog.AddBoundingBoxConstraint(-p.max_thrust_N, p.max_thrust_N, u.reshape(-1))
        else:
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
        soft = self.objective == "recovery"
        # One slack per soft group, >= 0, penalized linearly: an exact (L1) penalty.
        self._slacks = {}
        if soft:
            for name in SOFT_GROUPS + (_COAST_KEEP_OUT,):
                self._slacks[name] = prog.NewContinuousVariables(1, name)[0]
            slacks = np.array(list(self._slacks.values()))
            prog.AddBoundingBoxConstraint(0.0, np.inf, slacks)
            prog.AddLinearCost(np.full(len(slacks), RECOVERY_PENALTY), 0.0, slacks)
        elif p.soft_terminal and self.objective == "inspection":
            # sigma of the soft terminal bound: S Gamma_f rho_s sigma in J, rho_s sigma in the scaled cost.
            self._slacks["terminal_covariance"] = prog.NewContinuousVariables(1, "terminal_slack")[0]
            sigma = self._slacks["terminal_covariance"]
            prog.AddBoundingBoxConstraint(0.0, np.inf, sigma)
            weight = self._cost_scale * S * p.terminal_covariance_trace_km2 * p.terminal_slack_weight
            prog.AddLinearCost(np.array([weight]), 0.0, np.array([sigma]))

        # Every distance row's Q is a Gram matrix (padded with zeros for a slack): positive semidefinite.
        psd = QuadraticConstraint.HessianType.kPositiveSemidefinite

        def outside(Q: np.ndarray, variables: np.ndarray, group: str) -> None:
            # 0.5 z'Qz >= 1 (hard), or 0.5 z'Qz + slack >= 1 (soft).
            if soft and group in self._slacks:
                Q = np.pad(Q, ((0, 1), (0, 1)))
                b = np.zeros(len(Q))
                b[-1] = 1.0
                prog.AddQuadraticConstraint(Q, b, 1.0, np.inf, np.append(variables, self._slacks[group]), psd)
            else:
                prog.AddQuadraticConstraint(Q, np.zeros(len(Q)), 1.0, np.inf, variables, psd)

        # Eq. 25 at k = 0 bounds alpha_0 = x(t_i), a fixed variable: a constant
        # row that stalls interior-point solvers when x(t_i) sits on the sphere.
        # It is enforced by ConstraintCheck, which sees all k = 0..N.
        for k in range(1, N + 1):
            outside(2.0 * np.eye(3) * self._position_unit_km**2 / p.min_distance_km**2, xi[k, :3], "min_distance")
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
        terminal = 2.0 * np.eye(3) * self._position_unit_km**2 / p.max_terminal_distance_km**2
        if soft:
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
                outside(gram / p.min_distance_km**2, xi[N], _COAST_KEEP_OUT)
        else:
            prog.AddQuadraticConstraint(terminal, np.zeros(3), -np.inf, 1.0, xi[N, :3], psd)
        if self.full_blocks:
            # tr(Gamma_N) <= Gamma_f (1 + sigma) on r_1..r_N (and sigma), by HorizonCovariance, in log form:
            # ln(tr(Gamma_N) / Gamma_f) - ln(1 + sigma) <= 0, the same set.  A point barely in sight at r_N
            # contributes its prior times a logistic tail, so tr(Gamma_N) is close to exponential in r; its
            # logarithm is close to linear, so SNOPT's linearized row holds over a step.  On sunlit.yaml's
            # approach this took the iteration-limit steps to convergence (README, "Which program").
            positions = xi[1:, :3].reshape(-1)
            soft_terminal = "terminal_covariance" in self._slacks
            variables = np.append(positions, self._slacks["terminal_covariance"]) if soft_terminal else positions
            prog.AddConstraint(
                self._terminal_covariance_row(soft_terminal),
                [-np.inf],
                [0.0],
                variables,
                description="terminal_covariance",
            )
        else:
            for k in range(N):
                r = xi[k + 1, :3]
                log_v = sym.log(self.model.isotropic_variance(r))
                for c in range(C):
                    prior = sym.exp(s[k, c]) + w
                    # s' = ln v + ln(lam + w) - ln(lam + w + v): eq. 32 in log form.
                    residual = s[k + 1, c] - (log_v + sym.log(prior) - sym.log(prior + sym.exp(log_v)))
                    prog.AddConstraint(residual, 0.0, 0.0)
            terminal_trace = sum(m[c] * sym.exp(s[N, c]) for c in range(C))
            terminal_excess = terminal_trace / p.terminal_covariance_trace_km2
            if "terminal_covariance" in self._slacks:
                terminal_excess = terminal_excess - self._slacks["terminal_covariance"]
            prog.AddConstraint(terminal_excess, -np.inf, 1.0)

        R = p.control_weight_per_kN2 * N2_PER_KN2
        eq22 = self.objective in ("inspection", "recovery")
        if eq22 and R > 0:
            for k in range(N):
                prog.AddQuadraticCost(2.0 * self._cost_scale * R * np.eye(3), np.zeros(3), u[k], is_convex=True)
        if eq22 and S > 0 and self.full_blocks:
            prog.AddCost(
                with_analytic_jacobian(self._covariance_cost, scalar=True),
                xi[1:, :3].reshape(-1),
                description="covariance_cost",
            )
        if eq22 and S > 0 and not self.full_blocks:
            # Eq. 22 weights every tr(Gamma_k), k = 0..N, once; k = 0 is the constant added to J*.
            for k in range(1, N + 1):
                prog.AddCost(self._cost_scale * S * sum(m[c] * sym.exp(s[k, c]) for c in range(C)))
        self._prog = prog

    def _covariance_cost(self, x: np.ndarray, with_jacobian: bool):
        # S sum_{k=1..N} tr(Gamma_k) / (S Gamma_f) on r_1..r_N (m), and its gradient.
        weight = self._cost_scale * self.params.covariance_weight_per_km2
        unit = self._position_unit_km
        evaluation = self._horizon.evaluate(unit * x)
        value = np.array([weight * evaluation.traces[1:].sum()])
        if not with_jacobian:
            return value, None
        return value, weight * unit * evaluation.trace_jacobian.sum(axis=0).reshape(1, -1)

    def _terminal_covariance_row(self, soft: bool):
        bound = self.params.terminal_covariance_trace_km2
        size = 3 * self.params.horizon_steps

        def row(x: np.ndarray, with_jacobian: bool):
            # ln(tr(Gamma_N) / Gamma_f) - ln(1 + sigma) on [r_1..r_N (m), sigma?].
            evaluation = self._horizon.evaluate(self._position_unit_km * x[:size])
            terminal = evaluation.traces[-1]
            allowed = 1.0 + x[size] if soft else 1.0
            value = np.array([np.log(terminal / bound) - np.log(allowed)])
            if not with_jacobian:
                return value, None
            gradient = evaluation.trace_jacobian[-1].reshape(-1) * (self._position_unit_km / terminal)
            if soft:
                gradient = np.append(gradient, -1.0 / allowed)
            return value, gradient.reshape(1, -1)

        return with_analytic_jacobian(row)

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
        return self._num_channels

    @property
    def dynamics_matrices(self) -> tuple[np.ndarray, np.ndarray]:
        """(A_d, B_d) of the prediction model, km, km/s, N."""
        return self._A.copy(), self._B.copy()

    def measurement_variance_km2(self, positions_km: np.ndarray) -> np.ndarray:
        """The model's v(r) (eq. 16) for each row of ``positions_km`` (km^2)."""
        return self.model.isotropic_variance(np.atleast_2d(positions_km))

    # ----------------------------------------------------------------- guess
    def approach_plan(self, state: np.ndarray, num_eigenvalues: float, start_time_s: float = 0.0) -> MpcPlan:
        """A guess that meets every constraint from far away too, for "min_thrust_bound".

        The least-norm thrust that brings alpha_N onto the ray through the
        initial position, at a radius between r_min and the radius inside
        which tr(Gamma_N) <= Gamma_f whatever the prior (each of the
        ``num_eigenvalues`` eigenvalues ends below v(alpha_N), eq. 32).
        Zero thrust, the paper's guess, misses the terminal constraints from
        afar, and the minimum-thrust problem does not recover from there.
        """
        p = self.params
        state = np.asarray(state, float)
        # A range-independent sensor (zeta = 0) meets the bound at any radius or at none.
        covariance_radius = self.model.distance_for_variance(p.terminal_covariance_trace_km2 / num_eigenvalues)
        outer = np.clip(covariance_radius, p.min_distance_km, p.max_terminal_distance_km)
        radius = 0.5 * (p.min_distance_km + outer)
        distance = np.linalg.norm(state[:3])
        direction = state[:3] / distance if distance > 0 else np.array([1.0, 0.0, 0.0])
        return self.plan_from_thrust(state, self._thrust_reaching(state, radius * direction), start_time_s)

    def _thrust_reaching(self, state: np.ndarray, position_km: np.ndarray) -> np.ndarray:
        """(N, 3) N: the least-norm thrust that brings alpha_N from ``state`` to ``position_km`` (no bound)."""
        N = self.params.horizon_steps
        free, forced = self._propagation
        reach, drift = forced[6 * N : 6 * N + 3], free[6 * N : 6 * N + 3] @ state
        return np.linalg.lstsq(reach, position_km - drift, rcond=None)[0].reshape(N, 3)

    def zero_thrust_plan(self, state: np.ndarray, start_time_s: float = 0.0) -> MpcPlan:
        """The paper's first guess: the current state propagated with zero thrust."""
        N = self.params.horizon_steps
        return self.plan_from_thrust(np.asarray(state, float), np.zeros((N, 3)), start_time_s)

    def shifted_plan(self, previous: MpcPlan, state: np.ndarray) -> MpcPlan:
        """Warm start after one step: drop beta_0, append zero thrust, re-propagate from ``state`` at t + dt.

        Re-propagating from the measured state keeps the guess dynamically
        consistent; in the nominal loop it equals the shifted previous states.
        """
        thrust = np.vstack([previous.thrust_N[1:], np.zeros((1, 3))])
        return self.plan_from_thrust(np.asarray(state, float), thrust, previous.start_time_s + self._time_step_s)

    def plan_from_thrust(self, state: np.ndarray, thrust: np.ndarray, start_time_s: float = 0.0) -> MpcPlan:
        """The plan that holds ``thrust`` ((N, 3), N) from ``state`` (km, km/s) at t (s), by the prediction model."""
        free, forced = self._propagation
        states = (free @ state + forced @ thrust.reshape(-1)).reshape(-1, 6)
        return MpcPlan(states=states, thrust_N=thrust.copy(), start_time_s=float(start_time_s))

    def _channel_trajectory(self, states: np.ndarray, initial_variances: np.ndarray) -> np.ndarray:
        # In Python floats: with a channel or few, numpy's per-call overhead would be most of the cost.
        rows = [initial_variances.tolist()]
        for v in self.measurement_variance_km2(states[1:, :3]).tolist():
            rows.append([variance_step(lam, self._w, v) for lam in rows[-1]])
        return np.array(rows)

    # ----------------------------------------------------------------- solve
    def solve(
        self, state: np.ndarray, covariance_blocks: np.ndarray, guess: MpcPlan | None = None, time_s: float = 0.0
    ) -> MpcSolution:
        """Solves the horizon from ``state`` (km, km/s) and P(t_i) as (a, 3, 3) blocks (km^2) at t_i = ``time_s`` (s).

        The time places the sun and the target's pose along the horizon (full blocks only).  With
        ``mpc.seek_hidden_points`` a second solve may start from :meth:`seek_plan`; the better
        solution is returned (:func:`better_solution`), with both solves' time and iterations.
        """
        solution = self._solve(state, covariance_blocks, guess, time_s)
        seek = self.seek_plan(state, covariance_blocks, solution.plan)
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

    def seek_plan(self, state: np.ndarray, covariance_blocks: np.ndarray, plan: MpcPlan) -> MpcPlan | None:
        """The guess of ``mpc.seek_hidden_points`` for ``plan`` from x(t_i), P(t_i); None where none is due.

        Due where the plan misses the terminal bound and its worst point j (largest tr(Gamma_N,j))
        has gamma_j < :data:`SEEK_WEIGHT` at every stage, but not at the goal: the mean of j's
        incident-face normals at t_N, at the plan's |r_N| kept inside [r_min + 10%, r_max].  The
        guess: the least-norm thrust (clipped to u_max) that brings alpha_N there.
        """
        p = self.params
        if not (p.seek_hidden_points and self.full_blocks and self.objective == "inspection"):
            return None
        state = np.asarray(state, dtype=float).reshape(6)
        if not np.isfinite(plan.states).all():
            return None
        self._horizon.set_start(plan.start_time_s, covariance_blocks)
        evaluation = self._horizon.evaluate(plan.states[1:, :3])
        if evaluation.traces[-1] <= p.terminal_covariance_trace_km2:
            return None
        worst = int(np.argmax(np.trace(evaluation.blocks[-1], axis1=1, axis2=2)))
        if evaluation.weights[:, worst].max() >= SEEK_WEIGHT:
            return None
        N = p.horizon_steps
        end_time = plan.start_time_s + N * self._time_step_s
        normal = self.model.geometry(end_time).normals[worst][self.model.target.face_mask[worst]].mean(axis=0)
        radius = np.clip(np.linalg.norm(plan.states[-1, :3]), 1.1 * p.min_distance_km, p.max_terminal_distance_km)
        goal = radius * normal / np.linalg.norm(normal)
        if self.model.visibility_weight(goal, end_time, p.visibility_smoothing)[worst] < SEEK_WEIGHT:
            # Not in sight from there either (unlit, or the sun in the camera's eye): no second solve.
            return None
        thrust = np.clip(self._thrust_reaching(state, goal), -p.max_thrust_N, p.max_thrust_N)
        return self.plan_from_thrust(state, thrust, plan.start_time_s)

    def _solve(
        self, state: np.ndarray, covariance_blocks: np.ndarray, guess: MpcPlan | None, time_s: float
    ) -> MpcSolution:
        state = np.asarray(state, dtype=float).reshape(6)
        if not np.isfinite(state).all():
            raise ValueError(f"state must be finite, got {state}")
        covariance_blocks = np.asarray(covariance_blocks, dtype=float).reshape(-1, 3, 3)
        if self.full_blocks:
            if len(covariance_blocks) != self.model.num_points:
                raise ValueError(
                    f"covariance has {len(covariance_blocks)} blocks, the model {self.model.num_points} points"
                )
            variances, multiplicities = None, None
            eigenvalue_count = 3.0 * len(covariance_blocks)
        else:
            variances, multiplicities = covariance_channels(covariance_blocks, self._num_channels)
            eigenvalue_count = float(multiplicities.sum())
        if guess is None:
            guess = (
                self.approach_plan(state, eigenvalue_count, time_s)
                if self.objective == "min_thrust_bound"
                else self.zero_thrust_plan(state, time_s)
            )
        scaled_state = state / self._state_unit
        self._initial_state.evaluator().set_bounds(scaled_state, scaled_state)

        index = self._index
        initial_guess = np.zeros(self._prog.num_vars())
        guess_states = guess.states.copy()
        guess_states[0] = state
        prog = self._prog
        initial_guess[index["xi"]] = (guess_states / self._state_unit).reshape(-1)
        initial_guess[index["u"]] = np.asarray(guess.thrust_N, dtype=float).reshape(-1)
        p = self.params
        if self.full_blocks:
            self._horizon.set_start(time_s, covariance_blocks)
            guess_traces = self._horizon.evaluate(guess_states[1:, :3]).traces
            guess_terminal = float(guess_traces[-1])
        else:
            log_variances = np.log(variances)
            self._initial_channels.evaluator().set_bounds(log_variances, log_variances)
            self._multiplicities.evaluator().set_bounds(multiplicities, multiplicities)
            guess_channels = self._channel_trajectory(guess_states, variances)
            initial_guess[index["s"]] = np.log(guess_channels).reshape(-1)
            initial_guess[index["m"]] = multiplicities
            guess_terminal = float(guess_channels[-1] @ multiplicities)
        if self.objective == "min_thrust_bound":
            bound_guess = max(float(np.abs(guess.thrust_N).max()), self.params.max_thrust_N)
            prog.SetDecisionVariableValueInVector(self._thrust_bound, [bound_guess], initial_guess)
        if self._slacks:
            # Each slack starts at its group's scaled violation along the guess, so the guess is feasible.
            excess = self.check.scaled_excess(MpcPlan(guess_states, guess.thrust_N, time_s), guess_terminal)
            if self._coast is not None:
                coast = np.einsum("jab,b->ja", self._coast, guess_states[-1])
                squared = np.einsum("ja,ja->j", coast, coast)
                excess["terminal_distance"] = max(
                    excess["terminal_distance"], squared.max() / p.max_terminal_distance_km**2 - 1
                )
                excess[_COAST_KEEP_OUT] = 1 - squared.min() / p.min_distance_km**2
            for name, slack in self._slacks.items():
                prog.SetDecisionVariableValueInVector(slack, max(0.0, excess.get(name, 0.0)), initial_guess)

        start = time.perf_counter()
        result = self._solver.Solve(prog, initial_guess, self._options)
        solve_time = time.perf_counter() - start

        solution = result.get_x_val()
        states = solution[index["xi"]].reshape(-1, 6) * self._state_unit
        thrust = solution[index["u"]].reshape(-1, 3)
        S = self.params.covariance_weight_per_km2
        if self.full_blocks:
            trace = self._horizon.evaluate(states[1:, :3]).traces
            initial_trace = float(np.trace(covariance_blocks, axis1=1, axis2=2).sum())
        else:
            channels = np.exp(solution[index["s"]].reshape(-1, self._num_channels))
            trace = channels @ multiplicities
            initial_trace = float(multiplicities @ variances)
        if self.objective == "min_thrust_bound":
            value = result.GetSolution(self._thrust_bound)[0]
        else:
            value = result.get_optimal_cost() / self._cost_scale + S * initial_trace
        plan = MpcPlan(states=states, thrust_N=thrust, start_time_s=float(time_s))
        solution_result = result.get_solution_result()
        violations, holds, status = self.check.assess(
            state,
            covariance_blocks,
            plan,
            map_solution_result(solution_result),
            IGNORED_GROUPS[self.objective],
        )
        if self.objective == "inspection":
            value, trace = self.check.reported(status, covariance_blocks, plan, value, trace)
        elif self.objective == "recovery":
            # The penalty objective is no plan's eq. 22; the value is.
            value, trace = self.check.cost_and_trace(covariance_blocks, plan)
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


class ConstraintCheck:
    """Checks a plan against the constraints of eqs. 23-33, independently of any solver.

    Shared by the project's program and the literal transcription, so both
    report feasibility the same way.

    Args:
        dynamics: (A_d, B_d), km, km/s, N.
        sensor: the measurement model (or sensor parameters of one on the default target).
        process_noise_km2: w, km^2.
        params: the bounds (km, N, km^2) and the constraint tolerance.
        safety: the between-sample and passive-safety rows (:func:`safety_rows`),
            checked as the groups "between_samples_distance" and
            "passive_safety_distance" (km); None checks eqs. 23-33 only, as the
            paper poses them (the literal transcription's check), and leaves
            both groups out of :meth:`violations`.
    """

    def __init__(
        self,
        dynamics: tuple[np.ndarray, np.ndarray],
        sensor: MeasurementModel | SensorParams,
        process_noise_km2: float,
        params: MpcParams,
        safety: SafetyRows | None = None,
        *,
        time_step_s: float,
    ):
        self._A, self._B = dynamics
        self.model = MeasurementModel.of(sensor)
        self._time_step_s = float(time_step_s)
        self._w = float(process_noise_km2)
        self.params = params
        self.safety = safety

    def assess(
        self,
        state: np.ndarray,
        covariance_blocks: np.ndarray,
        plan: MpcPlan,
        reported: SolverStatus,
        ignore: tuple[str, ...] = (),
    ) -> tuple[dict[str, float], dict[str, bool], SolverStatus]:
        """(:meth:`violations`, :meth:`holds`, :meth:`status`) of a solver's returned ``plan``."""
        violations = self.violations(state, covariance_blocks, plan)
        holds = self.holds(violations, ignore)
        return violations, holds, self.status(reported, holds)

    @staticmethod
    def status(reported: SolverStatus, holds: dict[str, bool]) -> SolverStatus:
        """The solver's status, with "converged" kept only where every constraint holds (:meth:`holds`).

        A solver's "solved" is checked, not trusted (IPOPT's acceptable points,
        for one, may break constraints): a point that breaks one is what
        fmincon calls converged infeasible.
        """
        if reported == SolverStatus.CONVERGED and not all(holds.values()):
            return SolverStatus.INFEASIBLE
        return reported

    def violations(
        self, state: np.ndarray, covariance_blocks: np.ndarray, plan: MpcPlan, trace: np.ndarray | None = None
    ) -> dict[str, float]:
        """Largest violation of each constraint group at ``plan``, in the constraint's unit.

        Checked independently of the solver: the covariance is propagated
        through the Kalman map (eq. 32) of every block along the plan's
        positions (:func:`drake_inspect.kalman.covariance_traces`), not through
        the program's channels; ``trace``, if given, is that propagation's
        :meth:`covariance_trace` (it saves doing it twice).  Keys: initial_state (km, km/s),
        dynamics_position (km), dynamics_velocity (km/s), thrust (N), initial_distance (km, eq. 25
        at k = 0: the given state inside r_min), min_distance (km, eq. 25 at k = 1..N),
        terminal_distance (km), terminal_covariance (km^2) and, with safety rows,
        between_samples_distance and passive_safety_distance (km, below r_min at
        the sub-samples of :meth:`between_sample_positions` and :meth:`passive_positions`).
        Zero means satisfied.
        """
        p = self.params
        states, thrust = plan.states, plan.thrust_N
        distances = np.sqrt(np.einsum("ij,ij->i", states[:, :3], states[:, :3]))
        dynamics = np.abs(states[:-1] @ self._A.T + thrust @ self._B.T - states[1:]).max(axis=0).tolist()
        terminal_trace = (self.covariance_trace(covariance_blocks, plan) if trace is None else trace)[-1]
        violations = {
            "initial_state": float(np.abs(states[0] - state).max()),
            "dynamics_position": max(dynamics[:3]),
            "dynamics_velocity": max(dynamics[3:]),
            "thrust": max(0.0, float(np.abs(thrust).max()) - p.max_thrust_N),
            # Eq. 25 at k = 0 is the measured state's, which no plan changes; k = 1..N are the plan's.
            "initial_distance": max(0.0, p.min_distance_km - float(distances[0])),
            "min_distance": max(0.0, p.min_distance_km - float(distances[1:].min())),
            "terminal_distance": max(0.0, float(distances[-1]) - p.max_terminal_distance_km),
            "terminal_covariance": max(0.0, float(terminal_trace) - p.terminal_covariance_trace_km2),
        }
        if self.safety is not None:
            for name, positions in (
                ("between_samples_distance", self.between_sample_positions(plan)),
                ("passive_safety_distance", self.passive_positions(plan)),
            ):
                closest = float(np.linalg.norm(positions, axis=-1).min()) if positions.size else np.inf
                violations[name] = max(0.0, p.min_distance_km - closest)
        return violations

    def between_sample_positions(self, plan: MpcPlan) -> np.ndarray:
        """(N, K, 3) km: r(t_k + j dt/(K+1)), j = 1..K, along ``plan`` (its states and held thrust)."""
        stages = np.hstack([plan.states[:-1], plan.thrust_N])
        return np.einsum("jab,kb->kja", self.safety.between_samples, stages)

    def passive_positions(self, plan: MpcPlan) -> np.ndarray:
        """(N, L, 3) km: the zero-thrust drift from alpha_k, k = 1..N, at j dt/(K+1), j = 1..L."""
        return np.einsum("jab,kb->kja", self.safety.passive, plan.states[1:])

    def scaled_excess(self, plan: MpcPlan, terminal_trace_km2: float) -> dict[str, float]:
        """Per soft group, how far ``plan`` is past its bound in the program's scaled units (> 0: violated).

        Terminal distance |r_N|^2/r_max^2 - 1, terminal covariance tr Gamma_N/Gamma_f - 1 (with the
        given trace), keep-out rows 1 - |r|^2/r_min^2 at their closest sub-sample: the recovery
        program's slacks, as they must start for ``plan`` to be feasible.
        """
        p = self.params
        excess = {
            "terminal_distance": float(plan.states[-1, :3] @ plan.states[-1, :3]) / p.max_terminal_distance_km**2 - 1,
            "terminal_covariance": terminal_trace_km2 / p.terminal_covariance_trace_km2 - 1,
        }
        if self.safety is not None:
            for name, positions in (
                ("between_samples_distance", self.between_sample_positions(plan)),
                ("passive_safety_distance", self.passive_positions(plan)),
            ):
                if positions.size:
                    excess[name] = (
                        1 - float(np.einsum("...i,...i->...", positions, positions).min()) / p.min_distance_km**2
                    )
        return excess

    def holds(self, violations: dict[str, float], ignore: tuple[str, ...] = ()) -> dict[str, bool]:
        """Per constraint group of :meth:`violations`: is it met within tolerance?

        Tolerance: CHECK_TOLERANCES constraint tolerances of the group's own
        scale (its bound; 1 km for positions; 1 m/s for velocities, the
        program's velocity unit).
        """
        p = self.params
        tolerance = CHECK_TOLERANCES * p.constraint_tolerance
        scale = {
            "initial_state": _VELOCITY_SCALE_KM_S,
            "dynamics_position": 1.0,
            "dynamics_velocity": _VELOCITY_SCALE_KM_S,
            "thrust": p.max_thrust_N,
            "initial_distance": p.min_distance_km,
            "min_distance": p.min_distance_km,
            "terminal_distance": p.max_terminal_distance_km,
            "terminal_covariance": p.terminal_covariance_trace_km2,
            "between_samples_distance": p.min_distance_km,
            "passive_safety_distance": p.min_distance_km,
        }
        if p.soft_terminal:
            # The soft bound is a penalty, not a constraint (terminal_slack measures it).
            ignore = tuple(ignore) + ("terminal_covariance",)
        return {name: value <= tolerance * scale[name] for name, value in violations.items() if name not in ignore}

    def reported(
        self, status: SolverStatus, covariance_blocks: np.ndarray, plan: MpcPlan, value: float, trace: np.ndarray
    ) -> tuple[float, np.ndarray]:
        """(J*, tr Gamma_k) as the solver gave them where it converged; elsewhere the plan's own.

        Away from an optimum a program's objective is not the cost of any plan
        (its covariance rows need not hold yet: 49% off at an iteration-limit
        stop of the paper run), so :meth:`cost_and_trace` re-evaluates eq. 22
        at the returned plan.
        """
        if status == SolverStatus.CONVERGED:
            return value, trace
        return self.cost_and_trace(covariance_blocks, plan)

    def cost(self, covariance_blocks: np.ndarray, plan: MpcPlan) -> float:
        """J of eq. 22 at ``plan``, with Gamma_k by Kalman propagation of every block: the value, re-evaluated."""
        return self.cost_and_trace(covariance_blocks, plan)[0]

    def cost_and_trace(self, covariance_blocks: np.ndarray, plan: MpcPlan) -> tuple[float, np.ndarray]:
        """(:meth:`cost`, :meth:`covariance_trace`) from one Kalman propagation along ``plan``."""
        p = self.params
        trace = self.covariance_trace(covariance_blocks, plan)
        thrust_cost = p.control_weight_per_kN2 * N2_PER_KN2 * float(np.sum(plan.thrust_N**2))
        cost = thrust_cost + p.covariance_weight_per_km2 * float(trace.sum())
        if p.soft_terminal:
            # S Gamma_f rho_s sigma, sigma = the slack the plan needs: the soft program's J.
            slack = terminal_slack(trace[-1], p)
            cost += p.covariance_weight_per_km2 * p.terminal_covariance_trace_km2 * p.terminal_slack_weight * slack
        return cost, trace

    def covariance_trace(self, covariance_blocks: np.ndarray, plan: MpcPlan) -> np.ndarray:
        """tr(Gamma_k), k = 0..N, by Kalman propagation of every block along ``plan`` (km^2).

        Where the channels are exact, the Kalman map with the isotropic v (every point
        measured); elsewhere :func:`~drake_inspect.full_block.propagate_blocks`, the full
        blocks with the smooth gates the program predicts with, from ``plan.start_time_s``.
        """
        if not self.model.channels_exact:
            blocks = propagate_blocks(
                self.model,
                covariance_blocks,
                plan.states[1:, :3],
                plan.start_time_s,
                self._time_step_s,
                self._w,
                self.params.visibility_smoothing,
                self.params.visibility_update,
            )
            return np.trace(blocks, axis1=2, axis2=3).sum(axis=1)
        variances = self.model.isotropic_variance(plan.states[1:, :3])
        return covariance_traces(covariance_blocks, self._w, variances)
