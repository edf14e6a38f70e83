"""The MPC's parameters: the problem (eqs. 22-33), the solver, the safety rows and the prediction.

Four dataclasses, one concern each; :class:`MpcParams`, the scenario's ``mpc`` section, is all four
(its YAML is one flat mapping) and each part of the program takes the one it needs.
"""

import dataclasses

import numpy as np

from drake_inspect.estimation.kalman import SMOOTH_UPDATES
from drake_inspect.mpc.solvers import SOLVERS
from drake_inspect.sensing.gates import SMOOTHING_SIDES, Smoothing
from drake_inspect.validation import (
    require_choice,
    require_less,
    require_non_negative,
    require_non_negative_int,
    require_positive,
    require_positive_int,
)

#: Thrust cost weights are given per kN^2; the program's thrust is in N.
N2_PER_KN2 = 1e-6
#: The program's decision variables hold velocity in m/s; the plant's is in km/s.
VELOCITY_UNIT_KM_S = 1e-3
#: mpc.terminal_covariance_bound: eq. 33 as the paper states it, or with a penalized slack.
TERMINAL_BOUNDS = ("hard", "soft")
#: mpc.terminal_set: the paper's rows (eqs. 26, 33) or, on top of them, the set of natural motion
#: (drake_inspect.mpc.terminal_set).
TERMINAL_SETS = ("paper", "nmt")


@dataclasses.dataclass
class ProblemParams:
    """The finite-horizon problem of eqs. 22-33 (Table 1)."""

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
    # "hard": tr(Gamma_N) <= Gamma_f (eq. 33, the paper); "soft": <= Gamma_f (1 + sigma), sigma >= 0,
    # with S Gamma_f rho_s sigma added to J (where the hidden side cannot be reached within N dt).
    terminal_covariance_bound: str = "hard"
    # rho_s, dimensionless: weight of the soft bound's slack sigma.
    terminal_slack_weight: float = 1e3
    # "paper": the terminal rows are eq. 26 and eq. 33 only; "nmt": alpha_N also on a drift-free orbit
    # (ydot_N + 2 n x_N = 0) whose zero-thrust coast stays in [r_min + delta_r, r_max] for all time
    # (drake_inspect.mpc.terminal_set), so a feasible plan's shifted tail is feasible again.
    terminal_set: str = "paper"

    def validate_problem(self, prefix: str = "mpc") -> None:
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
        require_choice(f"{prefix}.terminal_covariance_bound", self.terminal_covariance_bound, TERMINAL_BOUNDS)
        require_positive(f"{prefix}.terminal_slack_weight", self.terminal_slack_weight)
        require_choice(f"{prefix}.terminal_set", self.terminal_set, TERMINAL_SETS)

    @property
    def soft_terminal(self) -> bool:
        return self.terminal_covariance_bound == "soft"


@dataclasses.dataclass
class SolverParams:
    """The NLP solver and its Table 1 settings."""

    # A name of drake_inspect.mpc.solvers.SOLVERS: "snopt" (SQP, default) or "ipopt" (interior point).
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
    # SNOPT "Hessian frequency": reset its quasi-Newton Hessian to the identity after this many updates (0: never,
    # SNOPT's default; IPOPT has no such option).  safe.yaml sets 10, which lets its two steady-state stalls
    # converge (16 -> 12 median major iterations); on camera_certified.yaml 10 takes 104 to 87 but misses the final
    # trace (docs/stability.md, "Measured").
    snopt_hessian_frequency: int = 0

    def validate_solver(self, prefix: str = "mpc") -> None:
        require_choice(f"{prefix}.solver", self.solver, SOLVERS)
        require_positive_int(f"{prefix}.max_iterations", self.max_iterations)
        require_positive(f"{prefix}.constraint_tolerance", self.constraint_tolerance)
        require_positive(f"{prefix}.optimality_tolerance", self.optimality_tolerance)
        require_positive(f"{prefix}.ipopt_tolerance", self.ipopt_tolerance)
        require_non_negative_int(f"{prefix}.snopt_hessian_frequency", self.snopt_hessian_frequency)


@dataclasses.dataclass
class SafetyParams:
    """Keep-out rows beyond the paper's samples, and the planning margin."""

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

    def validate_safety(self, prefix: str = "mpc") -> None:
        require_non_negative_int(f"{prefix}.keep_out_between_samples", self.keep_out_between_samples)
        require_non_negative(f"{prefix}.passive_safety_horizon_s", self.passive_safety_horizon_s)
        require_non_negative(f"{prefix}.keep_out_margin_km", self.keep_out_margin_km)


@dataclasses.dataclass
class PredictionParams:
    """How the program predicts the covariance where the eigenvalue channels are not exact (full blocks)."""

    # delta, dimensionless: the width of a 60 deg gate's smooth weight w(m / delta_g) in the prediction; each gate
    # g has its own, delta_g = delta (1 - |cos theta_g|) / (1 - cos 60 deg), the same share 2 delta of its own
    # cosine range (sensing.gates; 0.05 puts a cone's axis ten widths inside its edge, docs/gates.md).
    # The full-block program only; the channel program has no gates.
    visibility_smoothing: float = 0.05
    # "centred": w = sig, 1/2 at the gate's edge (a gradient on both sides); "one_sided": w = smoothstep on
    # [0, delta_g], 0 wherever the hard gate fails, so gamma_j <= the hard indicator and the predicted
    # covariance bounds the filter's from above (docs/gates.md; a gate failed has no gradient to follow).
    visibility_smoothing_side: str = "centred"
    # The prediction's update with the smooth weight gamma_j (full-block program only):
    # "weighted", P+ = P- - gamma P- (gamma P- + V)^-1 P- (the Kalman update with V / gamma); or
    # "expected", the conservative variant P+ = P- - gamma P- (P- + V)^-1 P-, the expected posterior
    # of a measurement taken with probability gamma (Sinopoli et al. 2004), never below "weighted".
    # "weighted"'s information gamma / V has no bound as V shrinks: under a camera's cross-range variance
    # (3.5e-8 km^2 at 50 m) a point out of sight (gamma ~ 4e-5) is predicted to lose most of its 3 km^2
    # trace in one step, and plans that credit themselves with it may never bring it into view (docs/coverage.md).
    visibility_update: str = "weighted"
    # Where the plan ends with the terminal bound unmet and the point of largest tr(Gamma_N,j) out of
    # sight all along it (gamma_j < 1e-2: no gradient leads to it), solve again from a guess that ends
    # on that point's outward normal and keep the better plan (full-block program only; off = the paper).
    seek_hidden_points: bool = False
    # true: the prediction, the guesses and the check see Earth's shadow (sensor.shadow_model) where it
    # will be, so the plan looks before and after it; false: they take the target as always sunlit while
    # the sensor still loses the shadowed samples (an ablation, to measure what knowing the shadow buys).
    predict_shadow: bool = True

    def validate_prediction(self, prefix: str = "mpc") -> None:
        require_positive(f"{prefix}.visibility_smoothing", self.visibility_smoothing)
        require_choice(f"{prefix}.visibility_smoothing_side", self.visibility_smoothing_side, SMOOTHING_SIDES)
        require_choice(f"{prefix}.visibility_update", self.visibility_update, list(SMOOTH_UPDATES))

    @property
    def smoothing(self) -> Smoothing:
        """The prediction's smooth gates: delta and the side."""
        return Smoothing(self.visibility_smoothing, self.visibility_smoothing_side)


@dataclasses.dataclass
class MpcParams(PredictionParams, SafetyParams, SolverParams, ProblemParams):
    """The scenario's ``mpc`` section: the problem, the solver, the safety rows and the prediction, one mapping."""

    def validate(self, prefix: str = "mpc") -> None:
        self.validate_problem(prefix)
        self.validate_solver(prefix)
        self.validate_safety(prefix)
        require_less(
            f"{prefix}.min_distance_km + {prefix}.keep_out_margin_km",
            self.min_distance_km + self.keep_out_margin_km,
            f"{prefix}.max_terminal_distance_km",
            self.max_terminal_distance_km,
        )
        self.validate_prediction(prefix)

    def planning(self) -> "MpcParams":
        """The problem the controller solves: r_min grown by keep_out_margin_km (a copy; self if no margin)."""
        if self.keep_out_margin_km == 0:
            return self
        return dataclasses.replace(
            self, min_distance_km=self.min_distance_km + self.keep_out_margin_km, keep_out_margin_km=0.0
        )


def cost_scale(params: ProblemParams) -> float:
    """1 / (S Gamma_f): the covariance cost at the terminal bound, the objective's natural unit.

    J* runs from about 1e-2 to 1e-4 over the paper run; divided by S Gamma_f it
    is O(1), where the solvers' optimality tests are meaningful.
    """
    return 1.0 / (max(params.covariance_weight_per_km2, 1.0) * params.terminal_covariance_trace_km2)


def terminal_slack(terminal_trace_km2: float, params: ProblemParams) -> float:
    """sigma >= 0 of the soft terminal bound: max(0, tr(Gamma_N) / Gamma_f - 1)."""
    return max(0.0, float(terminal_trace_km2) / params.terminal_covariance_trace_km2 - 1.0)


def terminal_penalty(terminal_trace_km2: float, params: ProblemParams) -> float:
    """S Gamma_f rho_s sigma of the soft terminal bound in J (eq. 22's units); zero for the hard bound."""
    if not params.soft_terminal:
        return 0.0
    scale = params.covariance_weight_per_km2 * params.terminal_covariance_trace_km2 * params.terminal_slack_weight
    return scale * terminal_slack(terminal_trace_km2, params)


def control_cost(thrust_N, params: ProblemParams) -> float:
    """sum_k beta_k' R beta_k over the thrusts given (N), R = r I_3 with r per kN^2 (eq. 22's control term)."""
    return params.control_weight_per_kN2 * N2_PER_KN2 * float(np.sum(np.square(thrust_N)))
