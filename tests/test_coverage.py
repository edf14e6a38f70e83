"""Coverage with face points (issue 17, item 1): the prediction that hides the +-z faces, the setting that shows
them, the seek's goal, and docs/coverage.md against the study it renders (drake_inspect/studies/coverage.py)."""

import dataclasses
import json
from pathlib import Path

import numpy as np

from drake_inspect.estimation.kalman import joseph_update, predict
from drake_inspect.mpc.program import InspectionMpcProgram
from drake_inspect.scenario import load_scenario
from drake_inspect.sensing.model import MeasurementModel
from drake_inspect.sim.outputs import read_states_and_covariances
from drake_inspect.studies.coverage import CASES, case_scenario, phantom_information, read_row
from drake_inspect.studies.coverage_report import coverage_markdown, write_study

ROOT = Path(__file__).resolve().parents[1]
SCENARIOS = ROOT / "sims" / "scenarios"
DOCS = ROOT / "docs"


def _faces(count: int, update: str, horizon_steps: int | None = None):
    """camera_faces_26.yaml with ``count`` face points (Gamma_f scaled as the file scales it) and ``update``."""
    scenario = load_scenario(SCENARIOS / "camera_faces_26.yaml")
    scenario.target = dataclasses.replace(scenario.target, num_face_points=count)
    mpc = dict(visibility_update=update, terminal_covariance_trace_km2=5e-6 * count / 8)
    if horizon_steps is not None:
        mpc["horizon_steps"] = horizon_steps
    scenario.mpc = dataclasses.replace(scenario.mpc, **mpc)
    scenario.validate()
    return scenario


def _station_keeping_inputs(scenario):
    """55 m behind the target in the orbit plane, at rest (an HCW equilibrium); the points of the side faces
    known (2e-6 km^2 per axis, what a run keeps them at), the +-z ones at their 1 km^2 prior: where the plain
    face-point runs sit all orbit."""
    model = MeasurementModel.from_scenario(scenario)
    points = model.target.points_km(0.0)
    hidden = np.flatnonzero(np.isclose(np.abs(points[:, 2]), 0.5 * scenario.sensor.cube_side_length_km))
    blocks = np.tile(2e-6 * np.eye(3), (len(points), 1, 1))
    blocks[hidden] = np.eye(3)
    return model, np.array([0.0, -0.055, 0.0, 0.0, 0.0, 0.0]), blocks, hidden


def test_the_weighted_update_predicts_an_out_of_sight_point_nearly_measured():
    dut = phantom_information(_faces(26, "weighted"))
    scenario = _faces(26, "weighted")
    model = MeasurementModel.from_scenario(scenario)
    top = np.isclose(model.target.points_km(0.0)[:, 2], 0.5e-3)
    # The hard gate hides the +z points from r_min in the plane; their smooth weight is tiny, not zero.
    assert not model.visible(np.array(dut["agent_position_km"]), 0.0)[top].any()
    assert dut["num_top_points"] == top.sum() > 0 and 0 < dut["max_weight"] < 1e-3
    # "weighted": the Kalman update with V / gamma, V / gamma ~ 1e-3 km^2 across the line of sight: the
    # prediction takes most of the 3 km^2 off a point no camera sees.
    assert dut["weighted_posterior_trace_km2"] < 0.1 * dut["prior_trace_km2"]
    # "expected" removes gamma P- (P- + V)^-1 P- <= gamma P-: at least (1 - gamma) of the prior is left
    # (1e-12: the rounding of a 3x3 solve on O(1) numbers).
    assert dut["expected_posterior_trace_km2"] >= (1 - dut["max_weight"]) * dut["prior_trace_km2"] * (1 - 1e-12)


def test_the_seek_picks_an_out_of_plane_goal_for_a_hidden_plus_z_point():
    scenario = _faces(8, "expected")
    dut = InspectionMpcProgram.from_scenario(scenario)
    model, state, blocks, hidden = _station_keeping_inputs(scenario)
    blocks[hidden[1:]] = 1e-6 * np.eye(3)  # only the +z point (index 0 of the lattice) uncertain
    assert model.target.points_km(0.0)[hidden[0], 2] > 0
    hold = dut.guesses.zero_thrust(state)  # an HCW equilibrium: the plan stays in the plane
    seek = dut.guesses.seek(state, blocks, hold)
    assert seek is not None
    goal = seek.states[-1, :3]
    # Out of the plane by more than the 30 deg the 60 deg emission gate needs, and the point in sight there.
    assert np.degrees(np.arcsin(goal[2] / np.linalg.norm(goal))) > 30.0
    assert model.visible(goal, 60.0 * scenario.mpc.horizon_steps)[hidden[0]]


def _receding_horizon(scenario, steps: int):
    """``steps`` MPC steps from :func:`_station_keeping_inputs`: the plan's first stage is the next state (the
    exact ZOH model is the HCW truth), each point measured where the hard gates pass it (the sensor's filter)."""
    program = InspectionMpcProgram.from_scenario(scenario)
    model, state, blocks, hidden = _station_keeping_inputs(scenario)
    points = model.target.points_km(0.0)
    seen, elevations, guess = np.zeros(len(points), dtype=bool), [], None
    for i in range(steps):
        solution = program.solve(state, blocks, guess, scenario.time_step_s * i)
        state = solution.plan.states[1]
        guess = program.guesses.shifted(solution.plan, state)
        visible = model.visible(state[:3], scenario.time_step_s * (i + 1))
        prior = predict(blocks, scenario.estimator.process_noise_km2)
        posterior = joseph_update(prior, model.noise_covariance(state[:3], points))[1]
        blocks = np.where(visible[:, None, None], posterior, prior)
        seen |= visible
        elevations.append(np.degrees(np.arcsin(state[2] / np.linalg.norm(state[:3]))))
    return seen[hidden], np.array(elevations)


def test_from_station_keeping_the_expected_update_measures_a_hidden_point_the_weighted_one_does_not():
    # 8 face points (one on +z, one on -z) and N = 4 keep it fast; docs/coverage.md's probe finds the weighted
    # plans' same first-stage credit for the unseen points in the 26- and 98-point runs.
    plain_seen, plain_elevations = _receding_horizon(_faces(8, "weighted", horizon_steps=4), steps=2)
    assert not plain_seen.any()
    assert np.abs(plain_elevations).max() < 5.0
    seen, elevations = _receding_horizon(_faces(8, "expected", horizon_steps=4), steps=2)
    assert seen.any()
    assert np.abs(elevations).max() > 30.0


def test_the_shipped_face_scenarios_are_camera_yaml_with_face_points_and_the_expected_update():
    camera = load_scenario(SCENARIOS / "camera.yaml")
    for count in (26, 98):
        dut = load_scenario(SCENARIOS / f"camera_faces_{count}.yaml")
        assert (dut.target.points, dut.target.num_face_points) == ("face_points", count)
        assert dut.sensor == camera.sensor
        np.testing.assert_allclose(
            dut.mpc.terminal_covariance_trace_km2, camera.mpc.terminal_covariance_trace_km2 * count / 8, rtol=1e-12
        )
        expected = dataclasses.replace(
            camera.mpc,
            visibility_update="expected",
            terminal_covariance_trace_km2=dut.mpc.terminal_covariance_trace_km2,
        )
        assert dut.mpc == expected
        assert dut.duration_orbits == 2.0
        weighted = case_scenario(next(c for c in CASES if c.name == f"faces_{count}_weighted"), SCENARIOS)
        assert dataclasses.replace(weighted.mpc, visibility_update="expected") == dut.mpc
        no_seek = case_scenario(next(c for c in CASES if c.name == f"faces_{count}_no_seek"), SCENARIOS)
        assert no_seek.mpc == dataclasses.replace(dut.mpc, seek_hidden_points=False)


def _refuse_constant(name):
    raise ValueError(f"docs/coverage.json holds {name}: not strict JSON")


def test_docs_coverage_md_is_its_studys_rendering(tmp_path):
    """docs/coverage.md is coverage_markdown of the study kept beside it: no number typed by hand."""
    study = json.loads((DOCS / "coverage.json").read_text(), parse_constant=_refuse_constant)
    assert (DOCS / "coverage.md").read_text() == coverage_markdown(study)
    # What the script writes from that study is those two files, byte for byte.
    paths = write_study(study, tmp_path)
    assert [path.name for path in paths] == ["coverage.json", "coverage.md"]
    assert [path.read_text() for path in paths] == [(DOCS / path.name).read_text() for path in paths]
    assert [row["name"] for row in study["cases"]] == [case.name for case in CASES]
    # Its phantom step is today's code on today's camera_faces_26.yaml.
    today = phantom_information(_faces(26, "weighted"))
    assert study["phantom"].keys() == today.keys()
    for name, value in today.items():
        # 1e-9: the same arithmetic; only the last bits of LAPACK's 3x3 solves may differ between machines.
        np.testing.assert_allclose(study["phantom"][name], value, rtol=1e-9, err_msg=name)


def test_a_row_is_read_from_the_runs_files(tmp_path):
    # A two-step run of 8 face points: its files give the row (first-seen time, delta-v per orbit, outcome).
    from drake_inspect.sim.closed_loop import run_closed_loop
    from drake_inspect.sim.outputs import write_run

    scenario = _faces(8, "expected", horizon_steps=2).with_overrides(duration_s=120.0)
    run = run_closed_loop(scenario)
    write_run(run, tmp_path)
    dut = read_row(CASES[2], tmp_path)
    assert dut.num_points == 8 and dut.steps == 2
    assert dut.points_never_seen == run.points_never_seen
    seen = run.visible.max(axis=0) > 0
    first = [run.times_s[np.flatnonzero(run.visible[:, j])[0]] for j in range(8) if seen[j]]
    assert dut.all_seen_s == (max(first) if seen.all() else None)
    summary = run.summary()
    np.testing.assert_allclose(dut.delta_v_per_orbit_m_s, summary["total_delta_v_m_s"] / scenario.duration_orbits)
    np.testing.assert_allclose(dut.solve_time_total_s, run.solve_time_s.sum())
    assert dut.max_final_point_trace_km2 == summary["max_final_point_trace_km2"]
    # The probe's inputs are the run's own state and covariance at the step (the CSV holds every digit).
    times, states, blocks = read_states_and_covariances(tmp_path)
    np.testing.assert_array_equal(times, run.times_s)
    np.testing.assert_array_equal(states, run.states)
    np.testing.assert_array_equal(blocks, run.covariance_km2.reshape(len(run.times_s), 8, 3, 3))
    elevations = np.degrees(np.arcsin(run.states[:, 2] / np.linalg.norm(run.states[:, :3], axis=1)))
    np.testing.assert_allclose([dut.min_elevation_deg, dut.max_elevation_deg], [elevations.min(), elevations.max()])


def test_a_case_is_run_once_and_read_back_while_its_scenario_is_unchanged(tmp_path):
    from drake_inspect.studies.coverage import CoverageCase, run_case

    scenarios = tmp_path / "scenarios"
    scenarios.mkdir()
    text = "duration_orbits: 0.0216\ntarget: {points: face_points, num_face_points: 8}\nmpc: {horizon_steps: 2}\n"
    (scenarios / "short.yaml").write_text(text)  # 0.0216 T = 120 s: two steps
    case = CoverageCase("short", "short.yaml", (("visibility_update", "expected"),))
    first = run_case(case, scenarios, tmp_path / "runs")
    assert (first.steps, first.visibility_update) == (2, "expected")
    summary = tmp_path / "runs" / "short" / "summary.json"
    written = summary.stat().st_mtime_ns
    assert run_case(case, scenarios, tmp_path / "runs") == first
    assert summary.stat().st_mtime_ns == written  # read back, not run again
    (scenarios / "short.yaml").write_text(text.replace("0.0216", "0.0324"))  # three steps: a new scenario
    assert run_case(case, scenarios, tmp_path / "runs").steps == 3


def test_paired_solve_times_solve_again_from_each_cases_run(tmp_path):
    from drake_inspect.studies.coverage import CoverageCase, paired_solve_times, run_case

    scenarios = tmp_path / "scenarios"
    scenarios.mkdir()
    text = "duration_orbits: 0.0324\ntarget: {points: face_points, num_face_points: 8}\nmpc: {horizon_steps: 2}\n"
    (scenarios / "short.yaml").write_text(text)  # 0.0324 T = 180 s: three steps
    cases = (CoverageCase("short", "short.yaml", (("visibility_update", "expected"),)),)
    run_case(cases[0], scenarios, tmp_path / "runs")
    dut = paired_solve_times(scenarios, tmp_path / "runs", samples=2, cases=cases)
    assert list(dut) == ["short"] and dut["short"]["steps"] == [1, 2]
    assert dut["short"]["solve_time_median_s"] > 0 and dut["short"]["iterations_median"] >= 1


def test_the_script_refuses_an_unknown_case_before_running_anything(tmp_path, capsys):
    import coverage_study

    assert coverage_study.main(["--output-dir", str(tmp_path / "runs"), "--case", "nope"]) == 2
    assert "nope" in capsys.readouterr().err
    assert not (tmp_path / "runs").exists()
