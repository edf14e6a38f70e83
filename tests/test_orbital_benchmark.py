"""The closed-loop benchmark's twins: the same scenario under the HCW truth, or blind to the shadow."""

import orbital_closed_loop as bench
import pytest

from drake_inspect.scenario import load_scenario


def test_the_hcw_twin_changes_the_truth_only():
    for name in ("j2.yaml", "eccentric.yaml"):
        scenario = load_scenario(bench.SCENARIOS / name)
        dut = bench.hcw_twin(scenario)
        assert scenario.plant.orbital and dut.plant.model == "hcw" and dut.plant.eccentricity == 0.0
        # Everything but the truth is the scenario's: the MPC, its margin, the sensor, the duration.
        assert (dut.mpc, dut.sensor, dut.duration_s) == (scenario.mpc, scenario.sensor, scenario.duration_s)
        assert dut.plant.semi_major_axis_km == scenario.plant.semi_major_axis_km


def test_the_blind_twin_needs_a_shadow():
    scenario = load_scenario(bench.SCENARIOS / "eclipse.yaml")
    dut = bench.blind_twin(scenario)
    assert scenario.mpc.predict_shadow and not dut.mpc.predict_shadow and dut.sensor == scenario.sensor
    with pytest.raises(ValueError, match="mpc.predict_shadow: false needs a shadow"):
        bench.blind_twin(load_scenario(bench.SCENARIOS / "j2.yaml"))
