import dataclasses
import json
from pathlib import Path

import numpy as np
import pytest
from pydrake.common.yaml import yaml_load_typed

from drake_inspect.scenario import Scenario, load_scenario

SCENARIOS = Path(__file__).resolve().parents[1] / "sims" / "scenarios"
PAPER = SCENARIOS / "paper.yaml"


def test_paper_yaml_has_every_field_and_equals_the_defaults():
    strict = yaml_load_typed(schema=Scenario, filename=str(PAPER), allow_schema_with_no_yaml=False)
    default = Scenario()
    np.testing.assert_allclose(strict.initial_state, default.initial_state, rtol=1e-15, atol=0)
    strict.initial_state = default.initial_state
    assert strict == default
    assert load_scenario(PAPER) == strict


def test_defaults_are_table1():
    s = Scenario()
    assert (s.time_step_s, s.mpc.horizon_steps, s.plant.agent_mass_kg) == (60.0, 8, 50.0)
    assert (s.mpc.min_distance_km, s.mpc.max_terminal_distance_km, s.mpc.max_thrust_N) == (0.05, 1.5, 1.0)
    assert (s.mpc.terminal_covariance_trace_km2, s.mpc.covariance_weight_per_km2) == (5e-6, 10.0)
    assert (s.sensor.variance_distance_scale, s.sensor.min_variance_km2, s.estimator.process_noise_km2) == (
        1e-5, 1e-8, 1e-6)  # fmt: skip
    np.testing.assert_allclose(s.initial_state, [0, 1, 0, 5.657e-4, 0, 1.1314e-4], rtol=1e-4)
    np.testing.assert_allclose(s.duration_s, 5553, atol=1)
    assert s.num_steps == 93
    # Progress counts the steps a simulation has passed: t = 2 dt reached (to rounding) is two, and t_f caps it.
    assert [s.steps_simulated(t) for t in (0.0, 59.9, 120.0 - 1e-12, 120.0, 1e9)] == [0, 0, 2, 2, 93]


def _write(tmp_path, text):
    path = tmp_path / "scenario.yaml"
    path.write_text(text)
    return path


def test_partial_file_keeps_other_defaults(tmp_path):
    scenario = load_scenario(_write(tmp_path, "mpc:\n  max_thrust_N: 2.0\n"))
    assert scenario.mpc.max_thrust_N == 2.0
    assert scenario.mpc.horizon_steps == 8


BAD = [
    ("plant:\n  agent_mass_kg: 0\n", "plant.agent_mass_kg must be > 0"),
    ("plant:\n  agent_mass_kg: -5\n", "plant.agent_mass_kg must be > 0"),
    ("time_step_s: 0\n", "time_step_s must be > 0"),
    ("mpc:\n  horizon_steps: 0\n", "mpc.horizon_steps must be an integer >= 1"),
    ("mpc:\n  snopt_hessian_frequency: -1\n", "mpc.snopt_hessian_frequency must be an integer >= 0"),
    ("sensor:\n  variance_distance_scale: -1.0e-5\n", "sensor.variance_distance_scale must be >= 0"),
    ("estimator:\n  process_noise_km2: -1.0e-6\n", "estimator.process_noise_km2 must be >= 0"),
    ("sensor:\n  min_variance_km2: 0\n", "sensor.min_variance_km2 must be > 0"),
    ("mpc:\n  max_thrust_N: abc\n", "mpc.max_thrust_N must be a number, got 'abc'"),
    ("mpc:\n  max_thrust_N: null\n", "mpc.max_thrust_N must be a number, got None"),
    ("mpc:\n  max_thrust_N: true\n", "mpc.max_thrust_N must be a number, got True"),
    ("mpc:\n  horizon_steps: 8.5\n", "mpc.horizon_steps must be an integer, got 8.5"),
    ("mpc:\n  solver: 3\n", "mpc.solver must be a string, got 3"),
    ("time_step_s: sixty\n", "time_step_s must be a number, got 'sixty'"),
    ("initial_state: [0, 1, null, 0, 0, 0]\n", r"initial_state\[2\] must be a number, got None"),
    (
        "estimator:\n  initial_covariance_km2: [[1, 0, 0], [0, x, 0], [0, 0, 1]]\n",
        r"estimator.initial_covariance_km2\[1\]\[1\] must be a number, got 'x'",
    ),
    ("sensor: 5\n", "sensor must be a mapping of fields, got 5"),
    ("sensor:\n  min_variance_km2: -1.0e-8\n", "sensor.min_variance_km2 must be > 0"),
    ("mpc:\n  min_distance_km: 2.0\n", "mpc.min_distance_km must be < mpc.max_terminal_distance_km"),
    ("mpc:\n  max_thrust_N: 0\n", "mpc.max_thrust_N must be > 0"),
    ("mpc:\n  max_thrust_N: -1\n", "mpc.max_thrust_N must be > 0"),
    (
        "estimator:\n  initial_covariance_km2: [[1, 0.5, 0], [0, 1, 0], [0, 0, 1]]\n",
        "estimator.initial_covariance_km2 must be symmetric",
    ),
    (
        "estimator:\n  initial_covariance_km2: [[1, 0, 0], [0, 0, 0], [0, 0, 1]]\n",
        "estimator.initial_covariance_km2 must be positive definite",
    ),
    ("initial_state: [0, .nan, 0, 0, 0, 0]\n", "initial_state must be finite"),
    ("initial_state: [0, 0.01, 0, 0, 0, 0]\n", "initial_state must lie outside the keep-out sphere"),
    ("initial_state: [0, 1, 0]\n", "initial_state must have 6 entries"),
    ("mpc:\n  max_trust_N: 1.0\n", r"\['max_trust_N'\] were unknown"),
    ("horizon: 8\n", r"\['horizon'\] were unknown"),
    ("mpc:\n  solver: fmincon\n", "mpc.solver must be one of"),
    # Angles from a normal or the boresight past 90 deg: a face seen or lit through the cube.
    ("sensor:\n  max_emission_angle_deg: 120\n", r"sensor.max_emission_angle_deg must be in \(0, 90\) deg, got 120"),
    ("sensor:\n  max_emission_angle_deg: 90\n", r"sensor.max_emission_angle_deg must be in \(0, 90\) deg"),
    ("sensor:\n  max_sun_incidence_deg: 150\n", r"sensor.max_sun_incidence_deg must be in \(0, 90\) deg"),
    ("sensor:\n  field_of_view_half_angle_deg: 90\n", r"sensor.field_of_view_half_angle_deg must be in \(0, 90\)"),
    ("sensor:\n  field_of_view_half_angle_deg: 120\n", r"sensor.field_of_view_half_angle_deg must be in \(0, 90\)"),
    ("sensor:\n  field_of_view_half_angle_deg: 0\n", r"sensor.field_of_view_half_angle_deg must be in \(0, 90\)"),
    # A 200 m cube (R_c = 173 m) inside the 50 m keep-out sphere; and a 50 m one, R_c = 43 m, 2 R_c > 50 m.
    ("sensor:\n  cube_side_length_km: 0.2\n", r"mpc.min_distance_km must be > 2 x the target's circumradius"),
    ("sensor:\n  cube_side_length_km: 0.03\n", r"circumradius sqrt\(3\)/2 sensor.cube_side_length_km = 0.0519615 km"),
]


def test_the_keep_out_margin_is_one_circumradius_beyond_the_cube(tmp_path):
    # r_min = 50 m holds a cube of side d iff 50 m > 2 sqrt(3)/2 d, d < 28.87 m.
    assert load_scenario(_write(tmp_path, "sensor:\n  cube_side_length_km: 0.0288\n")).mpc.min_distance_km == 0.05
    with pytest.raises(ValueError, match="circumradius"):
        load_scenario(_write(tmp_path, "sensor:\n  cube_side_length_km: 0.0289\n"))


@pytest.mark.parametrize("text", ["", "\n\n", "# nothing but a comment\n", "# one\n\n  # two\n", "---\n"])
def test_an_empty_or_comment_only_file_is_table_1(tmp_path, text):
    assert load_scenario(_write(tmp_path, text)) == Scenario()


@pytest.mark.parametrize("path", sorted(SCENARIOS.glob("*.yaml")), ids=lambda p: p.stem)
def test_every_shipped_scenario_validates(path):
    scenario = load_scenario(path)
    scenario.validate()


@pytest.mark.parametrize("text, message", BAD)
def test_bad_scenarios_name_the_field_and_rule(tmp_path, text, message):
    with pytest.raises(ValueError, match=message):
        load_scenario(_write(tmp_path, text))


def test_missing_file_is_a_clear_error(tmp_path):
    with pytest.raises(ValueError, match="does not exist"):
        load_scenario(tmp_path / "nope.yaml")


def test_scenario_is_a_plain_dataclass():
    assert dataclasses.is_dataclass(Scenario)
    assert Scenario().validate() is None


def test_yaml_forms_that_yaml_load_typed_converts_are_accepted(tmp_path):
    # PyYAML reads 2.0e-5 as a number but 2e-5 as a string, which Drake converts.
    scenario = load_scenario(
        _write(tmp_path, "mpc:\n  horizon_steps: 6.0\n  max_thrust_N: '2'\nsensor:\n  variance_distance_scale: 2e-5\n")
    )
    assert (scenario.mpc.horizon_steps, scenario.mpc.max_thrust_N, scenario.sensor.variance_distance_scale) == (
        6, 2.0, 2e-5)  # fmt: skip


def test_zero_process_noise_and_range_independent_sensor_are_valid(tmp_path):
    scenario = load_scenario(
        _write(tmp_path, "estimator:\n  process_noise_km2: 0\nsensor:\n  variance_distance_scale: 0\n")
    )
    assert (scenario.estimator.process_noise_km2, scenario.sensor.variance_distance_scale) == (0.0, 0.0)


@pytest.mark.parametrize(
    "group, field, value, message",
    [
        ("mpc", "max_thrust_N", "1.0", "mpc.max_thrust_N must be a number, got '1.0'"),
        ("mpc", "horizon_steps", None, "mpc.horizon_steps must be an integer"),
        ("mpc", "horizon_steps", 8.0, "mpc.horizon_steps must be an integer"),
        ("sensor", "min_variance_km2", None, "sensor.min_variance_km2 must be a number, got None"),
        ("estimator", "process_noise_km2", "1e-6", "estimator.process_noise_km2 must be a number"),
        ("plant", "agent_mass_kg", None, "plant.agent_mass_kg must be a number, got None"),
        (None, "time_step_s", "60", "time_step_s must be a number, got '60'"),
        (None, "initial_state", [0, 1, "0", 0, 0, 0], r"initial_state\[2\] must be a number, got '0'"),
        (None, "mpc", None, "mpc must be a MpcParams, got None"),
    ],
)
def test_python_built_scenarios_name_the_field_of_a_wrong_type(group, field, value, message):
    scenario = Scenario()
    target = scenario if group is None else getattr(scenario, group)
    setattr(target, field, value)
    with pytest.raises(ValueError, match=message):
        scenario.validate()
    if group is not None:
        with pytest.raises(ValueError, match=message):
            target.validate()


def test_numpy_numbers_are_accepted_and_the_scenario_still_serializes():
    scenario = Scenario(time_step_s=np.float32(60.0), initial_state=np.array(Scenario().initial_state))
    scenario.mpc = dataclasses.replace(scenario.mpc, horizon_steps=np.int64(8), max_iterations=np.int32(200))
    scenario.sensor.noise_seed = np.uint8(3)
    scenario.estimator.initial_covariance_km2 = np.eye(3)
    scenario.mpc.validate()  # each group accepts them as they are
    scenario.validate()
    assert scenario == Scenario(sensor=dataclasses.replace(Scenario().sensor, noise_seed=3))
    assert type(scenario.mpc.horizon_steps) is int and type(scenario.initial_state) is list
    # summary.json and a sweep's settings file hold the scenario.
    assert json.loads(json.dumps(dataclasses.asdict(scenario)))["mpc"]["horizon_steps"] == 8
