import dataclasses
import math

import numpy as np
import pytest
from support import table1_model

from drake_inspect.dynamics.ephemeris import TargetEphemeris
from drake_inspect.dynamics.orbit import EARTH_RADIUS_KM
from drake_inspect.dynamics.params import PlantParams
from drake_inspect.mpc.program import InspectionMpcProgram
from drake_inspect.scenario import Scenario
from drake_inspect.sensing.model import MeasurementModel
from drake_inspect.sensing.params import SensorParams
from drake_inspect.sensing.shadow import in_shadow
from drake_inspect.sensing.sunlight import Sunlight

PLANT = PlantParams()
PERIOD = PLANT.orbital_period_s
#: alpha_E at 6778 km: the shadow spans theta in (pi - alpha_E, pi + alpha_E) of the circular sun at beta = 0.
ALPHA_E = math.asin(EARTH_RADIUS_KM / PLANT.semi_major_axis_km)
#: sunlit.yaml's gates (isotropic noise: enough for the gates) with Earth's cylindrical shadow.
ECLIPSE_SENSOR = SensorParams(
    self_occlusion=True, illumination=True, field_of_view=True, sun_exclusion=True, shadow_model="cylindrical"
)


def test_circular_sun_is_the_closed_form_bit_for_bit():
    # HCW runs must keep their bits: the circular sun is the formula of the HCW sun model, exactly.
    sensor = SensorParams(sun_elevation_deg=20.0, sun_initial_angle_deg=30.0)
    dut = Sunlight(sensor, PLANT)
    t = np.linspace(0.0, 2 * PERIOD, 37)
    theta = np.deg2rad(30.0) + PLANT.mean_motion_rad_s * t
    beta = np.deg2rad(20.0)
    expected = np.stack(
        [np.cos(beta) * np.cos(theta), -np.cos(beta) * np.sin(theta), np.full_like(theta, np.sin(beta))], -1
    )
    np.testing.assert_array_equal(dut.direction(t), expected)
    np.testing.assert_array_equal(dut.radius_km(t), np.full(t.shape, 6778.0))
    assert dut.sunlit(t).all() and dut.shadow_intervals(2 * PERIOD).shape == (0, 2)
    assert dut.without_shadow() is dut


def test_cylindrical_shadow_at_beta_zero_on_the_circular_orbit():
    # theta_0 = 0: the sun is at nadir at T/2, so the shadow is T/2 -+ alpha_E / n.  The grid (1 s) puts
    # each edge at the first grid time past it: within 1 s.
    dut = Sunlight(dataclasses.replace(ECLIPSE_SENSOR), PLANT)
    intervals = dut.shadow_intervals(PERIOD)
    half = ALPHA_E / PLANT.mean_motion_rad_s
    np.testing.assert_allclose(intervals, [[PERIOD / 2 - half, PERIOD / 2 + half]], atol=1.0)
    t = np.linspace(0.0, PERIOD, 501)
    np.testing.assert_array_equal(dut.sunlit(t), ~in_shadow(dut.direction(t), 6778.0, "cylindrical"))
    # A run's start inside the shadow is cut at 0 and its end at t_f.
    inside = Sunlight(dataclasses.replace(ECLIPSE_SENSOR, sun_initial_angle_deg=180.0), PLANT)
    np.testing.assert_allclose(inside.shadow_intervals(100.0), [[0.0, 100.0]])
    # The same sun without the shadow.
    np.testing.assert_array_equal(dut.without_shadow().direction(t), dut.direction(t))
    assert dut.without_shadow().sunlit(t).all()


def test_orbital_sun_follows_the_ephemeris():
    orbit = PlantParams(model="j2", eccentricity=0.01, raan_deg=40.0)
    ephemeris = TargetEphemeris(orbit, 3 * PERIOD)
    dut = Sunlight(dataclasses.replace(ECLIPSE_SENSOR, sun_elevation_deg=10.0), ephemeris)
    t = np.linspace(0.0, 3 * PERIOD, 50)
    sun = ephemeris.inertial_sun_direction(10.0, 0.0)
    np.testing.assert_array_equal(dut.direction(t), ephemeris.sun_direction_lvlh(t, sun))
    np.testing.assert_array_equal(dut.radius_km(t), ephemeris.radius_km(t))
    np.testing.assert_array_equal(dut.sunlit(t), ~in_shadow(dut.direction(t), dut.radius_km(t), "cylindrical"))
    assert len(dut.shadow_intervals(3 * PERIOD)) == 3
    with pytest.raises(ValueError, match=r"plant.model = 'j2': an orbital truth's sun needs its TargetEphemeris"):
        Sunlight(ECLIPSE_SENSOR, orbit)


def test_scenario_model_spans_the_run_and_the_horizon():
    # The prediction asks up to (M + N) dt (a solve at t_f = M dt too) and the certificate one coast step
    # further: the ephemeris reaches (M + N + 1) dt and refuses beyond.  Three steps of dt exactly: the run
    # solves at t_f = 180 s as well (sims' --duration 180).
    scenario = Scenario(plant=PlantParams(model="two_body"))
    scenario = scenario.with_overrides(duration_s=3 * scenario.time_step_s)
    dut = MeasurementModel.from_scenario(scenario)
    reach = (scenario.num_steps + scenario.mpc.horizon_steps + 1) * scenario.time_step_s
    assert reach == 720.0
    assert dut.sunlight.orbit.duration_s == reach
    dut.sun_direction(reach)
    with pytest.raises(ValueError, match="time_s must be in"):
        dut.sun_direction(reach + 1.0)


def test_shadow_switches_the_illumination_gate_off_for_every_point():
    dut = table1_model(ECLIPSE_SENSOR)
    lit = table1_model(dataclasses.replace(ECLIPSE_SENSOR, shadow_model="none"))
    # Along +x of the sun at t = 0 (in sunlight) the gates see points; at T/2 the sun is behind Earth.
    position = np.array([0.1, 0.0, 0.0])
    np.testing.assert_array_equal(dut.visible(position, 0.0), lit.visible(position, 0.0))
    assert dut.visible(position, 0.0).any() and not dut.hidden_by_shadow(position, 0.0).any()
    # At T/2 the sun is at nadir (-x); from -x the camera sees the lit -x face without the shadow.
    behind = -position
    assert lit.visible(behind, PERIOD / 2).any()
    assert not dut.visible(behind, PERIOD / 2).any()
    np.testing.assert_array_equal(dut.hidden_by_shadow(behind, PERIOD / 2), lit.visible(behind, PERIOD / 2))
    assert not dut.visible_through_faces(behind, PERIOD / 2).any()
    assert lit.visible_through_faces(behind, PERIOD / 2).any()
    # The smooth weights and their gradients vanish too; in sunlight they are the unshadowed model's.
    weights, gradients = dut.visibility_weight_gradient(behind, dut.geometry(PERIOD / 2), 0.05)
    assert not weights.any() and not gradients.any()
    assert lit.visibility_weight(behind, PERIOD / 2, 0.05).max() > 0.5
    np.testing.assert_array_equal(
        dut.visibility_weight(position, 0.0, 0.05), lit.visibility_weight(position, 0.0, 0.05)
    )
    # Batched geometries carry the shadow per stage.
    times = np.array([0.0, PERIOD / 2])
    geometries = dut.geometries(times)
    np.testing.assert_array_equal(geometries.sunlit, [1.0, 0.0])
    batched, _ = dut.visibility_weight_gradient(np.stack([behind, behind]), geometries, 0.05)
    np.testing.assert_array_equal(batched[1], 0.0)


def test_shadow_needs_the_illumination_gate_and_a_known_model():
    with pytest.raises(ValueError, match=r"^sensor.shadow_model = 'cylindrical' needs sensor.illumination: true"):
        SensorParams(shadow_model="cylindrical").validate("sensor")
    with pytest.raises(ValueError, match=r"^sensor.shadow_model must be one of \['none', 'cylindrical', 'conical'\]"):
        SensorParams(illumination=True, shadow_model="umbra").validate("sensor")
    scenario = Scenario()
    scenario.mpc.predict_shadow = False
    with pytest.raises(ValueError, match=r"^mpc.predict_shadow: false needs a shadow"):
        scenario.validate()


def test_the_prediction_knows_the_shadow_unless_blind():
    # The horizon from just before the shadow: its stages in shadow weigh every point 0, so the plan
    # counts on no measurement there; with mpc.predict_shadow false the same stages weigh them as lit.
    scenario = Scenario(sensor=dataclasses.replace(ECLIPSE_SENSOR))
    model = MeasurementModel.from_scenario(scenario)
    dut = InspectionMpcProgram.from_scenario(scenario, model)
    assert dut.model is model and dut.full_blocks
    entry = model.sunlight.shadow_intervals(PERIOD)[0, 0]
    start = scenario.time_step_s * math.floor(entry / scenario.time_step_s - 3)
    horizon = dut.prediction.horizon
    horizon.set_start(start, np.tile(np.eye(3), (8, 1, 1)))
    # Hold the agent where the camera sees points on the lit side (the sun's direction there, 100 m out).
    positions = 0.1 * model.sun_direction(start + scenario.time_step_s * np.arange(1, 9))
    stages_dark = ~model.sunlight.sunlit(start + scenario.time_step_s * np.arange(1, 9))
    assert stages_dark.any() and not stages_dark.all()
    weights = horizon.evaluate(positions).weights
    np.testing.assert_array_equal(weights[stages_dark], 0.0)
    blind_scenario = dataclasses.replace(scenario, mpc=dataclasses.replace(scenario.mpc, predict_shadow=False))
    blind = InspectionMpcProgram.from_scenario(blind_scenario, model)
    assert blind.model is not model and blind.model.sunlight.shadow_model == "none"
    blind.prediction.horizon.set_start(start, np.tile(np.eye(3), (8, 1, 1)))
    blind_weights = blind.prediction.horizon.evaluate(positions).weights
    assert blind_weights[stages_dark].max() > 0.5
    np.testing.assert_array_equal(blind_weights[~stages_dark], weights[~stages_dark])


def test_j2_turns_the_orbit_plane_under_the_fixed_sun():
    # The sun starts on the ascending node (theta_0 = 0, beta = 0; Omega = omega = nu_0 = 0).  J2 regresses
    # the node at dOmega/dt = -(3/2) n J2 (R_E / a)^2 cos i, so beta = asin(sin i sin(Delta Omega)) after ten
    # orbits (-2.52 deg here); J2's short-period terms, of order J2 (R_E / a)^2 ~ 1e-3 rad, bound the rest.
    # Two-body keeps the plane: beta stays 0 to the ephemeris' direction error (3e-12 rad).
    j2 = PlantParams(model="j2")
    duration = 10 * j2.orbital_period_s
    node_turn = -1.5 * j2.mean_motion_rad_s * 1.08262668e-3 * (EARTH_RADIUS_KM / 6778.0) ** 2
    node_turn *= math.cos(math.radians(51.6)) * duration
    expected = math.asin(math.sin(math.radians(51.6)) * math.sin(node_turn))
    sensor = SensorParams(illumination=True)
    for orbit, beta in ((j2, expected), (PlantParams(model="two_body"), 0.0)):
        dut = Sunlight(sensor, TargetEphemeris(orbit, duration))
        np.testing.assert_allclose(math.asin(dut.direction(duration)[2]), beta, rtol=0, atol=1e-3)
