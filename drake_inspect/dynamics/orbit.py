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

The target's elements are the scenario's ``plant`` section
(:class:`~drake_inspect.dynamics.params.PlantParams`);
:class:`~drake_inspect.dynamics.ephemeris.TargetEphemeris` propagates the target alone.
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

import numpy as np

from drake_inspect.validation import require_choice

if TYPE_CHECKING:
    from drake_inspect.dynamics.params import PlantParams

#: R_E, km: Earth's equatorial radius (WGS-84).
EARTH_RADIUS_KM = 6378.137
#: J2: Earth's second zonal harmonic, unnormalized (EGM96: sqrt(5) x 4.84165371736e-4).
EARTH_J2 = 1.08262668e-3
#: The force models an orbit is propagated under.
GRAVITY_MODELS = ("two_body", "j2")


def keplerian_to_inertial(orbit: PlantParams) -> np.ndarray:
    """The target's ECI state [R, V] (6,), km and km/s, at t = 0 from its Keplerian elements and mu."""
    mu, a, e = orbit.gravitational_parameter_km3_s2, orbit.semi_major_axis_km, orbit.eccentricity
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
