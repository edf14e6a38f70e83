import math

import numpy as np
import pytest

from drake_inspect.dynamics.hcw import HcwPlantParams
from drake_inspect.dynamics.params import ORBIT_ELEMENTS, PLANT_MODELS, PlantParams


def test_defaults_are_the_paper_orbit_under_hcw():
    dut = PlantParams()
    dut.validate()
    assert dut.model == "hcw" and not dut.orbital and PLANT_MODELS == ("hcw", "two_body", "j2")
    assert (dut.semi_major_axis_km, dut.eccentricity, dut.inclination_deg) == (6778.0, 0.0, 51.6)
    # The HCW model's parameters are the plant section's own (one owner of mu, a and the mass).
    assert isinstance(dut, HcwPlantParams)
    assert dut.mean_motion_rad_s == HcwPlantParams().mean_motion_rad_s
    # The two-body period of the orbital truths is HCW's 2 pi / n.
    j2 = PlantParams(model="j2")
    assert j2.orbital
    # 2 pi / sqrt(mu / a^3) and 2 pi sqrt(a^3 / mu) round differently: a few eps.
    np.testing.assert_allclose(
        j2.orbital_period_s, 2 * math.pi * math.sqrt(6778.0**3 / j2.gravitational_parameter_km3_s2), rtol=1e-15
    )


@pytest.mark.parametrize(
    "field, value, rule",
    [
        ("model", "j4", "one of"),
        ("semi_major_axis_km", 0.0, "> 0"),
        ("semi_major_axis_km", 6000.0, "perigee"),
        ("eccentricity", -0.1, r"\[0, 1\)"),
        ("eccentricity", 1.0, r"\[0, 1\)"),
        ("eccentricity", 0.06, "perigee"),  # a (1 - e) = 6371 km < R_E
        ("inclination_deg", 181.0, r"\[0, 180\]"),
        ("raan_deg", math.nan, "finite"),
        ("argument_of_perigee_deg", math.inf, "finite"),
        ("true_anomaly_deg", "10", "number"),
    ],
)
def test_orbital_validate_names_the_field_and_rule(field, value, rule):
    dut = PlantParams(model="j2", **({} if field == "model" else {field: value}))
    if field == "model":
        dut.model = value
    with pytest.raises(ValueError, match=rule) as error:
        dut.validate("plant")
    assert str(error.value).startswith("plant.") and f"plant.{field}" in str(error.value)


@pytest.mark.parametrize("field", ORBIT_ELEMENTS)
def test_an_element_without_effect_under_hcw_is_an_error(field):
    # Under hcw only a (through n) matters; any other element away from its default would be ignored.
    changed = PlantParams(**{field: getattr(PlantParams(), field) + 0.01})
    with pytest.raises(ValueError, match=rf"^plant\.{field} = .* has no effect under plant\.model = 'hcw'"):
        changed.validate("plant")
    # The same value is taken under the orbital truths.
    PlantParams(model="two_body", **{field: getattr(changed, field)}).validate("plant")
