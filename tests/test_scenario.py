import dataclasses
from pathlib import Path

import numpy as np
import pytest
from pydrake.common.yaml import yaml_load_typed

from drake_inspect.scenario import Scenario, load_scenario

PAPER = Path(__file__).resolve().parents[1] / "sims" / "scenarios" / "paper.yaml"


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
    ("sensor:\n  variance_distance_scale: 0\n", "sensor.variance_distance_scale must be > 0"),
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
]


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
