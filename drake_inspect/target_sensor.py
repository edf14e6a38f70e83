"""Points of interest on the target and the distance-dependent sensor that sees them."""

import dataclasses
import itertools

import numpy as np
from pydrake.systems.framework import LeafSystem

from drake_inspect.sampling import Stream, sample_generator, sample_index
from drake_inspect.validation import (
    require_non_negative,
    require_non_negative_int,
    require_positive,
    require_positive_int,
    require_probability,
)


@dataclasses.dataclass
class SensorParams:
    """Target geometry and measurement noise model (Table 1, eq. 16)."""

    # d, km: side of the cube whose corners are the points of interest (1 m).
    cube_side_length_km: float = 1e-3
    # zeta, dimensionless (km^2 of variance per km^2 of distance): V = (zeta |r|^2 + eps) I.
    variance_distance_scale: float = 1e-5
    # eps, km^2: measurement variance at zero distance, the floor of V.
    min_variance_km2: float = 1e-8
    # Seed of the measurement noise; sample i uses a generator seeded by (seed, i).
    noise_seed: int = 0
    # q, km^2 per step: each coordinate of each true point takes a random walk
    # theta(t_i) = theta(t_{i-1}) + w_i, w_i ~ N(0, q I) (eq. 12 with A_theta = I);
    # 0 is the paper's rigid target.  q = estimator.process_noise_km2 makes the
    # filter's W the truth's.  Drawn from noise_seed, on its own stream.
    point_random_walk_km2: float = 0.0

    def validate(self, prefix: str = "sensor") -> None:
        require_positive(f"{prefix}.cube_side_length_km", self.cube_side_length_km)
        # zeta = 0 is a range-independent sensor; eps > 0 keeps V, and so every update, regular.
        require_non_negative(f"{prefix}.variance_distance_scale", self.variance_distance_scale)
        require_positive(f"{prefix}.min_variance_km2", self.min_variance_km2)
        require_non_negative_int(f"{prefix}.noise_seed", self.noise_seed)
        require_non_negative(f"{prefix}.point_random_walk_km2", self.point_random_walk_km2)

    def measurement_variance_km2(self, position_km: np.ndarray) -> np.ndarray:
        """v(x) = zeta |r|^2 + eps, km^2 (eq. 16), for a position or each row of positions (..., 3), km."""
        position = np.asarray(position_km, dtype=float)
        return self.variance_distance_scale * np.sum(position * position, axis=-1) + self.min_variance_km2


def cube_corner_points(side_length_km: float) -> np.ndarray:
    """The 8 corners of a cube centred on the target, (8, 3) in km, LVLH."""
    half = 0.5 * side_length_km
    return np.array(list(itertools.product((-half, half), repeat=3)))


def cube_face_points(side_length_km: float, count: int) -> np.ndarray:
    """``count`` points spread over the faces of the cube centred on the target, (count, 3) in km, LVLH.

    Directions of a Fibonacci lattice on the unit sphere (near-uniform for any
    count), each pushed out radially onto the cube's surface.  Deterministic.
    """
    require_positive("side_length_km", side_length_km)
    require_positive_int("count", count)
    index = np.arange(count) + 0.5
    z = 1.0 - 2.0 * index / count
    azimuth = np.pi * (3.0 - np.sqrt(5.0)) * index
    ring = np.sqrt(1.0 - z**2)
    directions = np.column_stack([ring * np.cos(azimuth), ring * np.sin(azimuth), z])
    return 0.5 * side_length_km * directions / np.abs(directions).max(axis=1, keepdims=True)


class TargetPointSensor(LeafSystem):
    """Noisy direct measurements of the target's points, noise growing with distance.

    .. pydrake_system::

        name: TargetPointSensor
        input_ports:
        - agent_state
        output_ports:
        - measurement
        - measurement_variance
        - visible
        - true_points

    y = theta + v, v ~ N(0, V(x)), V(x) = (zeta |r|^2 + eps) I_3a (eq. 16), with
    theta the points' true LVLH positions: fixed (A_theta = I, W = 0, the
    paper's rigid target) unless ``point_random_walk_km2`` = q > 0, when
    theta(t_i) = theta(t_{i-1}) + w_i, w_i ~ N(0, q I_3a) (eq. 12).  The noise
    is drawn once per sample period and held: sample i = floor(t / dt) uses a
    generator seeded with (noise_seed, i), so runs are reproducible and
    independent of how often or in what order the output is evaluated.

    Measurement dropout: with probability p the whole sample i is lost (every
    point at once, so all points keep one covariance history); ``visible``
    holds one flag per point, 1 measured, 0 not, drawn from (dropout_seed, i)
    on its own stream.  ``true_points`` holds theta(t_i) (3a, km), the truth an
    estimate is compared with.

    Args:
        params: cube size (km), noise model (dimensionless, km^2), seed,
            random walk of the truth (km^2 per step).
        sample_period_s: dt, s.
        points_km: true point positions at t_0 (a, 3), km; default the cube corners.
        dropout_probability: p, probability that a sample is lost, in [0, 1].
        dropout_seed: seed of the dropout draws.
    """

    def __init__(
        self,
        params: SensorParams | None = None,
        sample_period_s: float = 60.0,
        points_km=None,
        dropout_probability: float = 0.0,
        dropout_seed: int = 0,
    ):
        super().__init__()
        self._params = dataclasses.replace(params) if params is not None else SensorParams()
        self._params.validate()
        require_positive("sample_period_s", sample_period_s)
        require_probability("dropout_probability", dropout_probability)
        self._period = float(sample_period_s)
        self._dropout_probability = float(dropout_probability)
        self._dropout_seed = int(dropout_seed)
        self._points = (
            cube_corner_points(self._params.cube_side_length_km) if points_km is None else np.array(points_km, float)
        )
        if self._points.ndim != 2 or self._points.shape[1] != 3:
            raise ValueError(f"points_km must have shape (a, 3), got {self._points.shape}")
        # Memo of the truth's random walk, theta(t_i) - theta(t_0) for i = 0, 1, ...: a pure
        # function of (noise_seed, i), extended on demand, so it needs no Context state.
        self._walk = [np.zeros(self._points.size)]
        size = self._points.size
        self._agent_state_port = self.DeclareVectorInputPort(name="agent_state", size=6)
        self._measurement_port = self.DeclareVectorOutputPort(
            name="measurement", size=size, calc=self._calc_measurement
        )
        self._variance_port = self.DeclareVectorOutputPort(
            name="measurement_variance", size=1, calc=self._calc_variance
        )
        self._visible_port = self.DeclareVectorOutputPort(
            name="visible", size=len(self._points), calc=self._calc_visible, prerequisites_of_calc={self.time_ticket()}
        )
        self._true_points_port = self.DeclareVectorOutputPort(
            name="true_points", size=size, calc=self._calc_true_points, prerequisites_of_calc={self.time_ticket()}
        )

    @property
    def points_km(self) -> np.ndarray:
        return self._points.copy()

    def get_agent_state_input_port(self):
        return self._agent_state_port

    def get_measurement_output_port(self):
        return self._measurement_port

    def get_measurement_variance_output_port(self):
        return self._variance_port

    def get_visible_output_port(self):
        return self._visible_port

    def get_true_points_output_port(self):
        return self._true_points_port

    def sample_index(self, time_s: float) -> int:
        return sample_index(time_s, self._period)

    def noise_sample(self, index: int) -> np.ndarray:
        """Standard-normal noise of sample ``index``, shape (a*3,)."""
        generator = sample_generator(self._params.noise_seed, index, Stream.MEASUREMENT_NOISE)
        return generator.standard_normal(self._points.size)

    def visible(self, index: int) -> np.ndarray:
        """Flags of sample ``index``, (a,): all 1, or all 0 where the sample is lost."""
        lost = False
        if self._dropout_probability > 0:
            generator = sample_generator(self._dropout_seed, index, Stream.DROPOUT)
            lost = generator.random() < self._dropout_probability
        return np.full(len(self._points), 0.0 if lost else 1.0)

    def true_points(self, index: int) -> np.ndarray:
        """theta(t_i) of sample ``index``, (a*3,) km."""
        q = self._params.point_random_walk_km2
        if q > 0:
            while len(self._walk) <= index:
                step = sample_generator(self._params.noise_seed, len(self._walk), Stream.POINT_RANDOM_WALK)
                self._walk.append(self._walk[-1] + np.sqrt(q) * step.standard_normal(self._points.size))
            return self._points.reshape(-1) + self._walk[index]
        return self._points.reshape(-1).copy()

    def _variance(self, context) -> float:
        position = self._agent_state_port.Eval(context)[:3]
        return float(self._params.measurement_variance_km2(position))

    def _calc_variance(self, context, output):
        output.SetAtIndex(0, self._variance(context))

    def _calc_measurement(self, context, output):
        index = self.sample_index(context.get_time())
        output.SetFromVector(self.true_points(index) + np.sqrt(self._variance(context)) * self.noise_sample(index))

    def _calc_visible(self, context, output):
        output.SetFromVector(self.visible(self.sample_index(context.get_time())))

    def _calc_true_points(self, context, output):
        output.SetFromVector(self.true_points(self.sample_index(context.get_time())))
