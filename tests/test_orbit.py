import dataclasses
import math
from decimal import Decimal, getcontext

import numpy as np
import orbit_reference as ref
import pytest
from support import table1_model

from drake_inspect.dynamics.ephemeris import TargetEphemeris
from drake_inspect.dynamics.orbit import (
    EARTH_J2,
    EARTH_RADIUS_KM,
    differential_gravity,
    gravity_acceleration,
    inertial_sun_direction,
    keplerian_to_inertial,
    lvlh_angular_velocity,
    lvlh_rotation,
    offset_from_relative,
    relative_from_offset,
)
from drake_inspect.dynamics.params import PlantParams
from drake_inspect.sensing.params import SensorParams

MU = PlantParams().gravitational_parameter_km3_s2
#: An orbit with every element away from its special value, so that no term vanishes by symmetry.
GENERAL_ORBIT = PlantParams(
    model="j2",
    semi_major_axis_km=7000.0,
    eccentricity=0.05,
    inclination_deg=51.6,
    raan_deg=40.0,
    argument_of_perigee_deg=70.0,
    true_anomaly_deg=10.0,
)


def test_constants():
    assert EARTH_RADIUS_KM == 6378.137 and EARTH_J2 == 1.08262668e-3


def test_keplerian_elements_place_the_orbit():
    dut = keplerian_to_inertial(GENERAL_ORBIT)
    R, V = dut[:3], dut[3:]
    a, e = GENERAL_ORBIT.semi_major_axis_km, GENERAL_ORBIT.eccentricity
    i, Om, w, nu = np.deg2rad([51.6, 40.0, 70.0, 10.0])
    # Vis-viva, |h| = sqrt(mu p) and the conic's radius, to rounding (1e-15 relative, a few operations).
    np.testing.assert_allclose(V @ V / 2 - MU / np.linalg.norm(R), -MU / (2 * a), rtol=1e-14)
    h = np.cross(R, V)
    np.testing.assert_allclose(np.linalg.norm(h), math.sqrt(MU * a * (1 - e * e)), rtol=1e-14)
    np.testing.assert_allclose(np.linalg.norm(R), a * (1 - e * e) / (1 + e * math.cos(nu)), rtol=1e-14)
    # The plane: h along [sin i sin Om, -sin i cos Om, cos i]; the node along [cos Om, sin Om, 0];
    # the position at argument of latitude w + nu from the node.
    np.testing.assert_allclose(h / np.linalg.norm(h), [np.sin(i) * np.sin(Om), -np.sin(i) * np.cos(Om), np.cos(i)])
    node = np.array([np.cos(Om), np.sin(Om), 0.0])
    np.testing.assert_allclose(R @ node / np.linalg.norm(R), math.cos(w + nu), atol=1e-15)


def _complex_step_gradient(potential, position: np.ndarray) -> np.ndarray:
    # d U / d x_k = Im U(x + i h e_k) / h: no subtraction, exact to rounding for any small h.
    h = 1e-20
    return np.array([potential(position + 1j * h * np.eye(3)[k]).imag / h for k in range(3)])


def test_gravity_is_the_gradient_of_the_j2_potential():
    # U = mu / r (1 - J2 (R_E / r)^2 P_2(z / r)): g is its gradient.  Complex-step gradients are exact to
    # rounding, so both parts agree to a few ulps (rtol 1e-13 ~ 500 eps covers the sums' rounding).
    def point_mass(r):
        return MU / np.sqrt(r @ r)

    def oblateness(r):
        rn = np.sqrt(r @ r)
        return -MU / rn * EARTH_J2 * (EARTH_RADIUS_KM / rn) ** 2 * (3 * (r[2] / rn) ** 2 - 1) / 2

    for state in (keplerian_to_inertial(GENERAL_ORBIT), np.array([100.0, -6500.0, 3000.0, 0, 0, 0])):
        R = state[:3]
        two_body = gravity_acceleration(R, MU, "two_body")
        np.testing.assert_allclose(two_body, _complex_step_gradient(point_mass, R), rtol=1e-13)
        np.testing.assert_allclose(
            gravity_acceleration(R, MU, "j2") - two_body,
            _complex_step_gradient(oblateness, R),
            rtol=1e-9,  # the difference of two 8.7e-3 km/s^2 values keeps ~1e-16 / 1e-3 of J2's 1.2e-5
        )
    # Batched evaluation is the one-by-one evaluation.
    positions = np.random.default_rng(0).normal(size=(4, 2, 3)) * 7000.0
    batched = gravity_acceleration(positions, MU, "j2")
    for index in np.ndindex(4, 2):
        np.testing.assert_allclose(batched[index], gravity_acceleration(positions[index], MU, "j2"), rtol=1e-15)


def _decimal_gravity(position, j2: bool):
    # g at an exact decimal position, 40 significant digits.
    x, y, z = position
    r2 = x * x + y * y + z * z
    r = r2.sqrt()
    mu = Decimal(MU)
    g = [-mu * c / (r2 * r) for c in (x, y, z)]
    if j2:
        k = -Decimal(1.5) * Decimal(EARTH_J2) * mu * Decimal(EARTH_RADIUS_KM) ** 2 / (r2 * r2 * r)
        w = 5 * z * z / r2
        g = [g[0] + k * x * (1 - w), g[1] + k * y * (1 - w), g[2] + k * z * (3 - w)]
    return g


@pytest.mark.parametrize("gravity_model", ["two_body", "j2"])
@pytest.mark.parametrize("separation_km", [1e-4, 0.05, 5.0])
def test_differential_gravity_keeps_full_precision(gravity_model, separation_km):
    # Against 40-digit decimal arithmetic at the exact positions R and R + rho.  Encke's form is a few
    # correctly rounded operations per term: measured <= 7e-16 of |dg|, asserted 1e-14 (45 eps).  The
    # naive difference of two ECI accelerations loses digits in proportion to |g| / |dg| (measured 7e-11
    # at 50 m, 3e-8 at 0.1 m): this is what integrating the two spacecraft apart would throw away.
    getcontext().prec = 40
    rng = np.random.default_rng(1)
    R = keplerian_to_inertial(GENERAL_ORBIT)[:3]
    naive_errors = []
    for _ in range(20):
        rho = rng.normal(size=3)
        rho *= separation_km / np.linalg.norm(rho)
        exact_R = [Decimal(float(c)) for c in R]
        exact_r = [a + Decimal(float(b)) for a, b in zip(exact_R, rho)]
        j2 = gravity_model == "j2"
        expected = np.array(
            [float(a - b) for a, b in zip(_decimal_gravity(exact_r, j2), _decimal_gravity(exact_R, j2))]
        )
        dut = differential_gravity(R, rho, MU, gravity_model)
        np.testing.assert_allclose(dut, expected, rtol=0, atol=1e-14 * np.linalg.norm(expected))
        naive = gravity_acceleration(R + rho, MU, gravity_model) - gravity_acceleration(R, MU, gravity_model)
        naive_errors.append(np.linalg.norm(naive - expected) / np.linalg.norm(expected))
    if separation_km <= 0.05:
        assert max(naive_errors) > 1e-12


def test_lvlh_rotation_axes():
    X = keplerian_to_inertial(GENERAL_ORBIT)
    dut = lvlh_rotation(X)
    np.testing.assert_allclose(dut.T @ dut, np.eye(3), atol=1e-15)
    np.testing.assert_allclose(np.linalg.det(dut), 1.0, atol=1e-15)
    np.testing.assert_allclose(dut[:, 0], X[:3] / np.linalg.norm(X[:3]), atol=1e-16)
    h = np.cross(X[:3], X[3:])
    np.testing.assert_allclose(dut[:, 2], h / np.linalg.norm(h), atol=1e-16)
    # Along-track: y . V > 0, and V has no z component.
    assert dut[:, 1] @ X[3:] > 0 and abs(dut[:, 2] @ X[3:]) < 1e-12
    batch = np.stack([X, 2 * X, -X])
    for k, C in enumerate(lvlh_rotation(batch)):
        np.testing.assert_allclose(C, lvlh_rotation(batch[k]), atol=1e-16)


def test_relative_offset_round_trip():
    rng = np.random.default_rng(2)
    X = keplerian_to_inertial(GENERAL_ORBIT)
    A = gravity_acceleration(X[:3], MU, "j2")
    relative = rng.normal(size=(5, 6)) * np.array([0.1, 0.1, 0.1, 1e-4, 1e-4, 1e-4])
    offset = offset_from_relative(X, A, relative)
    # A rotation and a cross product each way: 1e-15 relative (a few eps of the 0.1 km, 1e-4 km/s scales).
    np.testing.assert_allclose(relative_from_offset(X, A, offset), relative, rtol=0, atol=1e-16)
    np.testing.assert_allclose(np.linalg.norm(offset[:, :3], axis=1), np.linalg.norm(relative[:, :3], axis=1))
    # The velocity as seen in the rotating frame: rho' = C (v + omega x r).
    C, w = lvlh_rotation(X), lvlh_angular_velocity(X, A)
    np.testing.assert_allclose(offset[0, 3:], C @ (relative[0, 3:] + np.cross(w, relative[0, :3])), atol=1e-19)


@pytest.fixture(scope="module")
def eccentric_j2_ephemeris():
    return TargetEphemeris(GENERAL_ORBIT, GENERAL_ORBIT.orbital_period_s)


def _skew_vector(S):
    return np.array([S[2, 1] - S[1, 2], S[0, 2] - S[2, 0], S[1, 0] - S[0, 1]]) / 2


def test_lvlh_angular_velocity_matches_finite_differences(eccentric_j2_ephemeris):
    # omega^ = C^T dC/dt.  dC/dt by the five-point central difference at h = 10 s: truncation
    # h^4 |omega|^5 / 30 ~ 1e-12 rad/s; the ephemeris' interpolation error in C (1e-11 rad) over 12 h adds
    # ~1e-13 rad/s.  omega_x (J2 turning the orbit plane) is ~1e-6 rad/s; atol 1e-11 rad/s checks it to 1e-5.
    dut = eccentric_j2_ephemeris
    h = 10.0
    omega_x_seen = []
    for t in np.linspace(30.0, dut.duration_s - 30.0, 13):
        C = dut.lvlh_rotation(t + h * np.array([-2, -1, 1, 2]))
        C_dot = (C[0] - 8 * C[1] + 8 * C[2] - C[3]) / (12 * h)
        expected = _skew_vector(dut.lvlh_rotation(t).T @ C_dot)
        omega = dut.lvlh_angular_velocity(t)
        np.testing.assert_allclose(omega, expected, rtol=0, atol=1e-11)
        omega_x_seen.append(abs(omega[0]))
    assert max(omega_x_seen) > 1e-7  # J2 does turn the plane here


def test_relative_velocity_is_the_rotating_frame_rate(eccentric_j2_ephemeris):
    # A straight line in ECI seen from the LVLH frame: v = d/dt (C^T rho) exactly, checked by the same
    # five-point difference (truncation ~h^4 |omega|^5 |rho| ~ 1e-13 km/s at h = 10 s).
    dut = eccentric_j2_ephemeris
    rho0, rho_dot = np.array([0.1, -0.2, 0.05]), np.array([1e-4, 2e-4, -3e-4])
    t, h = 2000.0, 10.0
    times = t + h * np.array([-2, -1, 1, 2])
    offsets = np.concatenate([rho0 + np.outer(times - t, rho_dot), np.tile(rho_dot, (4, 1))], axis=1)
    r = relative_from_offset(dut.inertial_state(times), dut.acceleration(times), offsets)[:, :3]
    finite = (r[0] - 8 * r[1] + 8 * r[2] - r[3]) / (12 * h)
    dut_state = relative_from_offset(dut.inertial_state(t), dut.acceleration(t), np.concatenate([rho0, rho_dot]))
    np.testing.assert_allclose(dut_state[3:], finite, rtol=0, atol=1e-12)


@pytest.mark.parametrize("eccentricity", [0.0, 0.05])
def test_ephemeris_matches_kepler_over_ten_orbits(eccentricity):
    # Two-body against Lagrange's f and g (exact).  The quintic Hermite's error bound at 60 s nodes,
    # h^6 max|R^(6)| / 46080 ~ 1.5e-8 km for the circular orbit (measured 1.7e-8; 2.4e-8 at e = 0.05 where
    # perigee raises the sixth derivative); the nodes' own error (order-10 extrapolation, rounding
    # accumulated over 926 intervals) measured 1e-8 km.  5e-8 km and 5e-9 km/s bound both.
    orbit = dataclasses.replace(GENERAL_ORBIT, eccentricity=eccentricity, model="two_body")
    duration = 10 * orbit.orbital_period_s
    dut = TargetEphemeris(orbit, duration)
    x0 = keplerian_to_inertial(orbit)
    times = np.linspace(0.0, duration, 97)
    expected = np.array([ref.kepler_propagate(x0, t) for t in times])
    actual = dut.inertial_state(times)
    np.testing.assert_allclose(actual[:, :3], expected[:, :3], rtol=0, atol=5e-8)
    np.testing.assert_allclose(actual[:, 3:], expected[:, 3:], rtol=0, atol=5e-9)


def test_ephemeris_under_j2_keeps_energy_and_polar_angular_momentum():
    # J2's field is static and axisymmetric: v^2/2 - U(r) and h_z are constants of the motion, to the
    # propagation's accuracy (position 2e-8 km ~ 3e-12 of |R|, 1e-9 km/s of |V|: relative ~1e-10).
    orbit = PlantParams(model="j2", eccentricity=0.01)
    duration = 10 * orbit.orbital_period_s
    dut = TargetEphemeris(orbit, duration)
    states = dut.inertial_state(np.linspace(0.0, duration, 101))
    energies = np.array([ref.energy(s, j2=True) for s in states])
    np.testing.assert_allclose(energies, energies[0], rtol=1e-9)
    h_z = np.cross(states[:, :3], states[:, 3:])[:, 2]
    np.testing.assert_allclose(h_z, h_z[0], rtol=1e-9)
    # ...while the Keplerian energy, without J2's potential, is not kept (J2 moves it by ~1e-3).
    kepler = np.array([ref.energy(s, j2=False) for s in states])
    assert np.ptp(kepler) > 1e3 * 1e-9 * abs(kepler[0])


def test_ephemeris_rejects_times_outside_its_span_and_the_hcw_plant():
    with pytest.raises(ValueError, match="plant.model must be one of"):
        TargetEphemeris(PlantParams(), 600.0)
    dut = TargetEphemeris(PlantParams(model="j2"), 600.0)
    dut.inertial_state([0.0, 600.0])
    for bad in (-1.0, 600.1, math.nan):
        with pytest.raises(ValueError, match="time_s"):
            dut.inertial_state(bad)


@pytest.mark.parametrize("beta_deg, theta0_deg", [(0.0, 0.0), (30.0, 45.0), (-60.0, 200.0)])
def test_inertial_sun_reproduces_the_circular_sun_model(beta_deg, theta0_deg):
    # About the paper's circular two-body orbit the LVLH frame turns at n about z, so the fixed ECI sun is
    # today's s(t).  Differences are the ephemeris' direction error, 2e-8 km / 6778 km ~ 3e-12 rad, and
    # n t rounding: atol 1e-10.
    orbit = PlantParams(model="two_body")
    duration = 3 * orbit.orbital_period_s
    dut = TargetEphemeris(orbit, duration)
    sun = dut.inertial_sun_direction(beta_deg, theta0_deg)
    np.testing.assert_allclose(sun, inertial_sun_direction(dut.lvlh_rotation(0.0), beta_deg, theta0_deg))
    np.testing.assert_allclose(np.linalg.norm(sun), 1.0, rtol=1e-15)
    times = np.linspace(0.0, duration, 200)
    model = table1_model(SensorParams(sun_elevation_deg=beta_deg, sun_initial_angle_deg=theta0_deg))
    np.testing.assert_allclose(dut.sun_direction_lvlh(times, sun), model.sun_direction(times), rtol=0, atol=1e-10)
