import math

import numpy as np
import pytest
from support import table1_model

from drake_inspect.dynamics.ephemeris import TargetEphemeris
from drake_inspect.dynamics.orbit import EARTH_RADIUS_KM
from drake_inspect.dynamics.params import PlantParams
from drake_inspect.sensing.params import SensorParams
from drake_inspect.sensing.shadow import (
    ASTRONOMICAL_UNIT_KM,
    SUN_RADIUS_KM,
    earth_angular_radius_rad,
    illuminated_fraction,
    in_shadow,
    shadow_margin_rad,
    sun_nadir_angle_rad,
)

PLANT = PlantParams()
RADIUS_KM = PLANT.semi_major_axis_km
#: alpha_E = arcsin(R_E / r): 70.2 deg at 6778 km, the critical beta.
CRITICAL_BETA_RAD = math.asin(EARTH_RADIUS_KM / RADIUS_KM)
#: Samples per orbit, uniform in time (= in phase on a circular orbit).  A shadow is one interval, so
#: counting samples misplaces each of its two ends by less than one sample: |error| < 2 / N.
SAMPLES = 20000


def _circular_sun(beta_deg: float) -> np.ndarray:
    # Today's circular-orbit sun over one period, sampled at k T / N.
    times = np.arange(SAMPLES) * PLANT.orbital_period_s / SAMPLES
    return table1_model(SensorParams(sun_elevation_deg=beta_deg)).sun_direction(times)


def _shadow_fraction(beta_deg: float, model: str = "cylindrical") -> float:
    return float(np.mean(in_shadow(_circular_sun(beta_deg), RADIUS_KM, model)))


def test_beta_zero_shadow_fraction_is_the_formula():
    expected = math.acos(math.sqrt(1 - (EARTH_RADIUS_KM / RADIUS_KM) ** 2)) / math.pi
    np.testing.assert_allclose(expected, 0.3901, atol=1e-4)  # the 39%
    # Sampling is the only error (the sun model is closed form): < 2 / N = 1e-4, within the 1e-3.
    np.testing.assert_allclose(_shadow_fraction(0.0), expected, atol=2 / SAMPLES)


def test_beta_zero_shadow_fraction_from_the_orbital_ephemeris():
    # The same through the two-body ephemeris and a sun fixed in ECI: the ephemeris' direction error
    # (3e-12 rad) is far below one sample (2 pi / N = 3e-4 rad), so the bound stays 2 / N.
    orbit = PlantParams(model="two_body")
    period = orbit.orbital_period_s
    dut = TargetEphemeris(orbit, period)
    times = np.arange(SAMPLES) * period / SAMPLES
    sun = dut.sun_direction_lvlh(times, dut.inertial_sun_direction(0.0, 0.0))
    fraction = np.mean(in_shadow(sun, dut.radius_km(times), "cylindrical"))
    np.testing.assert_allclose(fraction, CRITICAL_BETA_RAD / math.pi, atol=2 / SAMPLES)


@pytest.mark.parametrize("beta_deg", [20.0, 50.0, 70.0])
def test_shadow_fraction_below_the_critical_beta(beta_deg):
    # In shadow iff the sun is within alpha_E of nadir: cos(beta) cos(phi) > cos(alpha_E), so the shadow
    # spans 2 phi with cos(phi) = cos(alpha_E) / cos(beta).
    expected = math.acos(math.cos(CRITICAL_BETA_RAD) / math.cos(math.radians(beta_deg))) / math.pi
    np.testing.assert_allclose(_shadow_fraction(beta_deg), expected, atol=2 / SAMPLES)
    np.testing.assert_allclose(_shadow_fraction(-beta_deg), expected, atol=2 / SAMPLES)


def test_no_shadow_at_or_above_the_critical_beta_and_some_just_below():
    critical_deg = math.degrees(CRITICAL_BETA_RAD)
    np.testing.assert_allclose(critical_deg, 70.22, atol=0.01)
    # Exactly at alpha_E the orbit grazes the shadow at one instant (a graze counts as lit); which side
    # rounding puts that instant on is chance, so "at" is tested 1e-9 rad (2e-4 arcsec) above it.
    for beta_deg in (critical_deg + math.degrees(1e-9), 75.0, 90.0):
        assert _shadow_fraction(beta_deg) == 0.0
        assert _shadow_fraction(-beta_deg) == 0.0
    # 0.05 deg below: a shadow of 2 acos(cos(alpha_E) / cos(beta)) = 2 x 2.1 deg of phase, ~47 samples.
    assert _shadow_fraction(critical_deg - 0.05) > 40 / SAMPLES
    margins = shadow_margin_rad(_circular_sun(critical_deg - 0.05), RADIUS_KM)
    np.testing.assert_allclose(margins.min(), -math.radians(0.05), rtol=1e-3)


def test_conical_shadow_umbra_and_penumbra():
    alpha_s = math.asin(SUN_RADIUS_KM / ASTRONOMICAL_UNIT_KM)
    np.testing.assert_allclose(math.degrees(alpha_s), 0.2665, atol=1e-4)
    nu = illuminated_fraction(_circular_sun(0.0), RADIUS_KM, "conical")
    assert np.all((nu >= 0) & (nu <= 1))
    # Umbra: theta < alpha_E - alpha_S, within 2 / N of its formula.
    np.testing.assert_allclose(np.mean(nu == 0), (CRITICAL_BETA_RAD - alpha_s) / math.pi, atol=2 / SAMPLES)
    # The penumbra's darkening is nearly odd about the limb (the limb's curvature, alpha_S / alpha_E, breaks
    # it by < 1e-3 of the penumbra's 2 alpha_S / pi = 3e-3): the mean darkness is the cylindrical fraction to
    # ~1e-6, plus the samples' 1 / N each side of a smooth edge.
    np.testing.assert_allclose(1 - np.mean(nu), CRITICAL_BETA_RAD / math.pi, atol=1e-5)
    # Halfway through the penumbra half the sun is seen; the lit fraction rises monotonically across it.
    edge = np.linspace(CRITICAL_BETA_RAD - 1.2 * alpha_s, CRITICAL_BETA_RAD + 1.2 * alpha_s, 101)
    sun = np.stack([-np.cos(edge), np.sin(edge), np.zeros_like(edge)], axis=-1)
    across = illuminated_fraction(sun, RADIUS_KM, "conical")
    assert np.all(np.diff(across) >= 0) and across[0] == 0 and across[-1] == 1
    np.testing.assert_allclose(across[50], 0.5, atol=1e-3)
    # Conical and cylindrical agree away from the penumbra.
    cylinder = illuminated_fraction(sun, RADIUS_KM, "cylindrical")
    outside = np.abs(edge - CRITICAL_BETA_RAD) > alpha_s
    np.testing.assert_array_equal(across[outside], cylinder[outside])


def test_angles_and_margin():
    r = np.array([7000.0, 8000.0])
    np.testing.assert_allclose(earth_angular_radius_rad(r), np.arcsin(EARTH_RADIUS_KM / r))
    # Straight down, straight up, and beside: theta from the nadir -x.
    sun = np.array([[-1.0, 0, 0], [1.0, 0, 0], [0, 0, 1.0]])
    np.testing.assert_allclose(sun_nadir_angle_rad(sun), [0.0, math.pi, math.pi / 2])
    np.testing.assert_allclose(
        shadow_margin_rad(sun, 7000.0), [0.0, math.pi, math.pi / 2] - np.arcsin(EARTH_RADIUS_KM / 7000)
    )
    np.testing.assert_array_equal(in_shadow(sun, 7000.0, "cylindrical"), [True, False, False])
    np.testing.assert_array_equal(illuminated_fraction(sun, 7000.0, "none"), [1.0, 1.0, 1.0])
    assert float(illuminated_fraction(sun[0], 7000.0, "cylindrical")) == 0.0  # one direction, a scalar result


def test_rejects_unknown_model_and_radius_inside_earth():
    with pytest.raises(ValueError, match="model must be one of"):
        illuminated_fraction([-1.0, 0, 0], 7000.0, "umbra")
    with pytest.raises(ValueError, match="target_radius_km must exceed"):
        illuminated_fraction([-1.0, 0, 0], 6000.0, "cylindrical")
