"""The covariance over the MPC horizon as a function of the planned positions alone, with its gradient.

Where the eigenvalue channels are not exact (anisotropic noise, visibility
gates, a tumbling target) the program needs every point's 3x3 block.  Given
P(t_i) the blocks along the horizon are a function of the planned positions
r_1..r_N only, so the program carries no covariance variables: its cost and
terminal row call :class:`HorizonCovariance`, which runs the covariance map of
each stage k = 0..N-1 (the model at r_{k+1}, t_i + (k+1) dt),

    P-_{k,j} = A_theta Gamma_{k,j} A_theta^T + W,
    Gamma_{k+1,j} = P- - gamma_j P- (gamma_j P- + V_j)^-1 P-,

forward, and one adjoint pass backward, for all N traces at once, for the
Jacobian of tr(Gamma_1)..tr(Gamma_N) with respect to r_1..r_N.  With X = (gamma P- + V)^-1 P- and
L = (I - gamma X)^T A_theta, a stage's differential is

    d Gamma_{k+1} = L d Gamma_k L^T - d gamma X^T V X + gamma X^T dV X,

(:func:`~drake_inspect.estimation.kalman.smooth_update_derivatives`, also for the "expected" update), so the
adjoint of tr(Gamma_c) is Lambda_c = I, Lambda_k = L_k^T Lambda_{k+1} L_k (k < c)
and d/dr_{k+1} = <Lambda_{k+1}, -d gamma X^T V X + gamma X^T dV X>.  Everything
that depends on r_{k+1} alone (V_j, gamma_j and their gradients, from the
:class:`~drake_inspect.sensing.model.MeasurementModel`) is evaluated for all
stages at once; only the 3x3 recursion runs stage by stage.  The
program asks for the cost and the terminal row at the same point, so the last
evaluation is cached.
"""

from typing import NamedTuple

import numpy as np
from pydrake.autodiffutils import ExtractGradient, ExtractValue, InitializeAutoDiff

from drake_inspect.estimation.kalman import SMOOTH_UPDATES, predict, smooth_update_derivatives, smooth_update_gain
from drake_inspect.sensing.gates import Smoothing
from drake_inspect.sensing.model import MeasurementModel
from drake_inspect.validation import require_choice

_IDENTITY = np.eye(3)


def with_analytic_jacobian(function, scalar: bool = False):
    """A Drake cost or constraint evaluator from ``function(values, with_jacobian) -> (values (m,), jacobian (m, n))``.

    Drake calls an evaluator with floats, or with AutoDiffXd where it needs derivatives; there
    the analytic Jacobian is chained onto the input's gradient.  ``scalar``: return one value (a cost).
    """

    def evaluator(x: np.ndarray):
        if x.dtype != object:
            values = function(x, False)[0]
            return values[0] if scalar else values
        values, jacobian = function(ExtractValue(x).reshape(-1), True)
        derivatives = InitializeAutoDiff(values, jacobian @ ExtractGradient(x)).reshape(-1)
        return derivatives[0] if scalar else derivatives

    return evaluator


class HorizonEvaluation(NamedTuple):
    """The horizon's covariance at one set of planned positions."""

    blocks: np.ndarray  # (N+1, a, 3, 3) km^2: Gamma_0 = P(t_i) .. Gamma_N
    traces: np.ndarray  # (N+1,) km^2: tr(Gamma_k), summed over the points
    # (N, N, 3) km: d tr(Gamma_k) / d r_m, k = 1..N (rows), m = 1..N (zero for m > k).
    trace_jacobian: np.ndarray
    weights: np.ndarray  # (N, a): the smooth gamma_j at r_1..r_N


class SmoothPrediction:
    """What the MPC's covariance prediction over a horizon of N steps of dt is made of, checked once.

    Args:
        model: the measurement model (noise, smooth gates, target).
        process_noise_km2: w, km^2 (W = w I).
        horizon_steps: N.
        time_step_s: dt, s.
        smoothing: the smooth gates' width share f and side (a bare f: centred).
        update: the smooth update, a key of :data:`~drake_inspect.estimation.kalman.SMOOTH_UPDATES`:
            "weighted" (the default) or "expected" (the conservative variant), ``mpc.visibility_update``.
    """

    def __init__(
        self,
        model: MeasurementModel,
        process_noise_km2: float,
        horizon_steps: int,
        time_step_s: float,
        smoothing: Smoothing | float,
        update: str = "weighted",
    ):
        require_choice("update", update, list(SMOOTH_UPDATES))
        self.model = model
        self._update = update
        self._w = float(process_noise_km2)
        self._N = int(horizon_steps)
        self._dt = float(time_step_s)
        self._smoothing = Smoothing.of(smoothing)
        target = model.target
        self._rotation = target.step_rotation(time_step_s) if target.tumbling else None


class HorizonCovariance(SmoothPrediction):
    """Gamma_k along the horizon from r_1..r_N, and the Jacobian of their traces (the program's covariance terms).

    Args: those of :class:`SmoothPrediction`; :meth:`set_start` before the first :meth:`evaluate`.
    """

    def set_start(self, start_time_s: float, covariance_blocks: np.ndarray) -> None:
        """Sets t_i (s) and P(t_i) (a, 3, 3 blocks, km^2): the stages' target poses and sun, and Gamma_0."""
        blocks = np.asarray(covariance_blocks, dtype=float).reshape(-1, 3, 3)
        if len(blocks) != self.model.num_points:
            raise ValueError(f"covariance has {len(blocks)} blocks, the model {self.model.num_points} points")
        self._prior = blocks.copy()  # the cache must not see a caller's later edits
        self._geometry = self.model.geometries(start_time_s + self._dt * np.arange(1, self._N + 1))
        self._cached_key = None
        self._cached = None

    def evaluate(self, positions_km: np.ndarray) -> HorizonEvaluation:
        """The horizon's covariance and gradients at r_1..r_N ((N, 3) km); cached for the last positions."""
        if not hasattr(self, "_prior"):
            raise RuntimeError("HorizonCovariance.set_start must come before evaluate")
        positions = np.asarray(positions_km, dtype=float).reshape(self._N, 3)
        key = positions.tobytes()
        if key != self._cached_key:
            self._cached = self._evaluate(positions)
            self._cached_key = key
        return self._cached

    def _evaluate(self, r: np.ndarray) -> HorizonEvaluation:
        model, geometry, N = self.model, self._geometry, self._N
        V = model.noise_covariance(r, geometry.points)  # (N, a, 3, 3)
        dV = model.noise_covariance_gradient(r, geometry.points)  # (N, a, 3, 3, 3)
        gamma, dgamma = model.visibility_weight_gradient(r, geometry, self._smoothing)  # (N, a), (N, a, 3)
        blocks, priors, gains = [self._prior], [], []
        for k in range(N):
            priors.append(predict(blocks[-1], self._w, self._rotation))
            posterior, gain = smooth_update_gain(priors[-1], V[k], gamma[k], self._update)
            blocks.append(posterior)
            gains.append(gain)
        derivatives = smooth_update_derivatives(np.array(priors), np.array(gains), V, dV, gamma, dgamma, self._update)
        rotation = _IDENTITY if self._rotation is None else self._rotation
        maps = derivatives.congruence @ rotation  # d Gamma_{k+1} contains share L d Gamma_k L^T
        by_position = derivatives.by_position.reshape(N, -1, 3)  # (N, 9a, 3): d Gamma_{k+1} / d r_{k+1}
        # The adjoints of tr(Gamma_c), c = 1..N, from k = N down: adjoint[c - 1] is zero until k = c.
        adjoint = np.zeros((N, model.num_points, 3, 3))
        jacobian = np.zeros((N, N, 3))
        for k in range(N, 0, -1):
            adjoint[k - 1] += _IDENTITY
            jacobian[k - 1 :, k - 1] = adjoint[k - 1 :].reshape(N - k + 1, -1) @ by_position[k - 1]
            L, following = maps[k - 1], adjoint[k - 1 :]
            updated = L.swapaxes(1, 2) @ following @ L
            if self._update == "expected":
                share = derivatives.share[k - 1][:, None, None]
                updated = share * updated + (1 - share) * (rotation.T @ following @ rotation)
            adjoint[k - 1 :] = updated
        blocks = np.array(blocks)
        traces = np.trace(blocks, axis1=2, axis2=3).sum(axis=1)
        return HorizonEvaluation(blocks, traces, jacobian, gamma)
