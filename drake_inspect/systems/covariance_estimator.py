"""Linear Kalman filter on the target's points of interest (eqs. 17-21)."""

import dataclasses

import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.systems.framework import BasicVector, LeafSystem, ValueProducer

from drake_inspect.estimation.kalman import blocks_to_vector, joseph_update, predict, vector_to_blocks
from drake_inspect.estimation.params import EstimatorParams
from drake_inspect.sensing.target import Target
from drake_inspect.validation import require_positive


class CovarianceEstimator(LeafSystem):
    """Kalman filter estimating the target's point positions and their covariance.

    .. pydrake_system::

        name: CovarianceEstimator
        input_ports:
        - measurement
        - noise_covariance
        - visible
        output_ports:
        - estimate
        - covariance
        - covariance_trace

    Per point j, every sample period (C = I, eqs. 17-21):

        theta-_i = A_theta theta+_{i-1},  P-_i = A_theta P+_{i-1} A_theta^T + W,
        K_i = P-_i (P-_i + V_i)^-1,
        P+_i = (I - K_i) P-_i (I - K_i)^T + K_i V_i K_i^T   (Joseph form, full 3x3 V_i),
        theta+_i = theta-_i + K_i (y_i - theta-_i),

    with A_theta the target's exact rotation over dt (I for a fixed target)
    and V_i point j's block of the ``noise_covariance`` input (9a, km^2).
    Points whose ``visible`` flag is 0 (hidden by a gate, or a lost sample)
    are not updated: P+_i = P-_i, theta+_i = theta-_i; every point is
    propagated.  The ``visible`` input (a flags, 1 measured, 0 not) may be
    left unconnected, which means every point is measured at every sample.

    Timing follows the paper's loop.  The prior P(t_0) holds at t_0 (no
    measurement then); the first measurement is absorbed at t_1 = dt.  The
    outputs are direct feedthrough: at a sample instant t_i they already hold
    the posterior after the measurement taken at t_i, so a controller updating
    at t_i sees P(t_i), not P(t_{i-1}).  Between samples they hold the last
    posterior.  The periodic update at t_i stores that same posterior.

    Output layouts: ``estimate`` is the a points' positions (3a, km);
    ``covariance`` the a 3x3 blocks, each row-major (9a, km^2, see
    :mod:`drake_inspect.kalman`); ``covariance_trace`` the total trace over
    all points (km^2), the quantity of the terminal constraint.

    Args:
        params: prior covariance per point (km^2) and process noise (km^2).
        sample_period_s: dt, s.
        initial_estimate_km: a priori point positions (a, 3), km; default the
            target's points at t_0.
        target: the target (keyword, required: the scenario's), whose rotation
            over dt is A_theta.
    """

    def __init__(
        self,
        params: EstimatorParams | None = None,
        sample_period_s: float = 60.0,
        initial_estimate_km=None,
        *,
        target: Target,
    ):
        super().__init__()
        self._params = dataclasses.replace(params) if params is not None else EstimatorParams()
        self._params.validate()
        require_positive("sample_period_s", sample_period_s)
        self._period = float(sample_period_s)
        if not isinstance(target, Target):
            raise ValueError(f"target must be a Target, got {target!r}")
        estimate = target.points_km(0.0) if initial_estimate_km is None else np.array(initial_estimate_km, float)
        if estimate.ndim != 2 or estimate.shape[1] != 3:
            raise ValueError(f"initial_estimate_km must have shape (a, 3), got {estimate.shape}")
        self._num_points = estimate.shape[0]
        a = self._num_points
        # A_theta over dt, None for a fixed target (A_theta = I, the paper's filter exactly).
        self._rotation = target.step_rotation(self._period) if target.tumbling else None
        initial_blocks = np.repeat(np.array(self._params.initial_covariance_km2)[None], a, axis=0)
        # State: [estimate (3a), covariance blocks (9a), time of the latest
        # absorbed measurement (s)].  The prior counts as absorbed at t = 0,
        # so the first measurement is due at t_1 = dt.
        self._slices = {"estimate": slice(0, 3 * a), "covariance": slice(3 * a, 12 * a), "time": 12 * a}
        initial_state = np.concatenate([estimate.reshape(-1), blocks_to_vector(initial_blocks), [0.0]])
        self._state_index = self.DeclareDiscreteState(BasicVector(initial_state))
        # Four outputs and the update read the posterior; compute it once per (time, state, input).
        self._posterior_cache = self.DeclareCacheEntry(
            description="posterior",
            value_producer=ValueProducer(
                allocate=AbstractValue.Make(np.zeros_like(initial_state)).Clone, calc=self._calc_posterior
            ),
            prerequisites_of_calc={self.all_sources_ticket()},
        )
        self.DeclarePeriodicDiscreteUpdateEvent(self._period, 0.0, self._update)

        self._measurement_port = self.DeclareVectorInputPort(name="measurement", size=3 * a)
        self._noise_covariance_port = self.DeclareVectorInputPort(name="noise_covariance", size=9 * a)
        self._visible_port = self.DeclareVectorInputPort(name="visible", size=a)
        self._estimate_port = self.DeclareVectorOutputPort(
            name="estimate", size=3 * a, calc=self._posterior_output("estimate")
        )
        self._covariance_port = self.DeclareVectorOutputPort(
            name="covariance", size=9 * a, calc=self._posterior_output("covariance")
        )
        self._trace_port = self.DeclareVectorOutputPort(name="covariance_trace", size=1, calc=self._calc_trace)

    @property
    def num_points(self) -> int:
        return self._num_points

    @property
    def params(self) -> EstimatorParams:
        return dataclasses.replace(self._params)

    def get_measurement_input_port(self):
        return self._measurement_port

    def get_noise_covariance_input_port(self):
        return self._noise_covariance_port

    def get_visible_input_port(self):
        return self._visible_port

    def get_estimate_output_port(self):
        return self._estimate_port

    def get_covariance_output_port(self):
        return self._covariance_port

    def get_covariance_trace_output_port(self):
        return self._trace_port

    def _measurement_due(self, context, stored: np.ndarray) -> bool:
        elapsed = context.get_time() - stored[self._slices["time"]]
        return elapsed >= self._period * (1.0 - 1e-9)

    def _posterior_output(self, part: str):
        entries = self._slices[part]

        def calc(context, output):
            output.SetFromVector(np.atleast_1d(self._posterior_cache.Eval(context)[entries]))

        return calc

    def _calc_posterior(self, context, value) -> None:
        value.set_value(self._posterior(context))

    def _posterior(self, context) -> np.ndarray:
        """The filter state after every measurement due by the context's time."""
        stored = context.get_discrete_state(self._state_index).get_value()
        if not self._measurement_due(context, stored):
            return stored.copy()
        estimate = stored[self._slices["estimate"]].reshape(-1, 3)
        prior = predict(
            vector_to_blocks(stored[self._slices["covariance"]]), self._params.process_noise_km2, self._rotation
        )
        if self._rotation is not None:
            estimate = estimate @ self._rotation.T
        visible = self._visible(context)
        if not visible.any():
            return np.concatenate([estimate.reshape(-1), blocks_to_vector(prior), [context.get_time()]])
        noise = self._noise(context)
        measurement = self._measurement_port.Eval(context).reshape(-1, 3)
        gain, posterior = joseph_update(prior, noise)
        if not visible.all():
            gain = np.where(visible[:, None, None], gain, 0.0)
            posterior = np.where(visible[:, None, None], posterior, prior)
        estimate = estimate + np.einsum("jab,jb->ja", gain, measurement - estimate)
        return np.concatenate([estimate.reshape(-1), blocks_to_vector(posterior), [context.get_time()]])

    def _noise(self, context):
        """V: the scalar v where every block is v I (the paper's kernel, exactly), else the (a, 3, 3) blocks."""
        blocks = vector_to_blocks(self._noise_covariance_port.Eval(context))
        v = float(blocks[0, 0, 0])
        if np.array_equal(blocks, np.broadcast_to(v * np.eye(3), blocks.shape)):
            if not (np.isfinite(v) and v > 0):
                raise RuntimeError(f"CovarianceEstimator: measurement variance must be > 0 km^2, got {v}")
            return v
        if not (np.all(np.isfinite(blocks)) and np.all(np.linalg.eigvalsh(blocks) > 0)):
            raise RuntimeError("CovarianceEstimator: every noise covariance block must be finite and positive definite")
        return blocks

    def _visible(self, context) -> np.ndarray:
        """Which points are measured at this sample: (a,) booleans; all where the port is unconnected."""
        if not self._visible_port.HasValue(context):
            return np.ones(self._num_points, dtype=bool)
        flags = self._visible_port.Eval(context)
        if not np.all((flags == 0) | (flags == 1)):
            raise RuntimeError(f"CovarianceEstimator: visible flags must be 0 or 1, got {flags.tolist()}")
        return flags == 1

    def _update(self, context, discrete_state):
        discrete_state.get_mutable_vector(self._state_index).SetFromVector(self._posterior_cache.Eval(context))

    def _calc_trace(self, context, output):
        blocks = vector_to_blocks(self._posterior_cache.Eval(context)[self._slices["covariance"]])
        output.SetAtIndex(0, float(np.trace(blocks, axis1=1, axis2=2).sum()))
