"""The measurement model, written once: visibility gates and per-point noise covariance.

Every consumer calls :class:`MeasurementModel`: the sensor (truth and flags),
the estimator (through the sensor's ports), the MPC's prediction, its guesses,
the recovery program, :class:`~drake_inspect.mpc.check.ConstraintCheck`,
the literal transcription and the plots.  The noise models live in
:mod:`drake_inspect.sensing.noise`, the gates in :mod:`drake_inspect.sensing.gates`.
For point j at p_j and the agent at r (LVLH, km): l_j = r - p_j, rho_j = |l_j|, u_j = l_j / rho_j; the camera's
boresight b = -r / |r|; the sun s(t) and Earth's shadow from the model's
:class:`~drake_inspect.sensing.sunlight.Sunlight` (on the HCW truth's circular orbit, s(t) =
[cos(beta) cos(theta), -cos(beta) sin(theta), sin(beta)], theta = theta_0 + n t; on an orbital
truth, a sun fixed in ECI seen from the target's true orbit).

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
replaces each gate by w(m / delta_g), a width per gate delta_g = delta (1 - |cos theta_g|) / (1 - cos 60 deg)
(:mod:`drake_inspect.sensing.gates`): a face's weight is the product of its
gates', gamma_j = (1 - prod_f (1 - face_f)) w_fov w_excl.
In Earth's shadow the illumination gate is off for every point (``sensor.shadow_model``).
"""

import dataclasses

import numpy as np

from drake_inspect.dynamics.ephemeris import TargetEphemeris
from drake_inspect.dynamics.hcw import HcwPlantParams
from drake_inspect.sensing.gates import Gates, Smoothing
from drake_inspect.sensing.geometry import Geometry, squared_norm
from drake_inspect.sensing.noise import NOISE_MODELS
from drake_inspect.sensing.params import SensorParams
from drake_inspect.sensing.sunlight import Sunlight
from drake_inspect.sensing.target import Target


class MeasurementModel:
    """The one owner of the measurement model: gates, noise covariance, the sun and the target.

    Built from a scenario (:meth:`from_scenario`) or from explicit parts, never from sensor parameters
    alone: the target and the orbit the sun is seen from are the scenario's too.

    Args:
        sensor: noise model (dimensionless scales, eps km^2), gates (deg), sun (deg), shadow model.
        target: points, incident-face normals and attitude; its side must be the sensor's
            ``cube_side_length_km``.
        orbit: the target's orbit, which the sun is seen from (:class:`~drake_inspect.sensing.sunlight.Sunlight`):
            the HCW truth's plant parameters (a circular orbit, n and a), or an orbital truth's
            :class:`~drake_inspect.dynamics.ephemeris.TargetEphemeris`.
    """

    def __init__(self, sensor: SensorParams, target: Target, orbit: HcwPlantParams | TargetEphemeris):
        self.sensor = dataclasses.replace(sensor)
        self.sensor.validate()
        if not isinstance(target, Target):
            raise ValueError(f"target must be a Target, got {target!r}")
        if target.side_length_km != self.sensor.cube_side_length_km:
            raise ValueError(
                f"the target's side ({target.side_length_km!r} km) must be sensor.cube_side_length_km "
                f"({self.sensor.cube_side_length_km!r} km)"
            )
        self.target = target
        # The one owner of the sun and Earth's shadow.
        self.sunlight = Sunlight(self.sensor, orbit)
        self.gates = Gates(self.sensor, target.face_mask)
        self._noise = NOISE_MODELS[self.sensor.noise_model]

    @classmethod
    def from_scenario(cls, scenario) -> "MeasurementModel":
        """The model of a :class:`~drake_inspect.scenario.Scenario` (sensor, target, orbit).

        Under an orbital truth the target's ephemeris spans what the run asks of it: t_f, and the MPC's
        horizon from its last solve plus the certificate's coast step (mpc.certificate), (M + N + 1) dt
        (the controller also solves at t_f = M dt when t_f is a multiple of dt).
        """
        scenario.sensor.validate("sensor")
        target = Target(scenario.sensor.cube_side_length_km, scenario.target)
        orbit = scenario.plant
        if orbit.orbital:
            reach = (scenario.num_steps + scenario.mpc.horizon_steps + 1) * scenario.time_step_s
            orbit = TargetEphemeris(scenario.plant, max(scenario.duration_s, reach))
        return cls(scenario.sensor, target, orbit)

    def blind_to_shadow(self) -> "MeasurementModel":
        """This model under a sun that never sets (``self`` if it never does), sharing its target and orbit.

        What an MPC with ``mpc.predict_shadow: false`` predicts with (an ablation).
        """
        if self.sunlight.shadow_model == "none":
            return self
        return MeasurementModel(dataclasses.replace(self.sensor, shadow_model="none"), self.target, self.sunlight.orbit)

    # ------------------------------------------------------------- capability
    @property
    def isotropic(self) -> bool:
        """V_j = v(r) I, the same for every point."""
        return self.sensor.noise_model == "isotropic"

    @property
    def gated(self) -> bool:
        return self.gates.any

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
        """The distance |r| (km) inside which every V_j's eigenvalues stay at most ``variance_km2``: inf or 0 where
        none bounds them (the noise model's own inverse, ranges to the points taken as |r|)."""
        return self._noise.distance_for_variance(self, variance_km2)

    def noise_covariance(self, position_km, points_km) -> np.ndarray:
        """V_j per point, (..., a, 3, 3) km^2, for agent positions (..., 3) and points (..., a, 3), km."""
        position = np.asarray(position_km, dtype=float)
        relative = position[..., None, :] - np.asarray(points_km, dtype=float)
        return self._noise.covariance(self, position, relative)

    def noise_covariance_gradient(self, position_km, points_km) -> np.ndarray:
        """dV_j/dr_i, (..., a, 3, 3, 3) km^2/km (last axis i), at agent positions (..., 3) and points (..., a, 3)."""
        position = np.asarray(position_km, dtype=float)
        return self._noise.gradient(self, position, position[..., None, :] - np.asarray(points_km, dtype=float))

    # ----------------------------------------------------------------- gates
    def sun_direction(self, time_s) -> np.ndarray:
        """s(t), unit LVLH vector(s), (..., 3) (:meth:`Sunlight.direction`)."""
        return self.sunlight.direction(time_s)

    def geometry(self, time_s: float) -> Geometry:
        """The target's points and normals, the sun and Earth's shadow at t: what the gates need besides r."""
        sunlit = float(self.sunlight.sunlit(time_s))
        return Geometry(self.target.points_km(time_s), self.target.normals(time_s), self.sun_direction(time_s), sunlit)

    def geometries(self, times_s) -> Geometry:
        """:meth:`geometry` at each of ``times_s`` (T,), stacked: points (T, a, 3), normals (T, a, F, 3), sun (T, 3),
        sunlit (T,)."""
        times = np.asarray(times_s, dtype=float).reshape(-1)
        sunlit = np.asarray(self.sunlight.sunlit(times), dtype=float)
        return Geometry(self.target.points_km(times), self.target.normals(times), self.sun_direction(times), sunlit)

    def margins(self, position_km, time_s: float, geometry: Geometry | None = None) -> dict[str, np.ndarray]:
        """Every gate's margin at agent position r (3,) km and time t (s), on or off (:meth:`Gates.margins`).

        ``geometry`` (:meth:`geometry` of the same t) saves recomputing the target's pose.
        """
        return self.gates.margins(position_km, self.geometry(time_s) if geometry is None else geometry)[0]

    @property
    def field_of_view_reach_km(self) -> float:
        """The distance |r| (km) below which the field-of-view gate can fail, R / sin(theta_fov), R = max_j |p_j|.

        The boresight points at the target's centre, so a point at |p_j| <= R from it is seen at most
        asin(R / |r|) off the boresight (the tangent from r to the sphere of radius R): from |r| >= R /
        sin(theta_fov) every point passes the gate, whatever the target's attitude (docs/gates.md).
        """
        radius = float(np.sqrt(squared_norm(self.target.body_points_km)).max())
        return radius / np.sin(np.deg2rad(self.sensor.field_of_view_half_angle_deg))

    def visible(self, position_km, time_s: float) -> np.ndarray:
        """Hard gates: which points the camera sees, (a,) booleans (all where every gate is off)."""
        if not self.gated:
            return np.ones(self.num_points, dtype=bool)  # the sensor asks every sample: no geometry to build
        return self.visible_in(position_km, self.geometry(time_s))

    def visible_in(self, position_km, geometry: Geometry) -> np.ndarray:
        """:meth:`visible`, batched: positions (..., 3) km with a geometry of the same leading shape
        (:meth:`geometries`), (..., a) booleans."""
        if not self.gated:
            return np.ones(np.shape(position_km)[:-1] + (self.num_points,), dtype=bool)
        return self.gates.combine(self.gates.margins(position_km, geometry)[0], _passes, geometry.sunlit) > 0.5

    def hidden_by_shadow(self, position_km, time_s: float) -> np.ndarray:
        """Which points Earth's shadow alone hides at t (every other gate passes them), (a,) booleans."""
        geometry = self.geometry(time_s)
        if geometry.sunlit:
            return np.zeros(self.num_points, dtype=bool)
        return self.gates.combine(self.margins(position_km, time_s, geometry), _passes) > 0.5

    def visible_through_faces(self, position_km, time_s: float) -> np.ndarray:
        """Hard gates face by face: (a, F) booleans, point j visible through its own face f (the face gates
        on f, and the field-of-view and exclusion gates; padding faces never).  :meth:`visible` is their OR."""
        mask = self.target.face_mask
        if not self.gated:
            return mask.copy()
        geometry = self.geometry(time_s)
        margins = self.margins(position_km, time_s, geometry)
        faces = np.zeros(mask.shape, dtype=bool)
        for f in range(mask.shape[1]):
            # The gates of a target whose points keep face f alone: the OR over faces has one term.
            alone = Gates(self.sensor, mask & (np.arange(mask.shape[1]) == f))
            faces[:, f] = alone.combine(margins, _passes, geometry.sunlit) > 0.5
        return faces

    def visibility_weight(self, position_km, time_s: float, smoothing: Smoothing | float) -> np.ndarray:
        """The MPC's smooth gamma_j in [0, 1], (a,): each gate w(m / delta_g) with its own width delta_g
        (:class:`~drake_inspect.sensing.gates.Smoothing`; a bare delta is centred)."""
        if not self.gated:
            return np.ones(self.num_points)
        return self.gates.weights(position_km, self.geometry(time_s), smoothing)

    def visibility_weight_gradient(
        self, position_km, geometry: Geometry, smoothing: Smoothing | float
    ) -> tuple[np.ndarray, np.ndarray]:
        """(gamma_j, d gamma_j / dr): the smooth weights (..., a) and their gradients (..., a, 3) in 1/km.

        Batched like :meth:`Gates.margins`: positions (..., 3) with a geometry of the same leading shape
        (:meth:`geometries`).
        """
        return self.gates.weights_and_gradients(position_km, geometry, smoothing)


def _passes(margin, name: str):
    # The hard gate, the same for every gate (``name``): a margin passes iff it is > 0.
    return margin > 0
