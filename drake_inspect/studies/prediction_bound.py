"""Does the MPC's one-step prediction bound the filter's covariance?  P_pred(1|i) - P(t_{i+1}) per step and point.

With ``mpc.visibility_smoothing_side: one_sided`` every smooth weight gamma_j is at most the hard gate's
indicator, pointwise (:mod:`drake_inspect.sensing.gates`).  The Kalman update is order-preserving in the
information it adds: the "weighted" update is (P-^-1 + gamma V^-1)^-1 and the filter's is (P-^-1 + 1[seen]
V^-1)^-1, so gamma <= 1[seen] gives P_pred >= P_true in the Loewner order; the "expected" update (1 - gamma) P-
+ gamma P_KF lies between P_KF and P-, so it does too.  The conditions: the same prior P(t_i) (the posterior the
controller planned from), the same A_theta and W, V_j and the gates evaluated at the same position and time (the
nominal model: no navigation error, no thrust error, so the plan's alpha_1 is x(t_{i+1}); no dropout, which the
prediction does not know), and the prediction's model of the sun and shadow the sensor's own
(``mpc.predict_shadow: true``).  docs/gates.md states it; tests/test_prediction_bound.py checks it on Monte Carlo
runs.
"""

import numpy as np

from drake_inspect.estimation.kalman import predict
from drake_inspect.mpc.horizon import HorizonCovariance
from drake_inspect.sensing.model import MeasurementModel
from drake_inspect.sim.closed_loop import ClosedLoopRun

#: Rounding allowed in ulps of the prior's largest eigenvalue: each posterior is P- minus a term of P-'s size
#: (the Joseph form in the filter, the weighted form in the prediction), so the two differ by a few ulps of
#: |P-| where they mean the same matrix, and the eigenvalue solver adds about one more.
ROUNDING_ULPS = 16.0


class PredictionBound:
    """Per step i and point j, the prediction's margin over the filter at t_{i+1} (arrays of shape (M-1, a)).

    Attributes:
        min_eigenvalue: lambda_min(P_pred(1|i) - P(t_{i+1})), km^2: >= -tolerance where the bound holds.
        tolerance: ROUNDING_ULPS eps lambda_max(P-(t_{i+1})), km^2, the rounding of two forms of one update.
        plan_gap_km: (M-1,) |alpha_1 - x(t_{i+1})|_inf of the plan followed at t_i, km: the solver's
            residual on the dynamics rows (nominal model), or a navigation or thrust error.
    """

    def __init__(self, run: ClosedLoopRun):
        scenario = run.scenario
        model = MeasurementModel.from_scenario(scenario)
        if not scenario.mpc.predict_shadow:
            model = model.blind_to_shadow()
        p, w = scenario.mpc, scenario.estimator.process_noise_km2
        # One stage: P_pred(1|i) is the program's Gamma_1, the same HorizonCovariance its cost evaluates.
        horizon = HorizonCovariance(model, w, 1, scenario.time_step_s, p.smoothing, p.visibility_update)
        steps = len(run.times_s)
        blocks = run.covariance_km2.reshape(steps, -1, 3, 3)
        rotation = model.target.step_rotation(scenario.time_step_s) if model.target.tumbling else None
        self.min_eigenvalue = np.empty((steps - 1, model.num_points))
        self.tolerance = np.empty_like(self.min_eigenvalue)
        self.plan_gap_km = np.abs(run.planned_states[:-1, 1, :3] - run.states[1:, :3]).max(axis=1)
        for i in range(steps - 1):
            horizon.set_start(run.times_s[i], blocks[i])
            # At x(t_{i+1}) itself, where the sensor measured: the plan's alpha_1 differs from it by plan_gap_km.
            predicted = horizon.evaluate(run.states[i + 1, :3]).blocks[1]
            self.min_eigenvalue[i] = np.linalg.eigvalsh(predicted - blocks[i + 1])[:, 0]
            prior = predict(blocks[i], w, rotation)
            self.tolerance[i] = ROUNDING_ULPS * np.finfo(float).eps * np.linalg.eigvalsh(prior)[:, -1]

    @property
    def holds(self) -> np.ndarray:
        """(M-1, a) booleans: P_pred(1|i) >= P(t_{i+1}) to the rounding tolerance."""
        return self.min_eigenvalue >= -self.tolerance
