"""Points of interest on the target and the distance-dependent sensor that sees them."""

import dataclasses
import itertools

import numpy as np
from pydrake.systems.framework import LeafSystem

from drake_inspect.validation import require_non_negative, require_positive, require_positive_int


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

    def validate(self, prefix: str = "sensor") -> None:
        require_positive(f"{prefix}.cube_side_length_km", self.cube_side_length_km)
        require_positive(f"{prefix}.variance_distance_scale", self.variance_distance_scale)
        require_positive(f"{prefix}.min_variance_km2", self.min_variance_km2)
        if isinstance(self.noise_seed, bool) or not isinstance(self.noise_seed, int):
            raise ValueError(f"{prefix}.noise_seed must be an integer, got {self.noise_seed!r}")
        require_non_negative(f"{prefix}.noise_seed", self.noise_seed)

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

    y = theta + v, v ~ N(0, V(x)), V(x) = (zeta |r|^2 + eps) I_3a (eq. 16), with
    theta the points' true LVLH positions (A_theta = I: they do not move).  The
    noise is drawn once per sample period and held: sample i = floor(t / dt)
    uses a generator seeded with (noise_seed, i), so runs are reproducible and
    independent of how often or in what order the output is evaluated.

    Args:
        params: cube size (km), noise model (dimensionless, km^2), seed.
        sample_period_s: dt, s.
        points_km: true point positions (a, 3), km; default the cube corners.
    """

    def __init__(self, params: SensorParams | None = None, sample_period_s: float = 60.0, points_km=None):
        super().__init__()
        self._params = dataclasses.replace(params) if params is not None else SensorParams()
        self._params.validate()
        require_positive("sample_period_s", sample_period_s)
        self._period = float(sample_period_s)
        self._points = (
            cube_corner_points(self._params.cube_side_length_km) if points_km is None else np.array(points_km, float)
        )
        if self._points.ndim != 2 or self._points.shape[1] != 3:
            raise ValueError(f"points_km must have shape (a, 3), got {self._points.shape}")
        size = self._points.size
        self._agent_state_port = self.DeclareVectorInputPort(name="agent_state", size=6)
        self._measurement_port = self.DeclareVectorOutputPort(
            name="measurement", size=size, calc=self._calc_measurement
        )
        self._variance_port = self.DeclareVectorOutputPort(
            name="measurement_variance", size=1, calc=self._calc_variance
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

    def sample_index(self, time_s: float) -> int:
        # The tolerance keeps t_i = i * dt, computed in floating point, in sample i.
        return int(np.floor(time_s / self._period + 1e-9))

    def noise_sample(self, index: int) -> np.ndarray:
        """Standard-normal noise of sample ``index``, shape (a*3,)."""
        generator = np.random.default_rng((self._params.noise_seed, index))
        return generator.standard_normal(self._points.size)

    def _variance(self, context) -> float:
        position = self._agent_state_port.Eval(context)[:3]
        return float(self._params.measurement_variance_km2(position))

    def _calc_variance(self, context, output):
        output.SetAtIndex(0, self._variance(context))

    def _calc_measurement(self, context, output):
        noise = self.noise_sample(self.sample_index(context.get_time()))
        output.SetFromVector(self._points.reshape(-1) + np.sqrt(self._variance(context)) * noise)
