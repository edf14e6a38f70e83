"""Full 3x3 covariance blocks per point, where the eigenvalue channels are not exact.

Anisotropic noise, visibility gates and a tumbling target break the channel
reduction (eigenvectors no longer stay put and points no longer share one
history), so every point's block is propagated.  The covariance map of stage k,

    P-_{k,j} = A_theta P_{k,j} A_theta^T + W,
    P_{k+1,j} = P- - gamma_j P- (gamma_j P- + V_j)^-1 P-   ("weighted", kalman.weighted_update), or
    P_{k+1,j} = P- - gamma_j P- (P- + V_j)^-1 P-           ("expected", kalman.expected_update),

with V_j(r_{k+1}) and the smooth gamma_j(r_{k+1}) of the
:class:`~drake_inspect.measurement_model.MeasurementModel` at t_{k+1}, is
evaluated by :func:`propagate_blocks`, the numpy reference
(:class:`~drake_inspect.mpc_program.ConstraintCheck` and the guesses), and
stated as constraints by :class:`FullBlockRows`, the literal transcription's
rows: each block's upper triangle a decision variable (km^2), one Python
constraint per stage with the analytic Jacobian, "weighted":
dP+ = G^T dP- G - d gamma X^T V X + gamma X^T dV X, X = (gamma P- + V)^-1 P-,
G = I - gamma X; "expected": dP+ = (1 - gamma) dP- + gamma G^T dP- G
- d gamma P- X + gamma X^T dV X, X = (P- + V)^-1 P-, G = I - X.
"""

import numpy as np
from pydrake.solvers import MathematicalProgram

from drake_inspect.horizon_covariance import SmoothPrediction, with_analytic_jacobian
from drake_inspect.kalman import SMOOTH_UPDATES, predict, smooth_update_derivatives, smooth_update_gain
from drake_inspect.measurement_model import MeasurementModel
from drake_inspect.validation import require_choice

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


def propagate_blocks(
    model: MeasurementModel,
    blocks: np.ndarray,
    positions_km: np.ndarray,
    start_time_s: float,
    time_step_s: float,
    process_noise_km2: float,
    smoothing: float,
    update: str = "weighted",
) -> np.ndarray:
    """Gamma_k, k = 0..K, (K+1, a, 3, 3) km^2: P(t_i) propagated along r_1..r_K by the smooth model.

    The numpy reference of the prediction, independent of the program's rows:
    predict with A_theta (the target's rotation over dt) and W = w I, then the smooth update
    ``update`` (:data:`~drake_inspect.kalman.SMOOTH_UPDATES`: weighted_update by default) with
    V_j and gamma_j at r_k, t_i + k dt.
    """
    require_choice("update", update, list(SMOOTH_UPDATES))
    smooth_update = SMOOTH_UPDATES[update]
    target = model.target
    rotation = target.step_rotation(time_step_s) if target.tumbling else None
    history = [np.asarray(blocks, dtype=float).reshape(-1, 3, 3)]
    for k, r in enumerate(np.asarray(positions_km, dtype=float).reshape(-1, 3), start=1):
        t = start_time_s + k * time_step_s
        noise = model.noise_covariance(r, target.points_km(t))
        weight = model.visibility_weight(r, t, smoothing)
        history.append(smooth_update(predict(history[-1], process_noise_km2, rotation), noise, weight))
    return np.array(history)


class FullBlockRows(SmoothPrediction):
    """Every point's block as decision variables and eq. 32 as one equality row per stage: the literal's covariance.

    The variables are the blocks' upper triangles in km^2, unscaled, as the
    literal transcription (:mod:`~drake_inspect.reference_mpc`) states them;
    the stage map is the module docstring's, its Jacobian analytic.

    Args: those of :class:`~drake_inspect.horizon_covariance.SmoothPrediction`.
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
