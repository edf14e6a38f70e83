"""The one reference propagation of the MPC's prediction: the covariance along a plan, in plain numpy.

Independent of the program's rows and of :class:`~drake_inspect.mpc.horizon.HorizonCovariance`: the
independent check (:class:`~drake_inspect.mpc.check.ConstraintCheck`), the guesses, the tests and the
benchmark judge plans by it.  Where the channels are exact it is the Kalman map F of eq. 32 with the
isotropic v of every stage (every point measured); elsewhere every point's 3x3 block, stage k:

    P-_{k,j} = A_theta P_{k,j} A_theta^T + W,
    P_{k+1,j} = P- - gamma_j P- (gamma_j P- + V_j)^-1 P-   ("weighted", kalman.weighted_update), or
    P_{k+1,j} = P- - gamma_j P- (P- + V_j)^-1 P-           ("expected", kalman.expected_update),

with V_j(r_{k+1}) and the smooth gamma_j(r_{k+1}) of the
:class:`~drake_inspect.sensing.model.MeasurementModel` at t_{k+1}.
"""

import numpy as np

from drake_inspect.estimation.kalman import SMOOTH_UPDATES, covariance_traces, predict
from drake_inspect.mpc.params import PredictionParams
from drake_inspect.sensing.gates import Smoothing
from drake_inspect.sensing.model import MeasurementModel
from drake_inspect.validation import require_choice


def propagate_blocks(
    model: MeasurementModel,
    blocks: np.ndarray,
    positions_km: np.ndarray,
    start_time_s: float,
    time_step_s: float,
    process_noise_km2: float,
    smoothing: Smoothing,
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


def reference_traces(
    model: MeasurementModel,
    blocks: np.ndarray,
    positions_km: np.ndarray,
    start_time_s: float,
    time_step_s: float,
    process_noise_km2: float,
    prediction: PredictionParams,
) -> np.ndarray:
    """tr(Gamma_k), k = 0..K, (K+1,) km^2, summed over the points, along r_1..r_K from t_i = ``start_time_s``.

    Where the channels are exact, the Kalman map with the isotropic v (every point measured); elsewhere
    :func:`propagate_blocks` with the prediction's smooth gates and update.
    """
    if not model.channels_exact:
        history = propagate_blocks(
            model,
            blocks,
            positions_km,
            start_time_s,
            time_step_s,
            process_noise_km2,
            prediction.smoothing,
            prediction.visibility_update,
        )
        return np.trace(history, axis1=2, axis2=3).sum(axis=1)
    return covariance_traces(blocks, process_noise_km2, model.isotropic_variance(positions_km))
