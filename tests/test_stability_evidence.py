"""The invariance study, the reachable terminal covariance, and docs/stability.md against their JSON."""

import json
from pathlib import Path

import numpy as np
import reachable_covariance
import stability

from drake_inspect.dynamics.hcw import HcwPlantParams, natural_motion_state
from drake_inspect.mpc.terminal_covariance import isotropic_reach_km, isotropic_steady_trace, steady_coast_traces
from drake_inspect.mpc.terminal_set import SHELL_SMOOTHING
from drake_inspect.scenario import load_scenario
from drake_inspect.sensing.model import MeasurementModel
from drake_inspect.studies.invariance import coast_extremes, invariance_study

ROOT = Path(__file__).resolve().parents[1]
SAFE = ROOT / "sims" / "scenarios" / "safe.yaml"
N_RAD_S = HcwPlantParams().mean_motion_rad_s


def test_states_in_the_set_never_leave_the_shell(tmp_path):
    scenario = load_scenario(SAFE)
    dut, summary = stability.simulate(scenario, states=50, orbits=1.0, seed=3, output_dir=tmp_path, plots=False)
    assert dut.violations == 0 and summary["violations"] == 0
    assert dut.min_distance_km.min() >= scenario.mpc.min_distance_km
    # safe.yaml's hard isotropic Gamma_f = 5e-6 is reachable within 155.48 m: the set's outer radius.
    np.testing.assert_allclose(dut.outer_km, 0.15548, rtol=1e-4)
    assert dut.max_distance_km.max() <= dut.outer_km
    # Two thirds on the boundaries: the study comes within the rows' smoothing of both bounds (a circle on
    # a bound sits a relative SHELL_SMOOTHING / 4 inside it, every other orbit closer).
    np.testing.assert_allclose(dut.min_distance_km.min(), scenario.mpc.min_distance_km, rtol=SHELL_SMOOTHING / 2)
    np.testing.assert_allclose(dut.max_distance_km.max(), dut.outer_km, rtol=SHELL_SMOOTHING / 2)
    assert json.loads((tmp_path / stability.JSON_NAME).read_text()) == summary


def test_the_count_sees_a_drifting_state_leave():
    # The counter can fail: the 60 m circle stays, with 2 mm/s of drift it passes within 7 m in two orbits.
    scenario = load_scenario(SAFE)
    circle = natural_motion_state(0.03, 0.03 * np.sqrt(3), 0.0, 0.0, 0.0, N_RAD_S)
    np.testing.assert_allclose(coast_extremes(scenario.plant, scenario.time_step_s, circle, 2.0), 0.06, rtol=1e-9)
    drifting = circle + np.array([0, 0, 0, 0, 2e-6, 0])
    least, _ = coast_extremes(scenario.plant, scenario.time_step_s, drifting, 2.0)
    assert least < scenario.mpc.min_distance_km
    assert invariance_study(scenario, 3, 0.5).violations == 0


def test_isotropic_floor_and_the_reach_of_table_1s_bound():
    scenario = load_scenario(SAFE)
    model = MeasurementModel.from_scenario(scenario)
    w = scenario.estimator.process_noise_km2
    floor = isotropic_steady_trace(model, w, scenario.mpc.min_distance_km)
    # The coast's Kalman map on a circle at r_min settles on the scalar fixed point (iterated, not solved).
    circle = natural_motion_state(0.025, 0.025 * np.sqrt(3), 0.0, 0.0, 0.0, N_RAD_S)
    steady = steady_coast_traces(model, scenario.plant, circle, 0.0, scenario.time_step_s, w, 0.05, orbits=3)
    np.testing.assert_allclose(steady.traces_km2, floor, rtol=1e-6)  # the circle is exact to rounding
    assert steady.settled
    reach = isotropic_reach_km(model, w, scenario.mpc.terminal_covariance_trace_km2)
    np.testing.assert_allclose(isotropic_steady_trace(model, w, reach), 5e-6, rtol=1e-9)
    assert 0.05 < reach < 0.5


def test_an_unseen_point_never_settles():
    # At rest 1 km ahead (an HCW equilibrium) the camera sees the +y face only: the four corners of the
    # -y face rise from below by about 3 w per step, so above and below never meet.
    scenario = load_scenario(ROOT / "sims" / "scenarios" / "camera.yaml")
    model = MeasurementModel.from_scenario(scenario)
    w = scenario.estimator.process_noise_km2
    ahead = np.array([0.0, 1.0, 0.0, 0.0, 0.0, 0.0])
    dut = steady_coast_traces(model, scenario.plant, ahead, 0.0, scenario.time_step_s, w, 0.05, orbits=2)
    assert not dut.settled
    steps = 2 * int(np.ceil(scenario.plant.orbital_period_s / scenario.time_step_s))
    # From below, 4 hidden points gain close to 3 w a step (the smooth gate still gives them ~1e-4).
    assert dut.lower_km2 > 0.9 * 4 * 3 * w * steps


def test_docs_quote_the_invariance_json():
    summary = json.loads((ROOT / "docs" / "stability_invariance.json").read_text())
    text = (ROOT / "docs" / "stability.md").read_text()
    assert stability.invariance_sentence(summary) in " ".join(text.split())
    assert summary["states"] == 1000 and summary["orbits"] == 10.0


def test_reachable_covariance_prints_the_isotropic_floor(capsys):
    assert reachable_covariance.main(["--scenario", str(SAFE), "--orbits", "2"]) == 0
    out = capsys.readouterr().out
    assert "Gamma_f reachable within [km]               0.15548" in out
    assert "floor 3 a lambda* at r_min [km^2]           8.125e-07" in out
    assert reachable_covariance.main(["--scenario", str(SAFE), "--orbits", "1"]) == 2


def test_docs_quote_the_scenario_json():
    scenarios = json.loads((ROOT / "docs" / "stability_scenarios.json").read_text())
    text = (ROOT / "docs" / "stability.md").read_text()
    assert stability.scenario_table(scenarios) in text
    # The runs are of the shipped safe.yaml's set and the geometry scenarios with nmt, against paper rows.
    assert all(pair["run"]["terminal_set"] == "nmt" for pair in scenarios.values())
    assert all(pair["baseline"]["terminal_set"] == "paper" for pair in scenarios.values())


def test_compare_tabulates_summaries(tmp_path):
    run, base = tmp_path / "run", tmp_path / "base"
    for directory, trace, source in ((run, 2e-6, {"SOLVED": 9, "FALLBACK": 1}), (base, 1e-6, {"SOLVED": 10})):
        directory.mkdir()
        summary = {
            "steps": 10,
            "scenario": {
                "mpc": {
                    "terminal_set": "nmt" if directory == run else "paper",
                    "horizon_steps": 8,
                    "min_distance_km": 0.05,
                }
            },
            "solver_status_counts": {"CONVERGED": 9 if directory == run else 10},
            "certified_share": 0.8 if directory == run else 0.5,
            "plan_source_counts": source,
            "samples_inside_r_min": 0,
            "min_distance_continuous_km": 0.0499,
            "max_final_point_trace_km2": trace,
            "late_max_point_trace_mean_km2": 1.5 * trace,
            "solve_time_median_s": 0.1,
            "iterations_median": 31.5 if directory == run else None,
            "total_delta_v_m_s": 12.0,
        }
        (directory / "summary.json").write_text(json.dumps(summary))
    assert stability.main(["--compare", "x", str(run), str(base), "--output-dir", str(tmp_path / "out")]) == 0
    row = stability.scenario_table(json.loads((tmp_path / "out" / stability.SCENARIOS_JSON).read_text()))
    assert (
        "| x | 8 (8) | 80.0% | 90.0% | fallback 1, solved 9 | 0 | 49.90 | 2e-06 (2.00) | 3e-06 (2.00) | 100 (100) | "
        "31.5 (n/a) | 12.0 (12.0) | certified, status 1, final trace, second-half trace |" in row
    )


def test_the_targets_missed_are_named_against_the_baseline():
    base = {"max_final_point_trace_km2": 1e-5, "late_max_point_trace_mean_km2": 2e-5, "solve_time_median_s": 0.2}
    run = {
        "certified_share": 1.0,
        "status_1_share": 0.98,
        "samples_inside_r_min": 0,
        "min_distance_km": 0.05,
        "min_distance_continuous_km": 0.049,  # r_min - 1 m: met
        "max_final_point_trace_km2": 1.2e-5,  # 1.2 x: met
        "late_max_point_trace_mean_km2": 2e-5,
        "solve_time_median_s": 0.2,
    }
    assert stability.missed_targets({"run": run, "baseline": base}) == []
    worse = dict(run, certified_share=0.99, min_distance_continuous_km=0.0489, solve_time_median_s=0.21)
    assert stability.missed_targets({"run": worse, "baseline": base}) == ["certified", "continuous min", "solve time"]
    # A lucky last step: the final trace meets its bound while the second half's mean misses it.
    lucky = dict(run, max_final_point_trace_km2=0.5e-5, late_max_point_trace_mean_km2=2.5e-5)
    assert stability.missed_targets({"run": lucky, "baseline": base}) == ["second-half trace"]
