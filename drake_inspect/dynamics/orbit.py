"""The target's orbit about Earth, and the agent's motion relative to it: numpy kernels.

Earth-centred inertial (ECI) frame, km and km/s.  Gravity is point mass plus
Earth's J2 (``gravity_model``: ``two_body`` or ``j2``):

    g(R) = -mu R / |R|^3 - (3/2) J2 mu R_E^2 / |R|^5 [X (1 - 5 Z^2/|R|^2), Y (1 - 5 Z^2/|R|^2), Z (3 - 5 Z^2/|R|^2)]

The agent's relative motion is integrated as its ECI offset rho = r - R from
the target (Encke's method): rho'' = g(R + rho) - g(R) + a_thrust, with the
point-mass difference written without cancellation (:func:`differential_gravity`).

The target's LVLH frame (the paper's eq. 9): x = R / |R| (radial), z = R x V /
|R x V| (orbit normal), y = z x x (along-track).  Its angular velocity in LVLH
axes is omega = [|R| a_z / |h|, 0, |h| / |R|^2], h = R x V, a_z the target's
acceleration along z: with J2 the orbit normal turns (omega_x != 0).

:class:`TargetEphemeris` propagates the target alone once and interpolates it;
the sun, fixed in ECI, is seen in LVLH through it.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from drake_inspect.validation import require_choice, require_finite, require_positive

#: R_E, km: Earth's equatorial radius (WGS-84).
EARTH_RADIUS_KM = 6378.137
#: J2: Earth's second zonal harmonic, unnormalized (EGM96: sqrt(5) x 4.84165371736e-4).
EARTH_J2 = 1.08262668e-3
#: The force models an orbit is propagated under.
GRAVITY_MODELS = ("two_body", "j2")


@dataclasses.dataclass
class OrbitParams:
    """The target's osculating Keplerian elements at t = 0 and the gravity model it moves under."""

    # a, km: semi-major axis (the paper's circular orbit: 6778 km).
    semi_major_axis_km: float = 6778.0
    # e: eccentricity, in [0, 1).
    eccentricity: float = 0.0
    # i, deg: inclination of the orbit plane to Earth's equator, in [0, 180].
    inclination_deg: float = 51.6
    # Omega, deg: right ascension of the ascending node.
    raan_deg: float = 0.0
    # omega, deg: argument of perigee (from the ascending node).
    argument_of_perigee_deg: float = 0.0
    # nu_0, deg: true anomaly at t = 0 (from perigee).
    true_anomaly_deg: float = 0.0
    # Force model: "two_body" (g = -mu R / |R|^3) or "j2" (plus Earth's oblateness, R_E and J2 above).
    gravity_model: str = "j2"

    def validate(self, prefix: str = "orbit") -> None:
        require_positive(f"{prefix}.semi_major_axis_km", self.semi_major_axis_km)
        require_finite(f"{prefix}.eccentricity", self.eccentricity)
        if not 0 <= self.eccentricity < 1:
            raise ValueError(f"{prefix}.eccentricity must be in [0, 1), got {self.eccentricity!r}")
        perigee_km = self.semi_major_axis_km * (1.0 - self.eccentricity)
        if perigee_km <= EARTH_RADIUS_KM:
            raise ValueError(
                f"{prefix}.semi_major_axis_km and {prefix}.eccentricity must put the perigee a (1 - e) above "
                f"Earth's radius {EARTH_RADIUS_KM} km, got {perigee_km!r} km"
            )
        require_finite(f"{prefix}.inclination_deg", self.inclination_deg)
        if not 0 <= self.inclination_deg <= 180:
            raise ValueError(f"{prefix}.inclination_deg must be in [0, 180] deg, got {self.inclination_deg!r}")
        for name in ("raan_deg", "argument_of_perigee_deg", "true_anomaly_deg"):
            require_finite(f"{prefix}.{name}", getattr(self, name))
        require_choice(f"{prefix}.gravity_model", self.gravity_model, GRAVITY_MODELS)

    def period_s(self, gravitational_parameter_km3_s2: float) -> float:
        """T, s: the two-body period 2 pi sqrt(a^3 / mu) of the osculating orbit."""
        return 2.0 * math.pi * math.sqrt(self.semi_major_axis_km**3 / gravitational_parameter_km3_s2)


def keplerian_to_inertial(orbit: OrbitParams, gravitational_parameter_km3_s2: float) -> np.ndarray:
    """The target's ECI state [R, V] (6,), km and km/s, at t = 0 from its Keplerian elements."""
    mu, a, e = gravitational_parameter_km3_s2, orbit.semi_major_axis_km, orbit.eccentricity
    i, Om, w, nu = np.deg2rad(
        [orbit.inclination_deg, orbit.raan_deg, orbit.argument_of_perigee_deg, orbit.true_anomaly_deg]
    )
    p = a * (1.0 - e * e)
    r = p / (1.0 + e * math.cos(nu))
    r_pf = r * np.array([math.cos(nu), math.sin(nu), 0.0])
    v_pf = math.sqrt(mu / p) * np.array([-math.sin(nu), e + math.cos(nu), 0.0])
    # Perifocal to ECI: R_3(-Omega) R_1(-i) R_3(-omega).
    cO, sO, ci, si, cw, sw = math.cos(Om), math.sin(Om), math.cos(i), math.sin(i), math.cos(w), math.sin(w)
    Q = np.array(
        [
            [cO * cw - sO * sw * ci, -cO * sw - sO * cw * ci, sO * si],
            [sO * cw + cO * sw * ci, -sO * sw + cO * cw * ci, -cO * si],
            [sw * si, cw * si, ci],
        ]
    )
    return np.concatenate([Q @ r_pf, Q @ v_pf])


def _components(position_km: np.ndarray):
    # One (3,) vector unpacks to Python floats, whose arithmetic is ten to fifty times faster than 0-d
    # arrays'; a batch (..., 3) to its component arrays.  The plant evaluates one vector per derivative.
    if position_km.ndim == 1:
        return position_km.tolist()
    return position_km[..., 0], position_km[..., 1], position_km[..., 2]


def _dot(a: np.ndarray, b: np.ndarray):
    ax, ay, az = _components(a)
    bx, by, bz = _components(b)
    return ax * bx + ay * by + az * bz


def _vectors(x, y, z) -> np.ndarray:
    # Stacks components along a last axis of 3 (np.stack, np.cross and np.expand_dims each cost
    # ~10-50 us on one vector here; the plant calls these kernels in every derivative).
    batch = x + y + z
    if not isinstance(batch, np.ndarray):
        return np.array([x, y, z], dtype=float)
    out = np.empty((*batch.shape, 3))
    out[..., 0], out[..., 1], out[..., 2] = x, y, z
    return out


def _per_vector(value):
    # A per-vector scalar (...) broadcast against (..., 3): scalars broadcast as they are.
    return value[..., None] if isinstance(value, np.ndarray) else value


def _cross(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    ax, ay, az = _components(a)
    bx, by, bz = _components(b)
    return _vectors(ay * bz - az * by, az * bx - ax * bz, ax * by - ay * bx)


def gravity_acceleration(
    position_km: np.ndarray, gravitational_parameter_km3_s2: float, gravity_model: str
) -> np.ndarray:
    """g(R), km/s^2, (..., 3): point mass, plus J2 for ``gravity_model == "j2"``, at ECI positions (..., 3) km."""
    require_choice("gravity_model", gravity_model, GRAVITY_MODELS)
    R = np.asarray(position_km, dtype=float)
    x, y, z = _components(R)
    r2 = x * x + y * y + z * z
    # g = [k_xy X, k_xy Y, k_z Z]: point mass k = -mu / r^3; J2 multiplies it by 1 + c (1 - w) and
    # 1 + c (3 - w) with c = (3/2) J2 R_E^2 / r^2 and w = 5 Z^2 / r^2.
    k_xy = k_z = -gravitational_parameter_km3_s2 / (r2 * r2**0.5)
    if gravity_model == "j2":
        c = 1.5 * EARTH_J2 * EARTH_RADIUS_KM**2 / r2
        w = 5.0 * z * z / r2
        k_xy, k_z = k_xy * (1.0 + c * (1.0 - w)), k_z * (1.0 + c * (3.0 - w))
    return _vectors(k_xy * x, k_xy * y, k_z * z)


def differential_gravity(
    target_position_km: np.ndarray,
    offset_km: np.ndarray,
    gravitational_parameter_km3_s2: float,
    gravity_model: str,
) -> np.ndarray:
    """g(R + rho) - g(R), km/s^2, (..., 3), for a target at R and an agent at offset rho (ECI, km).

    Written without a difference of nearly equal numbers (Encke's method,
    extended to J2), so it keeps full relative precision however small rho
    is.  With q = rho . (2 R + rho) / |R|^2 = |r|^2 / |R|^2 - 1 (r = R + rho),
    every power difference is |r|^-n - |R|^-n = |R|^-n expm1(-(n/2) log1p(q)):

        point mass:  -mu [|r|^-3 rho + (|r|^-3 - |R|^-3) R]
        J2, per axis with m = 1 - w (x, y), 3 - w (z), w = 5 Z^2 / |r|^2:
                     K [|r|^-5 m rho + ((|r|^-5 - |R|^-5) m - |R|^-5 (w - W)) R],  K = -(3/2) J2 mu R_E^2,
                     w - W = 5 ((2 Z rho_z + rho_z^2) |R|^2 - Z^2 (|r|^2 - |R|^2)) / (|r|^2 |R|^2).

    Subtracting two gravity_acceleration values instead (8.7e-3 km/s^2 each)
    loses about ten of sixteen digits at rho = 50 m (tests/test_orbit.py).
    """
    require_choice("gravity_model", gravity_model, GRAVITY_MODELS)
    R = np.asarray(target_position_km, dtype=float)
    rho = np.asarray(offset_km, dtype=float)
    mu = gravitational_parameter_km3_s2
    X, Y, Z = _components(R)
    dx, dy, dz = _components(rho)
    R2 = X * X + Y * Y + Z * Z
    s = dx * (2.0 * X + dx) + dy * (2.0 * Y + dy) + dz * (2.0 * Z + dz)  # |r|^2 - |R|^2
    r2 = R2 + s
    log_ratio = np.log1p(s / R2)  # log(|r|^2 / |R|^2)
    inv_R3 = R2**-1.5
    d_inv3 = inv_R3 * np.expm1(-1.5 * log_ratio)
    a_xy = a_z = -mu * (inv_R3 + d_inv3)  # times rho
    b_xy = b_z = -mu * d_inv3  # times R
    if gravity_model == "j2":
        K = -1.5 * EARTH_J2 * mu * EARTH_RADIUS_KM**2
        inv_R5 = R2**-2.5
        d_inv5 = inv_R5 * np.expm1(-2.5 * log_ratio)
        w = 5.0 * (Z + dz) ** 2 / r2
        dw = 5.0 * ((2.0 * Z * dz + dz * dz) * R2 - Z * Z * s) / (r2 * R2)
        a_xy = a_xy + K * (inv_R5 + d_inv5) * (1.0 - w)
        a_z = a_z + K * (inv_R5 + d_inv5) * (3.0 - w)
        b_xy = b_xy + K * (d_inv5 * (1.0 - w) - inv_R5 * dw)
        b_z = b_z + K * (d_inv5 * (3.0 - w) - inv_R5 * dw)
    return _vectors(a_xy * dx + b_xy * X, a_xy * dy + b_xy * Y, a_z * dz + b_z * Z)


def _lvlh_axes(target_state: np.ndarray):
    # The LVLH unit vectors' components, and |R|, |h|: scalars for one state, arrays for a batch.
    X = np.asarray(target_state, dtype=float)
    rx, ry, rz = _components(X[..., :3])
    vx, vy, vz = _components(X[..., 3:])
    hx, hy, hz = ry * vz - rz * vy, rz * vx - rx * vz, rx * vy - ry * vx
    r = (rx * rx + ry * ry + rz * rz) ** 0.5
    h = (hx * hx + hy * hy + hz * hz) ** 0.5
    x = (rx / r, ry / r, rz / r)
    z = (hx / h, hy / h, hz / h)
    y = (z[1] * x[2] - z[2] * x[1], z[2] * x[0] - z[0] * x[2], z[0] * x[1] - z[1] * x[0])
    return x, y, z, r, h


def lvlh_rotation(target_state: np.ndarray) -> np.ndarray:
    """C, (..., 3, 3): the target's LVLH axes [x y z] as columns in ECI, so v_ECI = C v_LVLH.

    ``target_state`` (..., 6) is [R, V] in km and km/s.
    """
    x, y, z, _, _ = _lvlh_axes(target_state)
    rows = [[x[i], y[i], z[i]] for i in range(3)]
    if not isinstance(x[0], np.ndarray):
        return np.array(rows, dtype=float)
    return np.moveaxis(np.array(rows), (0, 1), (-2, -1))


def lvlh_angular_velocity(target_state: np.ndarray, target_acceleration: np.ndarray) -> np.ndarray:
    """omega, rad/s, (..., 3): the LVLH frame's angular velocity in its own axes.

    omega = [|R| a_z / |h|, 0, |h| / |R|^2] with h = R x V and a_z = a . z the
    target's acceleration (km/s^2, ECI (..., 3)) normal to its orbit plane.
    d/dt x lies in the orbit plane, so omega_y = 0; the plane turns about x
    only when a force leaves it (J2).
    """
    _, _, z, r, h = _lvlh_axes(target_state)
    ax, ay, az = _components(np.asarray(target_acceleration, dtype=float))
    a_z = ax * z[0] + ay * z[1] + az * z[2]
    omega_z = h / (r * r)
    return _vectors(r * a_z / h, 0.0 * omega_z, omega_z)


def relative_from_offset(
    target_state: np.ndarray, target_acceleration: np.ndarray, offset_state: np.ndarray
) -> np.ndarray:
    """The agent's LVLH relative state [r, v] (..., 6), km and km/s, from its ECI offset [rho, rho'] from the target.

    r = C^T rho; v = C^T rho' - omega x r: the velocity as seen in the rotating
    LVLH frame (the HCW state).  ``target_acceleration`` (..., 3) km/s^2 sets
    omega (:func:`lvlh_angular_velocity`).  The agent's ECI state is the
    target's plus the offset; the offset is passed to keep its precision.
    """
    C = lvlh_rotation(target_state)
    w = lvlh_angular_velocity(target_state, target_acceleration)
    Y = np.asarray(offset_state, dtype=float)
    r = np.einsum("...ji,...j->...i", C, Y[..., :3])
    v = np.einsum("...ji,...j->...i", C, Y[..., 3:]) - _cross(w, r)
    return np.concatenate([r, v], axis=-1)


def offset_from_relative(
    target_state: np.ndarray, target_acceleration: np.ndarray, relative_state: np.ndarray
) -> np.ndarray:
    """The inverse of :func:`relative_from_offset`: rho = C r, rho' = C (v + omega x r), (..., 6) km and km/s."""
    C = lvlh_rotation(target_state)
    w = lvlh_angular_velocity(target_state, target_acceleration)
    x = np.asarray(relative_state, dtype=float)
    r, v = x[..., :3], x[..., 3:]
    rho = np.einsum("...ij,...j->...i", C, r)
    rho_dot = np.einsum("...ij,...j->...i", C, v + _cross(w, r))
    return np.concatenate([rho, rho_dot], axis=-1)


def inertial_sun_direction(
    initial_lvlh_rotation: np.ndarray, sun_elevation_deg: float, sun_initial_angle_deg: float
) -> np.ndarray:
    """The sun's ECI unit vector (3,), fixed in time, from today's LVLH sun angles at t = 0.

    The circular-orbit sun model (sensing.model.MeasurementModel.sun_direction) is s(t) =
    [cos(beta) cos(theta), -cos(beta) sin(theta), sin(beta)], theta = theta_0 + n t,
    i.e. a sun fixed in the inertial frame whose axes are the LVLH axes at t = 0
    (about a circular two-body orbit the LVLH frame turns at n about z).  So
    s_ECI = C_0 s(0); seen from an orbit propagated with J2 or e > 0 it drifts
    from the circular model, as it should.
    """
    beta, theta0 = math.radians(sun_elevation_deg), math.radians(sun_initial_angle_deg)
    s0 = np.array([math.cos(beta) * math.cos(theta0), -math.cos(beta) * math.sin(theta0), math.sin(beta)])
    return np.asarray(initial_lvlh_rotation, dtype=float) @ s0


def _target_derivatives(state: np.ndarray, mu: float, gravity_model: str) -> np.ndarray:
    return np.concatenate([state[3:], gravity_acceleration(state[:3], mu, gravity_model)])


def _extrapolated_midpoint_step(f, y0: np.ndarray, step: float, substeps: tuple[int, ...]) -> np.ndarray:
    # Gragg-Bulirsch-Stoer: Gragg's modified midpoint rule over `step` with n substeps has an error
    # expansion in even powers of h = step / n; Neville's extrapolation in h^2 over the sequence
    # removes len(substeps) - 1 of them (order 2 len(substeps)).
    f0 = f(y0)
    table: list[list[np.ndarray]] = []
    for n in substeps:
        h = step / n
        z_prev, z = y0, y0 + h * f0
        for _ in range(n - 1):
            z_prev, z = z, z_prev + 2.0 * h * f(z)
        j = len(table)
        row = [0.5 * (z + z_prev + h * f(z))]
        for k in range(1, j + 1):
            ratio = (n / substeps[j - k]) ** 2
            row.append(row[k - 1] + (row[k - 1] - table[j - 1][k - 1]) / (ratio - 1.0))
        table.append(row)
    return table[-1][-1]


class TargetEphemeris:
    """The target's ECI state over [0, duration], propagated once and interpolated.

    The target's motion does not depend on the agent, so the sensor, the sun
    and the shadow read it from here.  Propagation: Gragg-Bulirsch-Stoer
    extrapolation (order 10) over each node interval; interpolation: the quintic
    Hermite polynomial matching R, V and A = g(R) at both ends of an interval,
    V its derivative.  At the default 60 s nodes, over ten orbits of the
    paper's orbit, |R| is within 2e-8 km and |V| within 1e-9 km/s of the
    closed-form circular orbit (tests/test_orbit.py).

    Args:
        orbit: the target's elements at t = 0 (km, deg) and gravity model.
        gravitational_parameter_km3_s2: mu, km^3/s^2.
        duration_s: the last time that will be asked for, s (a run's duration
            plus the MPC's horizon).
        node_spacing_s: spacing of the stored states, s.
    """

    #: Modified-midpoint substeps per node interval: order 10 (Deuflhard's even sequence).
    _SUBSTEPS = (2, 4, 6, 8, 10)

    def __init__(
        self,
        orbit: OrbitParams,
        gravitational_parameter_km3_s2: float,
        duration_s: float,
        node_spacing_s: float = 60.0,
    ):
        orbit.validate()
        require_positive("gravitational_parameter_km3_s2", gravitational_parameter_km3_s2)
        require_positive("duration_s", duration_s)
        require_positive("node_spacing_s", node_spacing_s)
        self._orbit = dataclasses.replace(orbit)
        self._mu = float(gravitational_parameter_km3_s2)
        self._duration = float(duration_s)
        intervals = max(1, math.ceil(duration_s / node_spacing_s))
        self._h = duration_s / intervals
        states = np.empty((intervals + 1, 6))
        states[0] = keplerian_to_inertial(orbit, self._mu)

        def f(y):
            return _target_derivatives(y, self._mu, orbit.gravity_model)

        for k in range(intervals):
            states[k + 1] = _extrapolated_midpoint_step(f, states[k], self._h, self._SUBSTEPS)
        self._states = states
        self._accelerations = gravity_acceleration(states[:, :3], self._mu, orbit.gravity_model)

    @property
    def orbit(self) -> OrbitParams:
        return dataclasses.replace(self._orbit)

    @property
    def gravitational_parameter_km3_s2(self) -> float:
        return self._mu

    @property
    def duration_s(self) -> float:
        return self._duration

    def inertial_state(self, time_s) -> np.ndarray:
        """[R, V], km and km/s, (..., 6) at times (...) s in [0, duration]."""
        t = np.asarray(time_s, dtype=float)
        if np.any(~np.isfinite(t)) or np.any(t < 0) or np.any(t > self._duration):
            raise ValueError(f"time_s must be in [0, {self._duration}] s, got {t.min()} .. {t.max()}")
        k = np.minimum((t / self._h).astype(int), len(self._states) - 2)
        s = (t - k * self._h) / self._h
        h = self._h
        y0, y1 = self._states[k], self._states[k + 1]
        a0, a1 = self._accelerations[k], self._accelerations[k + 1]
        # Quintic Hermite on s in [0, 1] through (R, h V, h^2 A) at both ends; basis and derivatives.
        s_ = s[..., None]
        s2, s3, s4, s5 = s_**2, s_**3, s_**4, s_**5
        h00 = 1 - 10 * s3 + 15 * s4 - 6 * s5
        h10 = s_ - 6 * s3 + 8 * s4 - 3 * s5
        h20 = 0.5 * (s2 - 3 * s3 + 3 * s4 - s5)
        h01 = 10 * s3 - 15 * s4 + 6 * s5
        h11 = -4 * s3 + 7 * s4 - 3 * s5
        h21 = 0.5 * (s3 - 2 * s4 + s5)
        d00 = -30 * s2 + 60 * s3 - 30 * s4
        d10 = 1 - 18 * s2 + 32 * s3 - 15 * s4
        d20 = 0.5 * (2 * s_ - 9 * s2 + 12 * s3 - 5 * s4)
        d01 = -d00
        d11 = -12 * s2 + 28 * s3 - 15 * s4
        d21 = 0.5 * (3 * s2 - 8 * s3 + 5 * s4)
        R0, V0, R1, V1 = y0[..., :3], y0[..., 3:], y1[..., :3], y1[..., 3:]
        R = h00 * R0 + h10 * h * V0 + h20 * h * h * a0 + h01 * R1 + h11 * h * V1 + h21 * h * h * a1
        V = (d00 * R0 + d10 * h * V0 + d20 * h * h * a0 + d01 * R1 + d11 * h * V1 + d21 * h * h * a1) / h
        return np.concatenate([R, V], axis=-1)

    def acceleration(self, time_s) -> np.ndarray:
        """g(R(t)), km/s^2, (..., 3)."""
        return gravity_acceleration(self.inertial_state(time_s)[..., :3], self._mu, self._orbit.gravity_model)

    def radius_km(self, time_s) -> np.ndarray:
        """|R(t)|, km, (...)."""
        return np.linalg.norm(self.inertial_state(time_s)[..., :3], axis=-1)

    def lvlh_rotation(self, time_s) -> np.ndarray:
        """C(t), (..., 3, 3): LVLH axes as ECI columns (:func:`lvlh_rotation`)."""
        return lvlh_rotation(self.inertial_state(time_s))

    def lvlh_angular_velocity(self, time_s) -> np.ndarray:
        """omega(t), rad/s, (..., 3) in LVLH axes (:func:`lvlh_angular_velocity`)."""
        return lvlh_angular_velocity(self.inertial_state(time_s), self.acceleration(time_s))

    def inertial_sun_direction(self, sun_elevation_deg: float, sun_initial_angle_deg: float) -> np.ndarray:
        """The ECI sun (3,) that is today's LVLH sun (beta, theta_0) at t = 0 (:func:`inertial_sun_direction`)."""
        return inertial_sun_direction(self.lvlh_rotation(0.0), sun_elevation_deg, sun_initial_angle_deg)

    def sun_direction_lvlh(self, time_s, sun_inertial: np.ndarray) -> np.ndarray:
        """s(t) = C(t)^T s_ECI, unit LVLH vectors (..., 3), for a sun fixed in ECI (3,)."""
        return np.einsum("...ji,j->...i", self.lvlh_rotation(time_s), np.asarray(sun_inertial, dtype=float))
