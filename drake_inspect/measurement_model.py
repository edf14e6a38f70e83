"""The measurement model, written once: visibility gates and per-point noise covariance.

Every consumer calls :class:`MeasurementModel`: the sensor (truth and flags),
the estimator (through the sensor's ports), the MPC's prediction, its guesses,
the recovery program, :class:`~drake_inspect.mpc_program.ConstraintCheck`,
the literal transcription and the plots.  For point j at p_j and the agent at
r (LVLH, km): l_j = r - p_j, rho_j = |l_j|, u_j = l_j / rho_j; the camera's
boresight b = -r / |r|; the sun s(t) = [cos(beta) cos(theta), -cos(beta)
sin(theta), sin(beta)], theta = theta_0 + n t.

Noise (``sensor.noise_model``, :data:`NOISE_MODELS`):

* ``isotropic`` (eq. 16): V_j = (zeta |r|^2 + eps) I;
* ``range_bearing``: V_j = sigma_r^2 u_j u_j^T + sigma_c^2 (I - u_j u_j^T),
  sigma_r^2 = zeta_r rho_j^2 + eps, sigma_c^2 = zeta_c rho_j^2 + eps.

Gates, each a margin m that passes iff m > 0, each switchable:
self-occlusion per incident face f, m = n_f . u_j - cos(theta_view);
illumination per face, m = n_f . s - cos(theta_sun); field of view,
m = b . (-u_j) - cos(theta_fov); sun exclusion, m = cos(theta_excl) - b . s.
Point j is visible iff one of its faces passes all its face gates that are on,
and the field-of-view and exclusion gates pass.  The MPC's smooth weight
replaces each gate by sig(m / delta): a face's weight is the product of its
gates', gamma_j = (1 - prod_f (1 - face_f)) sig(m_fov / delta) sig(m_excl / delta).
"""

import dataclasses
from typing import NamedTuple

import numpy as np

from drake_inspect.hcw_plant import HcwPlantParams
from drake_inspect.target import Target
from drake_inspect.validation import (
    require_choice,
    require_finite,
    require_non_negative,
    require_non_negative_int,
    require_positive,
)


def squared_norm(vector):
    """x^2 + y^2 + z^2 of the last axis: floats (..., 3) or a symbolic 3-vector."""
    if vector.dtype == object:
        # Entry by entry: numpy ufuncs on object arrays would report stale floating-point flags.
        return vector[0] * vector[0] + vector[1] * vector[1] + vector[2] * vector[2]
    return vector[..., 0] * vector[..., 0] + vector[..., 1] * vector[..., 1] + vector[..., 2] * vector[..., 2]


def _isotropic(model: "MeasurementModel", position_km, relative_km) -> np.ndarray:
    blocks = np.asarray(model.isotropic_variance(position_km))[..., None, None, None] * np.eye(3)
    return np.broadcast_to(blocks, relative_km.shape[:-1] + (3, 3)).copy()


def _range_bearing(model: "MeasurementModel", position_km, relative_km) -> np.ndarray:
    params = model.sensor
    squared = squared_norm(relative_km)
    along = relative_km[..., :, None] * relative_km[..., None, :] / squared[..., None, None]
    range_variance = params.range_variance_scale * squared + params.min_variance_km2
    cross_variance = params.cross_range_variance_scale * squared + params.min_variance_km2
    return range_variance[..., None, None] * along + cross_variance[..., None, None] * (np.eye(3) - along)


def _isotropic_gradient(model: "MeasurementModel", position_km, relative_km) -> np.ndarray:
    # d/dr_i of v(r) I, from the model's own v by central differences of its quadratic (exact for eq. 16).
    position = np.asarray(position_km, dtype=float)
    step = 1e-3 * np.maximum(np.sqrt(squared_norm(position)), 1e-6)[..., None, None]
    offsets = step * np.eye(3)
    slope = (
        model.isotropic_variance(position[..., None, :] + offsets)
        - model.isotropic_variance(position[..., None, :] - offsets)
    ) / (2 * step[..., 0])
    blocks = np.eye(3)[:, :, None] * slope[..., None, None, :]
    return np.broadcast_to(blocks[..., None, :, :, :], relative_km.shape[:-1] + (3, 3, 3)).copy()


def _range_bearing_gradient(model: "MeasurementModel", position_km, relative_km) -> np.ndarray:
    params = model.sensor
    squared = squared_norm(relative_km)
    rho = np.sqrt(squared)
    u = relative_km / rho[..., None]
    along = u[..., :, None] * u[..., None, :]
    range_variance = params.range_variance_scale * squared + params.min_variance_km2
    cross_variance = params.cross_range_variance_scale * squared + params.min_variance_km2
    # V = sigma_c^2 I + (sigma_r^2 - sigma_c^2) u u^T; d sigma^2/dr = 2 zeta l; du/dr_i = (e_i - u u_i) / rho.
    du = (np.eye(3) - along) / rho[..., None, None]  # (..., a, 3 component, 3 i)
    d_along = np.einsum("...ai,...b->...abi", du, u) + np.einsum("...a,...bi->...abi", u, du)
    d_range = 2 * params.range_variance_scale * relative_km
    d_cross = 2 * params.cross_range_variance_scale * relative_km
    return (
        np.eye(3)[:, :, None] * d_cross[..., None, None, :]
        + along[..., None] * (d_range - d_cross)[..., None, None, :]
        + (range_variance - cross_variance)[..., None, None, None] * d_along
    )


#: sensor.noise_model -> (V_j, dV_j/dr) on (a, 3) relative positions l_j: a new model is one entry.
NOISE_MODELS = {
    "isotropic": (_isotropic, _isotropic_gradient),
    "range_bearing": (_range_bearing, _range_bearing_gradient),
}


@dataclasses.dataclass
class SensorParams:
    """The camera: noise model, visibility gates, the sun, and the seeds of its draws."""

    # d, km: side of the cube whose points are inspected (1 m).
    cube_side_length_km: float = 1e-3
    # "isotropic" (eq. 16, the paper) or "range_bearing".
    noise_model: str = "isotropic"
    # zeta, dimensionless (km^2 of variance per km^2 of distance): isotropic V = (zeta |r|^2 + eps) I.
    variance_distance_scale: float = 1e-5
    # eps, km^2: variance floor of every noise model.
    min_variance_km2: float = 1e-8
    # zeta_r, dimensionless: range_bearing sigma_r^2 = zeta_r rho^2 + eps along the line of sight.
    range_variance_scale: float = 1e-3
    # zeta_c, dimensionless: range_bearing sigma_c^2 = zeta_c rho^2 + eps across it.
    cross_range_variance_scale: float = 1e-5
    # Self-occlusion gate: a face is seen iff n_f . u_j > cos(theta_view).
    self_occlusion: bool = False
    # theta_view, deg: maximum emission angle.
    max_emission_angle_deg: float = 60.0
    # Illumination gate: a face is lit iff n_f . s > cos(theta_sun).
    illumination: bool = False
    # theta_sun, deg: maximum sun incidence angle.
    max_sun_incidence_deg: float = 60.0
    # Field-of-view gate: b . (-u_j) > cos(theta_fov), b = -r/|r| the boresight.
    field_of_view: bool = False
    # theta_fov, deg: half-angle of the field of view.
    field_of_view_half_angle_deg: float = 15.0
    # Sun-exclusion gate (whole camera): b . s < cos(theta_excl).
    sun_exclusion: bool = False
    # theta_excl, deg: the sun must stay this far off the boresight.
    sun_exclusion_angle_deg: float = 30.0
    # theta_0, deg: the sun's LVLH azimuth at t = 0 (theta = theta_0 + n t).
    sun_initial_angle_deg: float = 0.0
    # beta, deg: the sun's elevation above the orbit plane.
    sun_elevation_deg: float = 0.0
    # Seed of the measurement noise; sample i uses a generator seeded by (seed, i).
    noise_seed: int = 0
    # q, km^2 per step: each coordinate of each true point takes a random walk
    # theta(t_i) = theta(t_{i-1}) + w_i, w_i ~ N(0, q I) (eq. 12); 0 is the paper's
    # rigid target.  Drawn from noise_seed, on its own stream.
    point_random_walk_km2: float = 0.0

    def validate(self, prefix: str = "sensor") -> None:
        require_positive(f"{prefix}.cube_side_length_km", self.cube_side_length_km)
        require_choice(f"{prefix}.noise_model", self.noise_model, list(NOISE_MODELS))
        # zeta = 0 is a range-independent sensor; eps > 0 keeps V, and so every update, regular.
        require_non_negative(f"{prefix}.variance_distance_scale", self.variance_distance_scale)
        require_positive(f"{prefix}.min_variance_km2", self.min_variance_km2)
        require_non_negative(f"{prefix}.range_variance_scale", self.range_variance_scale)
        require_non_negative(f"{prefix}.cross_range_variance_scale", self.cross_range_variance_scale)
        for name in ("max_emission_angle_deg", "max_sun_incidence_deg", "field_of_view_half_angle_deg"):
            value = getattr(self, name)
            require_finite(f"{prefix}.{name}", value)
            if not 0 < value < 180:
                raise ValueError(f"{prefix}.{name} must be in (0, 180) deg, got {value!r}")
        require_finite(f"{prefix}.sun_exclusion_angle_deg", self.sun_exclusion_angle_deg)
        if not 0 <= self.sun_exclusion_angle_deg < 180:
            raise ValueError(
                f"{prefix}.sun_exclusion_angle_deg must be in [0, 180) deg, got {self.sun_exclusion_angle_deg!r}"
            )
        require_finite(f"{prefix}.sun_initial_angle_deg", self.sun_initial_angle_deg)
        require_finite(f"{prefix}.sun_elevation_deg", self.sun_elevation_deg)
        if not -90 <= self.sun_elevation_deg <= 90:
            raise ValueError(f"{prefix}.sun_elevation_deg must be in [-90, 90] deg, got {self.sun_elevation_deg!r}")
        require_non_negative_int(f"{prefix}.noise_seed", self.noise_seed)
        require_non_negative(f"{prefix}.point_random_walk_km2", self.point_random_walk_km2)

    @property
    def gates(self) -> dict[str, bool]:
        """Which gates are on, by name."""
        return {
            "self_occlusion": self.self_occlusion,
            "illumination": self.illumination,
            "field_of_view": self.field_of_view,
            "sun_exclusion": self.sun_exclusion,
        }


class Geometry(NamedTuple):
    """The target's pose and the sun at one instant, LVLH."""

    points: np.ndarray  # (a, 3) km
    normals: np.ndarray  # (a, F, 3) unit incident-face normals
    sun: np.ndarray  # (3,) unit


def logistic(z):
    """sig(z) = 1 / (1 + e^-z), without overflow for large |z|."""
    z = np.asarray(z, dtype=float)
    e = np.exp(-np.abs(z))
    return np.where(z >= 0, 1.0 / (1.0 + e), e / (1.0 + e))


class MeasurementModel:
    """The one owner of the measurement model: gates, noise covariance, the sun and the target.

    Args:
        sensor: noise model (dimensionless scales, eps km^2), gates (deg), sun (deg).
        target: points, incident-face normals and attitude; default the cube's corners, fixed.
        mean_motion_rad_s: n of the sun's apparent motion theta = theta_0 + n t, rad/s.
    """

    def __init__(
        self, sensor: SensorParams | None = None, target: Target | None = None, mean_motion_rad_s: float | None = None
    ):
        self.sensor = dataclasses.replace(sensor) if sensor is not None else SensorParams()
        self.sensor.validate()
        self.target = target if target is not None else Target(self.sensor.cube_side_length_km)
        self.mean_motion_rad_s = HcwPlantParams().mean_motion_rad_s if mean_motion_rad_s is None else mean_motion_rad_s
        p = self.sensor
        self._cos_view = np.cos(np.deg2rad(p.max_emission_angle_deg))
        self._cos_sun = np.cos(np.deg2rad(p.max_sun_incidence_deg))
        self._cos_fov = np.cos(np.deg2rad(p.field_of_view_half_angle_deg))
        self._cos_exclusion = np.cos(np.deg2rad(p.sun_exclusion_angle_deg))
        self._noise, self._noise_gradient = NOISE_MODELS[p.noise_model]
        self._face_mask = self.target.face_mask

    @classmethod
    def from_scenario(cls, scenario) -> "MeasurementModel":
        """The model of a :class:`~drake_inspect.scenario.Scenario` (sensor, target, orbit)."""
        target = Target(scenario.sensor.cube_side_length_km, scenario.target)
        return cls(scenario.sensor, target, scenario.plant.mean_motion_rad_s)

    @staticmethod
    def of(sensor: "SensorParams | MeasurementModel | None") -> "MeasurementModel":
        """``sensor`` if it is a model; else the model of these sensor parameters on the default target."""
        return sensor if isinstance(sensor, MeasurementModel) else MeasurementModel(sensor)

    # ------------------------------------------------------------- capability
    @property
    def isotropic(self) -> bool:
        """V_j = v(r) I, the same for every point."""
        return self.sensor.noise_model == "isotropic"

    @property
    def gated(self) -> bool:
        return any(self.sensor.gates.values())

    @property
    def channels_exact(self) -> bool:
        """The MPC's eigenvalue channels are exact: isotropic noise, every gate off, a fixed target."""
        return self.isotropic and not self.gated and not self.target.tumbling

    @property
    def num_points(self) -> int:
        return self.target.num_points

    # ---------------------------------------------------------------- noise
    def isotropic_variance(self, position_km):
        """v = zeta |r|^2 + eps (eq. 16), km^2, for positions (..., 3) in km, floats or a symbolic 3-vector."""
        # Eq. 16, the only place it is written.
        p = self.sensor
        return p.variance_distance_scale * squared_norm(np.asarray(position_km)) + p.min_variance_km2

    def distance_for_variance(self, variance_km2: float) -> float:
        """The distance |r| (km) at which the isotropic v reaches ``variance_km2``: inf or 0 where none does."""
        p = self.sensor
        slack = variance_km2 - p.min_variance_km2
        if p.variance_distance_scale > 0:
            return float(np.sqrt(max(slack, 0.0) / p.variance_distance_scale))
        return np.inf if slack > 0 else 0.0

    def noise_covariance(self, position_km, points_km) -> np.ndarray:
        """V_j per point, (..., a, 3, 3) km^2, for agent positions (..., 3) and points (..., a, 3), km."""
        position = np.asarray(position_km, dtype=float)
        relative = position[..., None, :] - np.asarray(points_km, dtype=float)
        return self._noise(self, position, relative)

    # ----------------------------------------------------------------- gates
    def sun_direction(self, time_s) -> np.ndarray:
        """s(t), unit LVLH vector(s), (..., 3)."""
        p = self.sensor
        theta = np.deg2rad(p.sun_initial_angle_deg) + self.mean_motion_rad_s * np.asarray(time_s, dtype=float)
        beta = np.deg2rad(p.sun_elevation_deg)
        return np.stack(
            [np.cos(beta) * np.cos(theta), -np.cos(beta) * np.sin(theta), np.full_like(theta, np.sin(beta))], -1
        )

    def geometry(self, time_s: float) -> Geometry:
        """The target's points and normals and the sun at t: what the gates need besides r."""
        return Geometry(self.target.points_km(time_s), self.target.normals(time_s), self.sun_direction(time_s))

    def geometries(self, times_s) -> Geometry:
        """:meth:`geometry` at each of ``times_s`` (T,), stacked: points (T, a, 3), normals (T, a, F, 3), sun (T, 3)."""
        stages = [self.geometry(float(t)) for t in np.asarray(times_s, dtype=float).reshape(-1)]
        return Geometry(*(np.stack(field) for field in zip(*stages)))

    def margins(self, position_km, time_s: float, geometry: "Geometry | None" = None) -> dict[str, np.ndarray]:
        """Every gate's margin at agent position r (3,) km and time t (s), on or off.

        Keys: self_occlusion and illumination (a, F) per incident face,
        field_of_view (a,), sun_exclusion (scalar).  A gate passes iff its margin > 0.
        ``geometry`` (:meth:`geometry` of the same t) saves recomputing the target's pose.
        """
        return self._margins(position_km, self.geometry(time_s) if geometry is None else geometry)[0]

    def _margins(self, position_km, geometry: "Geometry"):
        # The margins and their gradients with respect to r (1/km): the one place the gates are written.
        # Batched: r (..., 3) with a geometry of leading shape (...) (points (..., a, 3)).
        r = np.asarray(position_km, dtype=float)
        distance = np.sqrt(squared_norm(r))
        # NaN positions (a failed solve) pass through as NaN margins, which no check accepts.
        if np.any(distance == 0):
            raise ValueError("the measurement model's gates are undefined at the target's centre (r = 0)")
        relative = r[..., None, :] - geometry.points
        rho = np.sqrt(squared_norm(relative))
        u = relative / rho[..., None]
        boresight = -r / distance[..., None]
        # du_j/dr = (I - u_j u_j^T) / rho_j, db/dr = -(I - b b^T) / |r|.
        du = (np.eye(3) - u[..., :, None] * u[..., None, :]) / rho[..., None, None]
        db = -(np.eye(3) - boresight[..., :, None] * boresight[..., None, :]) / distance[..., None, None]
        normals, sun = geometry.normals, geometry.sun
        margins = {
            "self_occlusion": np.einsum("...jfa,...ja->...jf", normals, u) - self._cos_view,
            "illumination": np.einsum("...jfa,...a->...jf", normals, sun) - self._cos_sun,
            "field_of_view": -np.einsum("...ja,...a->...j", u, boresight) - self._cos_fov,
            "sun_exclusion": self._cos_exclusion - np.einsum("...a,...a->...", boresight, sun),
        }
        gradients = {
            "self_occlusion": np.einsum("...jfa,...jab->...jfb", normals, du),
            "illumination": np.zeros(normals.shape),
            "field_of_view": -np.einsum("...ja,...ab->...jb", u, db) - np.einsum("...a,...jab->...jb", boresight, du),
            "sun_exclusion": -np.einsum("...a,...ab->...b", sun, db),
        }
        return margins, gradients

    def visible(self, position_km, time_s: float) -> np.ndarray:
        """Hard gates: which points the camera sees, (a,) booleans (all where every gate is off)."""
        if not self.gated:
            return np.ones(self.num_points, dtype=bool)
        return self._combine(self.margins(position_km, time_s), lambda m: m > 0) > 0.5

    def visibility_weight(self, position_km, time_s: float, smoothing: float) -> np.ndarray:
        """The MPC's smooth gamma_j in [0, 1], (a,): each gate sig(m / delta), delta = ``smoothing``."""
        if not self.gated:
            return np.ones(self.num_points)
        return self._combine(self.margins(position_km, time_s), lambda m: logistic(m / smoothing))

    def visibility_weight_gradient(
        self, position_km, geometry: "Geometry", smoothing: float
    ) -> tuple[np.ndarray, np.ndarray]:
        """(gamma_j, d gamma_j / dr): the smooth weights (..., a) and their gradients (..., a, 3) in 1/km.

        Batched like :meth:`margins`: positions (..., 3) with a geometry of the same leading shape
        (:meth:`geometries`).
        """
        shape = np.broadcast_shapes(np.shape(position_km)[:-1] + (1,), np.shape(geometry.points)[:-1])
        if not self.gated:
            return np.ones(shape), np.zeros(shape + (3,))
        margins, gradients = self._margins(position_km, geometry)
        gates = self.sensor.gates
        # Each factor's value and gradient; products by the product rule.  Padding faces weigh 0.
        face = np.broadcast_to(self._face_mask, margins["self_occlusion"].shape).astype(float)
        face_gradient = np.zeros(face.shape + (3,))
        for name in ("self_occlusion", "illumination"):
            if gates[name]:
                weight = logistic(margins[name] / smoothing)
                slope = (weight * (1 - weight) / smoothing)[..., None] * gradients[name]
                face_gradient = face_gradient * weight[..., None] + face[..., None] * slope
                face = face * weight
        missed = 1.0 - face
        missed_all = np.prod(missed, axis=-1)
        # d prod_f (1 - w_f) = - sum_f prod_{g != f} (1 - w_g) dw_f; written without dividing by (1 - w_f).
        ones = np.ones(missed.shape[:-1] + (1,))
        before = np.cumprod(np.concatenate([ones, missed[..., :-1]], axis=-1), axis=-1)
        after = np.cumprod(np.concatenate([ones, missed[..., :0:-1]], axis=-1), axis=-1)[..., ::-1]
        others = before * after
        seen = 1.0 - missed_all
        seen_gradient = np.einsum("...jf,...jfb->...jb", others, face_gradient)
        for name, per_camera in (("field_of_view", False), ("sun_exclusion", True)):
            if gates[name]:
                margin, gradient = margins[name], gradients[name]
                if per_camera:
                    margin, gradient = margin[..., None], gradient[..., None, :]
                weight = logistic(margin / smoothing)
                slope = (weight * (1 - weight) / smoothing)[..., None] * gradient
                seen_gradient = seen_gradient * weight[..., None] + seen[..., None] * slope
                seen = seen * weight
        return seen, seen_gradient

    def _combine(self, margins: dict[str, np.ndarray], weight) -> np.ndarray:
        # Hard (weight = step) or smooth (weight = logistic) gates, combined as the model prescribes.
        gates = self.sensor.gates
        # Padding faces (Target.face_mask) never pass: the OR over a point's faces counts each once.
        face = np.broadcast_to(self._face_mask, margins["self_occlusion"].shape).astype(float)
        for name in ("self_occlusion", "illumination"):
            if gates[name]:
                face = face * weight(margins[name])
        seen = 1.0 - np.prod(1.0 - face, axis=-1)
        if gates["field_of_view"]:
            seen = seen * weight(margins["field_of_view"])
        if gates["sun_exclusion"]:
            seen = seen * weight(np.asarray(margins["sun_exclusion"])[..., None])
        return np.asarray(seen, dtype=float)

    def noise_covariance_gradient(self, position_km, points_km) -> np.ndarray:
        """dV_j/dr_i, (..., a, 3, 3, 3) km^2/km (last axis i), at agent positions (..., 3) and points (..., a, 3)."""
        position = np.asarray(position_km, dtype=float)
        return self._noise_gradient(self, position, position[..., None, :] - np.asarray(points_km, dtype=float))
