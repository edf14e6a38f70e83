"""The camera that sees the target's points: measurements, their noise covariance and visibility flags."""

import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.systems.framework import LeafSystem, ValueProducer

from drake_inspect.estimation.kalman import blocks_to_vector
from drake_inspect.sampling import Stream, sample_generator, sample_index
from drake_inspect.sensing.model import MeasurementModel
from drake_inspect.validation import require_positive, require_probability


class TargetPointSensor(LeafSystem):
    """Noisy direct measurements of the target's visible points, with their noise covariance.

    .. pydrake_system::

        name: TargetPointSensor
        input_ports:
        - agent_state
        output_ports:
        - measurement
        - noise_covariance
        - visible
        - true_points

    y_j = theta_j + v_j, v_j ~ N(0, V_j(x, t)), with V_j and the visibility
    gates from the :class:`~drake_inspect.sensing.model.MeasurementModel`
    (eq. 16 for the paper's isotropic model: V_j = (zeta |r|^2 + eps) I).
    theta_j(t_i) = R(t_i) p_j, the target's points turned by its attitude
    (fixed for the paper's rigid target), plus, if ``point_random_walk_km2``
    = q > 0, a random walk theta(t_i) = theta(t_{i-1}) + w_i, w_i ~ N(0, q I)
    (eq. 12).  The noise is drawn once per sample period and held: sample
    i = floor(t / dt) uses a generator seeded with (noise_seed, i), so runs are
    reproducible and independent of how often or in what order the output is
    evaluated; v_j = L_j n_j with L_j the Cholesky factor of V_j.

    ``visible`` holds one flag per point, 1 measured, 0 not: the model's hard
    gates at x(t) and t_i, AND the dropout (with probability p the whole
    sample i is lost, every point at once, drawn from (dropout_seed, i) on
    its own stream).  ``noise_covariance`` holds V_j (9a, km^2, each block
    row-major), for every point, visible or not.  ``true_points`` holds
    theta(t_i) (3a, km), the truth an estimate is compared with.  theta(t_i)
    and V_j are computed once per sample into two cache entries of the
    Context (theta on time alone, V_j on theta and the agent's state), which
    every output reads.

    Args:
        model: the measurement model (noise, gates, sun, target), e.g.
            ``MeasurementModel.from_scenario(scenario)``.
        sample_period_s: dt, s.
        dropout_probability: p, probability that a sample is lost, in [0, 1].
        dropout_seed: seed of the dropout draws.
    """

    def __init__(
        self,
        model: MeasurementModel,
        sample_period_s: float = 60.0,
        dropout_probability: float = 0.0,
        dropout_seed: int = 0,
    ):
        super().__init__()
        if not isinstance(model, MeasurementModel):
            raise ValueError(f"model must be a MeasurementModel (MeasurementModel.from_scenario), got {model!r}")
        self._model = model
        self._params = self._model.sensor
        require_positive("sample_period_s", sample_period_s)
        require_probability("dropout_probability", dropout_probability)
        self._period = float(sample_period_s)
        self._dropout_probability = float(dropout_probability)
        self._dropout_seed = int(dropout_seed)
        a = self._model.num_points
        # Memo of the truth's random walk, theta(t_i) - R(t_i) p for i = 0, 1, ...: a pure
        # function of (noise_seed, i), extended on demand, so it needs no Context state.
        self._walk = [np.zeros(3 * a)]
        self._agent_state_port = self.DeclareVectorInputPort(name="agent_state", size=6)
        # theta(t_i) depends on time alone, so true_points needs no agent state (no feedthrough).
        self._true_points_cache = self.DeclareCacheEntry(
            "true points theta(t_i), (3a,) km",
            ValueProducer(allocate=AbstractValue.Make(np.zeros(3 * a)).Clone, calc=self._calc_true_points_cache),
            {self.time_ticket()},
        )
        self._noise_blocks_cache = self.DeclareCacheEntry(
            "noise covariance blocks V_j(x, t_i), (a, 3, 3) km^2",
            ValueProducer(allocate=AbstractValue.Make(np.zeros((a, 3, 3))).Clone, calc=self._calc_noise_blocks_cache),
            {self._true_points_cache.ticket(), self.input_port_ticket(self._agent_state_port.get_index())},
        )
        self._measurement_port = self.DeclareVectorOutputPort(
            name="measurement",
            size=3 * a,
            calc=self._calc_measurement,
            prerequisites_of_calc={
                self.time_ticket(),
                self._true_points_cache.ticket(),
                self._noise_blocks_cache.ticket(),
            },
        )
        self._noise_covariance_port = self.DeclareVectorOutputPort(
            name="noise_covariance",
            size=9 * a,
            calc=self._calc_noise_covariance,
            prerequisites_of_calc={self._noise_blocks_cache.ticket()},
        )
        self._visible_port = self.DeclareVectorOutputPort(name="visible", size=a, calc=self._calc_visible)
        self._true_points_port = self.DeclareVectorOutputPort(
            name="true_points",
            size=3 * a,
            calc=self._calc_true_points,
            prerequisites_of_calc={self._true_points_cache.ticket()},
        )

    @property
    def model(self) -> MeasurementModel:
        return self._model

    @property
    def points_km(self) -> np.ndarray:
        """The points at t_0, (a, 3) km, LVLH."""
        return self._model.target.points_km(0.0)

    def get_agent_state_input_port(self):
        return self._agent_state_port

    def get_measurement_output_port(self):
        return self._measurement_port

    def get_noise_covariance_output_port(self):
        return self._noise_covariance_port

    def get_visible_output_port(self):
        return self._visible_port

    def get_true_points_output_port(self):
        return self._true_points_port

    def sample_index(self, time_s: float) -> int:
        return sample_index(time_s, self._period)

    def sample_time(self, index: int) -> float:
        """t_i = i dt, s."""
        return index * self._period

    def noise_sample(self, index: int) -> np.ndarray:
        """Standard-normal noise of sample ``index``, shape (a*3,)."""
        generator = sample_generator(self._params.noise_seed, index, Stream.MEASUREMENT_NOISE)
        return generator.standard_normal(3 * self._model.num_points)

    def dropout(self, index: int) -> np.ndarray:
        """Dropout flags of sample ``index``, (a,): all 1, or all 0 where the sample is lost."""
        lost = False
        if self._dropout_probability > 0:
            generator = sample_generator(self._dropout_seed, index, Stream.DROPOUT)
            lost = generator.random() < self._dropout_probability
        return np.full(self._model.num_points, 0.0 if lost else 1.0)

    def visible(self, index: int, position_km=None) -> np.ndarray:
        """Flags of sample ``index`` (a,): the dropout AND, given the agent's position (km), the model's gates."""
        flags = self.dropout(index)
        if position_km is not None:
            flags = flags * self._model.visible(position_km, self.sample_time(index))
        return flags

    def true_points(self, index: int) -> np.ndarray:
        """theta(t_i) of sample ``index``, (a*3,) km."""
        points = self._model.target.points_km(self.sample_time(index)).reshape(-1)
        q = self._params.point_random_walk_km2
        if q > 0:
            while len(self._walk) <= index:
                step = sample_generator(self._params.noise_seed, len(self._walk), Stream.POINT_RANDOM_WALK)
                self._walk.append(self._walk[-1] + np.sqrt(q) * step.standard_normal(points.size))
            return points + self._walk[index]
        return points

    def noise_covariance(self, index: int, position_km) -> np.ndarray:
        """V_j of sample ``index`` at the agent's position (km): (a, 3, 3) km^2."""
        return self._model.noise_covariance(position_km, self.true_points(index).reshape(-1, 3))

    def _position(self, context) -> np.ndarray:
        return self._agent_state_port.Eval(context)[:3]

    def _calc_true_points_cache(self, context, value) -> None:
        value.set_value(self.true_points(self.sample_index(context.get_time())))

    def _calc_noise_blocks_cache(self, context, value) -> None:
        points_km = self._true_points_cache.Eval(context).reshape(-1, 3)
        value.set_value(self._model.noise_covariance(self._position(context), points_km))

    def _calc_noise_covariance(self, context, output):
        output.SetFromVector(blocks_to_vector(self._noise_blocks_cache.Eval(context)))

    def _calc_measurement(self, context, output):
        index = self.sample_index(context.get_time())
        blocks = self._noise_blocks_cache.Eval(context)
        if self._model.isotropic:
            # V_j = v I: L_j = sqrt(v) I, without the factorization.
            noise = np.sqrt(blocks[:, 0, 0]).repeat(3) * self.noise_sample(index)
        else:
            noise = np.einsum("jab,jb->ja", np.linalg.cholesky(blocks), self.noise_sample(index).reshape(-1, 3))
            noise = noise.reshape(-1)
        output.SetFromVector(self._true_points_cache.Eval(context) + noise)

    def _calc_visible(self, context, output):
        # Ungated, the flags depend on time alone (no agent state needed).
        position = self._position(context) if self._model.gated else None
        output.SetFromVector(self.visible(self.sample_index(context.get_time()), position))

    def _calc_true_points(self, context, output):
        output.SetFromVector(self._true_points_cache.Eval(context))
