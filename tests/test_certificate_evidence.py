"""The certificate's evidence for docs/stability.md: the steady regime, the closed loop over the mesh, the doc."""

import json
import math
from pathlib import Path

import feasibility_mesh as mesh_sim
import numpy as np
import stability_evidence

from drake_inspect.dynamics.hcw import discretize_hcw
from drake_inspect.mpc.reference import reference_traces
from drake_inspect.scenario import Scenario
from drake_inspect.sensing.model import MeasurementModel
from drake_inspect.studies.feasibility_mesh import read_mesh_csv
from drake_inspect.studies.practical_stability import REGIME_PHASES, average_performance, steady_regime
from drake_inspect.studies.recursive_feasibility import CLOSED_LOOP_CSV, feasible_points, read_closed_loop_csv
from drake_inspect.studies.stability_report import SECTIONS, render_sections, section_bodies, update_doc

DOCS = Path(__file__).resolve().parents[1] / "docs"


def _circular_nmt(radius_km: float, theta: float, sign: float, n: float) -> np.ndarray:
    A, k = radius_km / 2, sign * math.sqrt(3.0)
    s, c = math.sin(theta), math.cos(theta)
    return np.array([A * s, 2 * A * c, k * A * s, A * n * c, -2 * A * n * s, k * A * n * c])


def test_the_steady_regime_is_a_drift_free_circle_holding_the_kalman_maps_fixed_point():
    scenario = Scenario()
    dut = steady_regime(scenario, scenario.mpc.min_distance_km)
    n, dt = scenario.plant.mean_motion_rad_s, scenario.time_step_s
    A, _ = discretize_hcw(scenario.plant, dt)
    # A zero-thrust orbit: the regime's states map onto the regime, at |r| = rho* throughout.
    state = _circular_nmt(dut.radius_km, 0.3, 1.0, n)
    positions = []
    for _ in range(300):
        state = A @ state
        positions.append(state[:3])
    positions = np.array(positions)
    np.testing.assert_allclose(np.linalg.norm(positions, axis=1), dut.radius_km, rtol=1e-9)
    # The reference propagation along it from the prior converges to tr P* (300 steps: the transient,
    # ~(v/(v+w))^k, is far below round-off).
    model = MeasurementModel.from_scenario(scenario)
    prior = np.tile(np.eye(3), (model.num_points, 1, 1))
    traces = reference_traces(model, prior, positions, 0.0, dt, scenario.estimator.process_noise_km2, scenario.mpc)
    np.testing.assert_allclose(traces[-1], dut.covariance_trace_km2, rtol=1e-9)
    np.testing.assert_allclose(dut.stage_cost, scenario.mpc.covariance_weight_per_km2 * traces[-1], rtol=1e-9)


def test_the_distance_to_the_regime_is_zero_on_it_and_one_hovering_on_the_sphere():
    scenario = Scenario()
    dut = steady_regime(scenario, scenario.mpc.min_distance_km)
    n = scenario.plant.mean_motion_rad_s
    off_grid = 0.5 * 2 * math.pi / REGIME_PHASES  # halfway between two searched phases
    on = np.array([_circular_nmt(dut.radius_km, off_grid + k, s, n) for k, s in ((0.0, 1.0), (2.0, -1.0))])
    trace = np.full(2, dut.covariance_trace_km2)
    # The grid's half spacing bounds the miss: each scaled coordinate moves at most rho* theta per radian.
    assert np.all(dut.distance(on, trace) <= 2 * off_grid)
    # Hovering at r_min: on the sphere, but still at the NMT's speed n rho* (scaled 1) from the regime.
    hover = np.array([[0.0, dut.radius_km, 0.0, 0.0, 0.0, 0.0]])
    np.testing.assert_allclose(dut.distance(hover, trace[:1]), 1.0, rtol=1e-3)
    np.testing.assert_allclose(dut.distance(on[:1], trace[:1] * math.e), math.sqrt(1 + 0), atol=2 * off_grid)


def test_the_mesh_flies_the_closed_loop_from_its_feasible_points_only(tmp_path, capsys):
    argv = ["--b-range", "0.3", "5.0", "--b-points", "2", "--phi-range", "0", "90", "--phi-points", "2"]
    argv += ["--workers", "1", "--no-plots", "--closed-loop-orbits", "0.05", "--output-dir", str(tmp_path)]
    assert mesh_sim.main(argv) == 0
    mesh = read_mesh_csv(tmp_path / "mesh.csv")
    dut = read_closed_loop_csv(tmp_path / CLOSED_LOOP_CSV)
    starts = feasible_points(mesh)
    # Some but not every point is feasible here (b = 5 km is beyond the horizon's reach), so the filter is tested.
    assert 0 < len(starts) < len(mesh)
    assert [row.key for row in dut] == starts
    steps = round(0.05 * Scenario().plant.orbital_period_s / Scenario().time_step_s + 0.5)
    for row in dut:
        assert row.steps == steps and row.certificate_steps == steps - 1
        assert row.certified_steps <= row.shifted_feasible_steps <= row.certificate_steps
        assert row.min_distance_samples_km <= math.hypot(2 * row.b_km * math.cos(math.radians(row.phi_deg)), row.b_km)
    out = capsys.readouterr().out
    assert f"feasible starts flown                    {len(dut)}" in out


def test_the_average_stage_cost_stays_under_the_certificates_bound():
    scenario = Scenario()
    scenario.mpc.terminal_set = "nmt"
    orbits = 8 * scenario.time_step_s / scenario.plant.orbital_period_s
    dut = average_performance(scenario, orbits, scenario.mpc.min_distance_km)
    assert dut["steps"] == 8 and dut["mean_stage_cost_after_first_orbit"] is None
    # From the start at 1 km every step is certified with the set of natural motion (Table 1's model,
    # where the prediction is the filter), so the summed certificate bounds the mean stage cost.
    assert dut["certified_share"] == 1.0
    assert dut["mean_stage_cost"] <= dut["certificate_bound_on_mean"]
    # The regime is the least steady cost: the terminal orbit's periodic mean is no lower.
    assert dut["terminal_orbit_mean_stage_cost"] >= dut["regime_stage_cost"] * (1 - 1e-9)


def test_the_docs_sections_are_written_from_the_json(tmp_path):
    doc = tmp_path / "stability.md"
    doc.write_text("# t\n\n## Recursive feasibility over the mesh\n\n(placeholder)\n\n## Practical stability\n\nx\n")
    study = {"command": "c", "scenario": "paper.yaml", "terminal_set": "nmt", "result": _practical_result()}
    update_doc(doc, {"practical_stability": study})
    text = doc.read_text()
    assert "(placeholder)" in text and "\nx\n" not in text
    assert section_bodies(text) == {
        "recursive_feasibility": "(placeholder)",
        **render_sections({"practical_stability": study}),
    }
    assert "| 8 | 3 | 0.25 | 0.125 | 50.00 | 100.0% | 0.0% | 12.0 |" in text


def _practical_result() -> dict:
    horizon = {"orbits": 3.0, "last_orbit_max_distance": 0.25, "final_distance": 0.125, "final_range_km": 0.05}
    horizon |= {"certified_share": 1.0, "recovery_share": 0.0, "solve_time_median_s": 0.012}
    return {"regime_radius_km": 0.05, "regime_covariance_trace_km2": 8.1e-7, "orbits": 3.0, "horizons": {"8": horizon}}


def test_docs_stability_md_evidence_is_its_json_rendering():
    """docs/stability.md's three evidence sections are render_sections of docs/stability_evidence.json, no
    number typed by hand; the figures they show are beside them."""
    evidence = json.loads((DOCS / "stability_evidence.json").read_text())
    assert set(evidence) == set(SECTIONS)
    assert section_bodies((DOCS / "stability.md").read_text()) == render_sections(evidence)
    for name in ("stability_recursive_feasibility.png", "stability_practical.png", "stability_average.png"):
        assert (DOCS / name).is_file()
    assert all(entry["terminal_set"] == "nmt" for entry in evidence.values())


def test_the_recorded_command_keeps_what_sets_the_numbers_only():
    argv = ["--study", "recursive", "--workers", "2", "--phi-points", "19", "--work-dir=/tmp/w", "--resume"]
    argv += ["--docs-dir", "/tmp/d", "--orbits", "3"]
    dut = stability_evidence.recorded_arguments(argv)
    assert dut == ["--study", "recursive", "--phi-points", "19", "--orbits", "3"]
    # An abbreviated execution option would slip past the filter: the script refuses abbreviations.
    assert stability_evidence.main(["--study", "render", "--docs", "/nonexistent"]) == 2


def test_the_doc_says_which_grid_the_study_flew():
    assert stability_evidence.grid_note(stability_evidence.PAPER_GRID) == "the paper's 40 x 37 grid"
    every_other_phi = stability_evidence.PAPER_GRID | {"phi_points": 19}
    assert stability_evidence.grid_note(every_other_phi).endswith(
        "b in [0.05, 10] km at 40 points and phi in [0, 360] deg at 19"
    )


def test_a_run_of_one_orbit_renders_without_a_mean_after_the_first():
    study = json.loads((DOCS / "stability_evidence.json").read_text())["average_performance"]
    study["result"]["mean_stage_cost_after_first_orbit"] = None  # what average_performance gives for M <= T / dt
    assert (
        "| closed loop, after the first orbit | n/a |"
        in render_sections({"average_performance": study})["average_performance"]
    )
