"""The smooth gates' widths, one per gate (delta_g = f (1 - |cos theta_g|)), and the one-sided weight."""

from pathlib import Path

import numpy as np
import pytest
from support import model_on, table1_model

from drake_inspect.mpc.params import MpcParams
from drake_inspect.scenario import load_scenario
from drake_inspect.sensing.gates import Smoothing, cosine_range, logistic
from drake_inspect.sensing.model import MeasurementModel
from drake_inspect.sensing.params import SensorParams
from drake_inspect.sensing.target import Target

EVERY_GATE = dict(self_occlusion=True, illumination=True, field_of_view=True, sun_exclusion=True)
CENTRED = MpcParams().smoothing
ONE_SIDED = CENTRED._replace(side="one_sided")


def _angles_off_boresight_deg(model, position_km) -> np.ndarray:
    # The angle between b = -r/|r| and the line of sight to each point, deg.
    r = np.asarray(position_km, dtype=float)
    sight = model.target.points_km(0.0) - r
    cosines = sight @ (-r / np.linalg.norm(r)) / np.linalg.norm(sight, axis=1)
    return np.rad2deg(np.arccos(np.clip(cosines, -1.0, 1.0)))


def test_a_camera_pointed_at_the_centre_weighs_points_within_one_degree_above_0_99_at_5_deg():
    dut = table1_model(SensorParams(field_of_view=True, field_of_view_half_angle_deg=5.0))
    directions = np.random.default_rng(0).normal(size=(20, 3))
    for direction in directions:
        r = 0.05 * direction / np.linalg.norm(direction)  # r_min: every corner within asin(0.866 m / 50 m)
        assert _angles_off_boresight_deg(dut, r).max() < 1.0
        assert dut.visible(r, 0.0).all()
        assert dut.visibility_weight(r, 0.0, CENTRED).min() > 0.99
        assert np.all(dut.visibility_weight(r, 0.0, ONE_SIDED) == 1.0)
    # One absolute delta = 0.05 on this gate's cosine margin (0.0038 wide) weighed them about 0.52, the bias of old.
    old = 0.05 / dut.gates.relative_widths["field_of_view"]
    assert dut.visibility_weight(r, 0.0, old).max() < 0.6


@pytest.mark.parametrize("half_angle_deg", [2.0, 5.0, 15.0, 45.0, 60.0])
def test_every_field_of_view_weighs_a_point_at_half_its_angle_above_0_99_and_its_edge_at_one_half(half_angle_deg):
    # One point, seen from 50 m at a chosen angle off the boresight (the target's centre).
    sensor = SensorParams(field_of_view=True, field_of_view_half_angle_deg=half_angle_deg)
    distance = 0.05

    def model_at(angle_deg):
        off = distance * np.tan(np.deg2rad(angle_deg))
        return model_on(sensor, Target(points_km=[[0.0, off, 0.0]]))

    r = [distance, 0.0, 0.0]
    np.testing.assert_allclose(_angles_off_boresight_deg(model_at(half_angle_deg / 2), r), half_angle_deg / 2)
    assert model_at(half_angle_deg / 2).visibility_weight(r, 0.0, CENTRED)[0] > 0.99
    # At the edge the centred weight is 1/2 whatever the angle (to the float rounding of the angle, 1e-12).
    np.testing.assert_allclose(model_at(half_angle_deg).visibility_weight(r, 0.0, CENTRED)[0], 0.5, atol=1e-6)
    # Three widths outside in angle (a width is delta_g / sin theta_g there), about sig(-3) = 0.047 at every angle.
    width_deg = np.rad2deg(
        CENTRED.fraction * (1 - np.cos(np.deg2rad(half_angle_deg))) / np.sin(np.deg2rad(half_angle_deg))
    )
    assert model_at(half_angle_deg + 3 * width_deg).visibility_weight(r, 0.0, CENTRED)[0] < 0.06


def test_a_60_deg_gate_keeps_the_absolute_width_of_old_bit_for_bit():
    # delta_g = delta exactly at 60 deg: the geometry scenarios whose gates are all at 60 deg run as before.
    dut = table1_model(SensorParams(self_occlusion=True, illumination=True, sun_initial_angle_deg=30.0))
    assert dut.gates.widths(CENTRED)["self_occlusion"] == dut.gates.widths(CENTRED)["illumination"] == 0.05
    rng = np.random.default_rng(4)
    for r in 0.03 * rng.normal(size=(20, 3)):
        margins, gradients = dut.gates.margins(r, dut.geometry(0.0))
        face = dut.target.face_mask.astype(float)
        for name in ("self_occlusion", "illumination"):
            face = face * logistic(margins[name] / 0.05)
        np.testing.assert_array_equal(dut.visibility_weight(r, 0.0, CENTRED), 1.0 - np.prod(1.0 - face, axis=-1))


def test_the_one_sided_weight_never_exceeds_the_hard_gate_and_the_centred_one_does():
    dut = table1_model(SensorParams(noise_model="range_bearing", sun_elevation_deg=20.0, **EVERY_GATE))
    rng = np.random.default_rng(1)
    exceeded = 0
    for _ in range(300):
        direction = rng.normal(size=3)
        r = rng.uniform(0.002, 0.2) * direction / np.linalg.norm(direction)
        t = rng.uniform(0.0, 5400.0)
        hard = dut.visible(r, t).astype(float)
        one_sided = dut.visibility_weight(r, t, ONE_SIDED)
        assert np.all(one_sided <= hard) and np.all((0 <= one_sided) & (one_sided <= 1))
        exceeded += np.count_nonzero(dut.visibility_weight(r, t, CENTRED) > hard)
    assert exceeded > 0, "the centred weight credits hidden points (it is not a bound), or the draws miss every edge"


@pytest.mark.parametrize("side", ["centred", "one_sided"])
def test_the_weights_gradient_matches_finite_differences_and_stays_finite(side):
    dut = table1_model(SensorParams(noise_model="range_bearing", sun_initial_angle_deg=20.0, **EVERY_GATE))
    smoothing = Smoothing(0.3, side)  # wide, so the random positions land inside some transitions
    rng = np.random.default_rng(2)
    inside = 0
    for _ in range(40):
        r = 0.004 * rng.normal(size=3) + np.array([0.005, -0.003, 0.002])
        geometry = dut.geometry(300.0)
        weight, gradient = dut.visibility_weight_gradient(r, geometry, smoothing)
        assert np.isfinite(gradient).all()
        numeric = np.zeros_like(gradient)
        step = 1e-9  # km: the smoothstep's second derivative jumps at its ends, so central differences stay O(step)
        for i in range(3):
            up, down = r.copy(), r.copy()
            up[i] += step
            down[i] -= step
            numeric[:, i] = (
                dut.visibility_weight_gradient(up, geometry, smoothing)[0]
                - dut.visibility_weight_gradient(down, geometry, smoothing)[0]
            ) / (2 * step)
        np.testing.assert_allclose(gradient, numeric, rtol=1e-4, atol=1e-5 * max(np.abs(numeric).max(), 1.0))
        inside += np.count_nonzero((weight > 1e-3) & (weight < 1 - 1e-3))
    assert inside > 0


def test_the_field_of_view_gate_cannot_fail_beyond_its_reach():
    for half_angle in (5.0, 15.0):
        dut = table1_model(SensorParams(field_of_view=True, field_of_view_half_angle_deg=half_angle))
        reach = dut.field_of_view_reach_km
        np.testing.assert_allclose(reach, np.sqrt(3) / 2 * 1e-3 / np.sin(np.deg2rad(half_angle)))
        rng = np.random.default_rng(3)
        for direction in rng.normal(size=(200, 3)):
            assert dut.visible(1.0001 * reach * direction / np.linalg.norm(direction), 0.0).all()
        # Inside it the gate acts: from r perpendicular to corner (+, +, +), that corner is atan(R / |r|) off.
        r = 0.9 * reach * np.cos(np.deg2rad(half_angle)) * np.array([1.0, -1.0, 0.0]) / np.sqrt(2)
        assert not dut.visible(r, 0.0).all()


def test_no_shipped_scenario_puts_r_min_inside_the_field_of_view_gates_reach():
    # docs/gates.md: with the boresight on the target's centre the gate never acts beyond R / sin(theta_fov).
    with_field_of_view = 0
    for path in sorted((Path(__file__).parents[1] / "sims" / "scenarios").glob("*.yaml")):
        scenario = load_scenario(path)
        if scenario.sensor.field_of_view:
            with_field_of_view += 1
            model = MeasurementModel.from_scenario(scenario)
            assert model.field_of_view_reach_km < scenario.mpc.min_distance_km, path.name
            # Its comment quotes the reach.
            assert f"never fails beyond {1e3 * model.field_of_view_reach_km:.3g} m" in path.read_text(), path.name
    assert with_field_of_view >= 1


def _docs_table_row(name: str, angle_deg: float, sign: float) -> str:
    # sign: +1 for a cone that passes about its axis, -1 for the sun exclusion (its axis, the sun, fails).
    cosine_range = 1 - abs(np.cos(np.deg2rad(angle_deg)))
    width = CENTRED.fraction * cosine_range
    angular_width = np.rad2deg(width / np.sin(np.deg2rad(angle_deg)))
    old = CENTRED.weight(sign * cosine_range, CENTRED.width)  # one absolute delta for every gate, as before
    new = CENTRED.weight(sign * cosine_range, width)
    numbers = f"{angle_deg:g} | {cosine_range:.3g} | {width:.3g} | {angular_width:.3g} | {old:.5g} | {new:.5g}"
    return f"| {name} | {numbers} |"


def test_the_docs_table_of_widths_is_the_gates_own():
    scenario = load_scenario(Path(__file__).parents[1] / "sims" / "scenarios" / "sunlit.yaml")
    sensor = scenario.sensor
    rows = [
        _docs_table_row("emission (self-occlusion)", sensor.max_emission_angle_deg, 1),
        _docs_table_row("sun incidence (illumination)", sensor.max_sun_incidence_deg, 1),
        _docs_table_row("field of view, sunlit.yaml", sensor.field_of_view_half_angle_deg, 1),
        _docs_table_row("field of view, issue 17's 5 deg", 5.0, 1),
        _docs_table_row("sun exclusion, sunlit.yaml", sensor.sun_exclusion_angle_deg, -1),
    ]
    doc = (Path(__file__).parents[1] / "docs" / "gates.md").read_text()
    for row in rows:
        assert row in doc, row
    # The reach quoted for the 1 m cube at 15 and 5 deg, and the corners' largest angle at r_min.
    for half_angle, quoted in ((15.0, "3.35 m at\n15 deg"), (5.0, "9.94 m at 5 deg")):
        dut = table1_model(SensorParams(field_of_view=True, field_of_view_half_angle_deg=half_angle))
        assert quoted in doc and f"{1e3 * dut.field_of_view_reach_km:.3g} m" in quoted
    largest = np.rad2deg(np.arcsin(np.sqrt(3) / 2 * sensor.cube_side_length_km / scenario.mpc.min_distance_km))
    assert f"within {largest:.2f} deg" in doc


def test_the_docs_far_tail_credit_is_the_models():
    # docs/gates.md: the centred weight ten widths outside an edge, and one weighted update of the paper's prior by
    # it, for sunlit.yaml's point 0 seen from (r_min, 0, 0).
    scenario = load_scenario(Path(__file__).parents[1] / "sims" / "scenarios" / "sunlit.yaml")
    model = MeasurementModel.from_scenario(scenario)
    weight = float(CENTRED.weight(-cosine_range(60.0), CENTRED.fraction * cosine_range(60.0)))
    noise = model.noise_covariance(np.array([scenario.mpc.min_distance_km, 0.0, 0.0]), model.target.points_km(0.0))[0]
    posterior = np.linalg.inv(np.eye(3) + weight * np.linalg.inv(noise))
    cross, _, along = np.linalg.eigvalsh(posterior)
    noise_cross, _, noise_along = np.linalg.eigvalsh(noise)
    doc = (Path(__file__).parents[1] / "docs" / "gates.md").read_text()
    quoted = (
        f"sig(-10) = {weight:.3g}",
        f"(cross-range variance {noise_cross:.3g} km^2, range {noise_along:.3g} km^2)",
        f"from 1 to {cross:.3g} km^2 and its range variance to {along:.3g}",
        f"its trace from 3 to {np.trace(posterior):.3g} km^2",
    )
    for text in quoted:
        assert text in " ".join(doc.split()), text


def test_the_smoothing_side_and_a_zero_exclusion_angle_are_refused():
    with pytest.raises(ValueError, match="mpc.visibility_smoothing_side"):
        MpcParams(visibility_smoothing_side="both").validate()
    # 0 deg excludes nothing and would give the gate no width.
    with pytest.raises(ValueError, match=r"sensor.sun_exclusion_angle_deg must be in \(0, 180\)"):
        SensorParams(sun_exclusion=True, sun_exclusion_angle_deg=0.0).validate()
    with pytest.raises(ValueError, match="smoothing side"):
        Smoothing(0.05, "both").weight(0.1, 0.05)
