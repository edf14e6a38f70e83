"""The paper's closed loop, end to end (sims/inspection_diagram.py)."""

import csv
import dataclasses
import json
import re
from pathlib import Path

import inspection_diagram
import numpy as np
import pytest
import test_scenario

from drake_inspect.cli.runner import INSPECTION_MISSED_EXIT_CODE
from drake_inspect.estimation.kalman import vector_to_blocks
from drake_inspect.mpc.safety import PlanSource
from drake_inspect.mpc.solution import SolverStatus
from drake_inspect.scenario import Scenario, load_scenario
from drake_inspect.sim.closed_loop import MAX_RECOVERY_SHARE, MAX_TERMINAL_COVARIANCE_MISS
from drake_inspect.sim.diagram import BuildInspectionDiagram
from drake_inspect.sim.outputs import TRAJECTORY_COLUMNS
from drake_inspect.sim.reference_loop import ReferenceLoop, warm_started

SCENARIOS = Path(__file__).resolve().parents[1] / "sims" / "scenarios"

PAPER_MEASUREMENT_VARIANCE_KM2 = 3.5e-8  # zeta r_min^2 + eps, the paper's plateau


@pytest.fixture(scope="module", params=["snopt", "ipopt"])
def paper_run(request):
    return inspection_diagram.simulate(Scenario(), solver=request.param)


@pytest.mark.slow
def test_paper_run_reproduces_the_papers_behaviour(paper_run):
    run = paper_run
    mpc = run.scenario.mpc
    assert len(run.times_s) == 93
    np.testing.assert_array_equal(run.solver_status, SolverStatus.CONVERGED)
    assert np.abs(run.commanded_thrust_N).max() <= mpc.max_thrust_N
    distances = np.linalg.norm(run.states[:, :3], axis=1)
    assert distances.min() >= mpc.min_distance_km * (1 - 1e-6)
    # Thrust near the bound through the approach, the keep-out boundary within 10 minutes.
    assert np.abs(run.commanded_thrust_N[:8]).max() > 0.99 * mpc.max_thrust_N
    reached = run.times_s[np.argmax(distances <= 1.01 * mpc.min_distance_km)]
    assert distances.min() <= 1.01 * mpc.min_distance_km and reached <= 600.0
    settled = run.times_s >= 600.0
    np.testing.assert_allclose(run.measurement_variance_km2[settled], PAPER_MEASUREMENT_VARIANCE_KM2, rtol=0.01)
    assert run.covariance_trace_km2[-1] <= mpc.terminal_covariance_trace_km2
    # The value function falls from S tr P(t_0) = 240 and levels off.
    assert run.value[0] > 240 and run.value[-1] < 1e-4


@pytest.mark.slow
def test_solvers_agree_on_the_paper_run():
    snopt = inspection_diagram.simulate(Scenario(), solver="snopt", duration_s=600.0)
    ipopt = inspection_diagram.simulate(Scenario(), solver="ipopt", duration_s=600.0)
    np.testing.assert_allclose(snopt.value, ipopt.value, rtol=1e-4)
    np.testing.assert_allclose(snopt.states, ipopt.states, atol=1e-5)


def test_no_lag_between_estimator_and_controller():
    """The diagram's t_i data equal a plain loop where the MPC at t_i sees P(t_i)."""
    scenario = Scenario()
    scenario.duration_orbits = 5 * scenario.time_step_s / scenario.plant.orbital_period_s
    run = inspection_diagram.simulate(scenario)
    diagram, loop, _ = BuildInspectionDiagram(scenario)
    reference = ReferenceLoop.from_scenario(scenario).run(
        scenario.initial_state,
        np.tile(np.eye(3), (8, 1, 1)),
        len(run.times_s),
        warm_started(loop.controller.program),
        scenario.time_step_s,
    )
    # Two solves from inputs a few ulps apart (the plant is integrated to 1e-10) agree to the solvers'
    # tolerance; the thrust, weighted 1e-6 per N^2, is weakly determined (1e-4 N, moving x by ~4 mm a step).
    # A one-step lag between the estimator and the controller would move x by ~100 m and tr P by decades.
    for i, step in enumerate(reference):
        np.testing.assert_allclose(run.states[i], step.state, atol=1e-5)
        np.testing.assert_allclose(
            vector_to_blocks(run.covariance_km2[i]), step.covariance_blocks, rtol=1e-5, atol=1e-20
        )
        np.testing.assert_allclose(run.commanded_thrust_N[i], step.solution.plan.thrust_N[0], atol=1e-4)
    # t_0 sees the prior, t_1 already the posterior of the measurement at t_1.
    np.testing.assert_allclose(run.covariance_trace_km2[0], 24.0)
    assert run.covariance_trace_km2[1] < 1e-3


@pytest.mark.slow  # the paper run with every figure: about 10 s
def test_outputs_files(tmp_path):
    run = inspection_diagram.simulate(Scenario(), duration_s=600.0)
    paths = inspection_diagram.write_outputs(run, tmp_path)
    with open(tmp_path / "trajectory.csv") as stream:
        rows = list(csv.reader(stream))
    assert tuple(rows[0]) == TRAJECTORY_COLUMNS
    assert len(rows) == 1 + 10
    assert float(rows[1][0]) == 0.0 and float(rows[2][0]) == 60.0
    np.testing.assert_allclose([float(v) for v in rows[1][7:10]], run.commanded_thrust_N[0])
    assert [row[TRAJECTORY_COLUMNS.index("plan_source")] for row in rows[1:]] == run.plan_source.tolist()
    assert [int(row[TRAJECTORY_COLUMNS.index("iterations")]) for row in rows[1:]] == run.iterations.tolist()
    summary = json.loads((tmp_path / "summary.json").read_text())
    for key in [
        "drake_version", "total_delta_v_m_s", "time_to_within_1pct_of_r_min_s", "final_covariance_trace_km2",
        "min_distance_at_samples_km", "min_distance_continuous_km", "max_thrust_N", "solver_status_counts",
        "wall_time_s", "build_time_s", "scenario", "solver",
    ]:  # fmt: skip
        assert key in summary
    assert summary["build_time_s"] > 0 and summary["wall_time_s"] > 0
    dt = run.scenario.time_step_s / run.scenario.plant.agent_mass_kg
    np.testing.assert_allclose(summary["total_delta_v_m_s"], dt * np.linalg.norm(run.commanded_thrust_N, axis=1).sum())
    np.testing.assert_allclose(summary["total_delta_v_per_axis_sum_m_s"], dt * np.abs(run.commanded_thrust_N).sum())
    assert summary["solver_status_counts"]["CONVERGED"] == 10
    assert summary["plan_source_counts"] == {"solved": 10, "fallback": 0, "recovery": 0, "last_resort": 0}
    assert summary["safety_failures"] == [] and summary["samples_inside_r_min"] == 0
    assert summary["min_distance_continuous_km"] <= summary["min_distance_at_samples_km"]
    for path in paths:
        assert path.exists() and path.stat().st_size > 0
    assert {p.suffix for p in paths} == {".csv", ".json", ".png"}


def test_cli_runs_and_reports(tmp_path, capsys):
    # Ten minutes of the paper's run reach the terminal covariance bound (the approach takes six).
    code = inspection_diagram.main(["--duration", "600", "--no-plots", "--output-dir", str(tmp_path)])
    assert code == 0
    captured = capsys.readouterr()
    assert "CONVERGED=10" in captured.out and "points never seen                           none" in captured.out
    assert _stderr_after_progress_text(captured.err) == []
    assert (tmp_path / "trajectory.csv").exists() and not (tmp_path / "thrust.png").exists()


def test_cli_exits_5_after_writing_everything_when_the_inspection_is_incomplete(tmp_path, capsys):
    """Three minutes leave the agent 850 m out: the final trace is 20 times Gamma_f, more than the factor 10."""
    code = inspection_diagram.main(["--duration", "180", "--no-plots", "--output-dir", str(tmp_path)])
    assert code == INSPECTION_MISSED_EXIT_CODE == 5
    captured = capsys.readouterr()
    summary = json.loads((tmp_path / "summary.json").read_text())
    final = summary["final_covariance_trace_km2"]
    gamma_f = summary["scenario"]["mpc"]["terminal_covariance_trace_km2"]
    assert final > MAX_TERMINAL_COVARIANCE_MISS * gamma_f and summary["inspection_failures"]
    err = _stderr_after_progress_text(captured.err)
    assert len(err) == 1 and err[0] == "inspection incomplete: " + "; ".join(summary["inspection_failures"])
    assert f"final covariance trace {final:.3g} km^2 is {final / gamma_f:.3g} times the terminal bound" in err[0]
    assert f"largest final per-point trace [km^2]        {summary['max_final_point_trace_km2']:.4g}" in captured.out
    assert f"largest point trace, 2nd-half mean [km^2]   {summary['late_max_point_trace_mean_km2']:.4g}" in captured.out
    assert {p.name for p in tmp_path.iterdir()} == {"trajectory.csv", "summary.json", "points.csv", "plans.csv"}


def test_inspection_failures_name_the_points_never_seen_and_the_factor_is_the_boundary():
    run = inspection_diagram.simulate(Scenario(), duration_s=600.0)
    assert run.inspection_failures() == []
    visible = run.visible.copy()
    visible[:, [0, 1, 2, 5]] = 0.0
    hidden = dataclasses.replace(run, visible=visible)
    traces = hidden.final_point_traces_km2
    assert hidden.points_never_seen == [0, 1, 2, 5]
    assert hidden.inspection_failures() == [
        f"4 of 8 points never seen (points 0-2, 5; final tr P_j up to {traces[[0, 1, 2, 5]].max():.3g} km^2)"
    ]
    gamma_f = run.scenario.mpc.terminal_covariance_trace_km2
    for factor, fails in ((MAX_TERMINAL_COVARIANCE_MISS, False), (1.001 * MAX_TERMINAL_COVARIANCE_MISS, True)):
        trace = run.covariance_trace_km2.copy()
        trace[-1] = factor * gamma_f
        assert bool(dataclasses.replace(run, covariance_trace_km2=trace).inspection_failures()) == fails


@pytest.mark.parametrize(
    "args, message",
    [
        (["--duration", "-5"], "duration must be > 0"),
        (["--orbits", "0"], "--orbits must be > 0"),
        (["--scenario", "missing.yaml"], "does not exist"),
        (["--solver", "fmincon"], "--solver"),
        (["--duration", "60", "--orbits", "1"], "not allowed with argument"),
    ],
)
def test_cli_bad_input_is_one_line_and_exit_2(tmp_path, capsys, args, message):
    assert inspection_diagram.main(args + ["--output-dir", str(tmp_path)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and message in err[0] and "Traceback" not in err[0]


def test_cli_bad_scenario_field(tmp_path, capsys):
    bad = tmp_path / "bad.yaml"
    bad.write_text("mpc:\n  min_distance_km: 3.0\n")
    assert inspection_diagram.main(["--scenario", str(bad), "--output-dir", str(tmp_path)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "mpc.min_distance_km must be < mpc.max_terminal_distance_km" in err[0]


@pytest.mark.parametrize("text, message", test_scenario.BAD)
def test_cli_rejects_every_bad_scenario_with_one_line(tmp_path, capsys, text, message):
    bad = tmp_path / "bad.yaml"
    bad.write_text(text)
    assert inspection_diagram.main(["--scenario", str(bad), "--output-dir", str(tmp_path)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and re.search(message, err[0]) and err[0].startswith("error: ")


def test_paper_run_with_keep_out_between_samples_stays_outside_between_samples():
    """The issue's target: with K = 4 the continuous trajectory stays within 1 m of r_min (paper: 43.6 m)."""
    run = inspection_diagram.simulate(load_scenario(SCENARIOS / "safe.yaml"))
    summary = run.summary()
    r_min = run.scenario.mpc.min_distance_km
    assert run.scenario.mpc.keep_out_between_samples == 4
    assert summary["min_distance_continuous_km"] >= r_min - 1e-3
    assert summary["min_distance_at_samples_km"] >= r_min * (1 - 1e-5)
    assert summary["safety_failures"] == []
    # The approach still reaches the sphere and the covariance bound (the paper's behaviour).
    assert summary["time_to_within_1pct_of_r_min_s"] <= 600.0
    assert summary["final_covariance_trace_km2"] <= run.scenario.mpc.terminal_covariance_trace_km2
    # The median iteration count is SNOPT's, read per step from its print file (a warm-started solve takes
    # at least one major iteration); a run whose counts are all unknown (-1) reports none.
    assert summary["iterations_median"] == np.median(run.iterations) >= 1
    assert dataclasses.replace(run, iterations=np.full_like(run.iterations, -1)).iterations_median is None
    # The second half's mean of max_j tr P_j, from the blocks at every step (t_0 = 0, so t_i >= t_(M-1) / 2).
    traces = np.array([np.trace(vector_to_blocks(p), axis1=1, axis2=2).max() for p in run.covariance_km2])
    late = traces[run.times_s >= run.times_s[-1] / 2]
    np.testing.assert_allclose(summary["late_max_point_trace_mean_km2"], late.mean(), rtol=1e-12)
    assert late.size == (len(run.times_s) + 1) // 2


#: The gated optimum swings round the target at up to ~6 m/s: sub-samples every 12 s (K = 4) let its
#: chords cut 8-9 m into the sphere on occlusion.yaml and sunlit.yaml, every 6 s (K = 9) still 4 m on
#: sunlit.yaml; every 4 s holds.
GEOMETRY_SCENARIOS = (
    "occlusion.yaml", "camera.yaml", "camera_certified.yaml", "sunlit.yaml", "tumbling.yaml", "j2.yaml",
    "eccentric.yaml", "eclipse.yaml", "camera_faces_26.yaml", "camera_faces_98.yaml",
)  # fmt: skip


def test_every_new_scenario_keeps_out_between_samples():
    for path in SCENARIOS.glob("*.yaml"):
        expected = 0 if path.name == "paper.yaml" else 14 if path.name in GEOMETRY_SCENARIOS else 4
        assert load_scenario(path).mpc.keep_out_between_samples == expected, path.name


def _stderr_after_progress(capsys):
    """stderr without the progress bar's final line (the script's terminal UI, drawn before the outputs)."""
    return _stderr_after_progress_text(capsys.readouterr().err)


def _stderr_after_progress_text(err: str) -> list[str]:
    lines = err.strip().splitlines()
    assert lines[0].startswith("closed loop: [")
    return lines[1:]


def test_cli_exits_3_after_writing_everything_when_recovery_dominates(tmp_path, capsys):
    # N = 1 cannot meet the terminal covariance bound from 1 km: recovery plans at every early step.
    scenario = tmp_path / "short_horizon.yaml"
    scenario.write_text("mpc:\n  horizon_steps: 1\n")
    out = tmp_path / "out"
    code = inspection_diagram.main(
        ["--scenario", str(scenario), "--duration", "600", "--no-plots", "--output-dir", str(out)]
    )
    # Recovery never meets the bound either: both lines, and the unsafe run's code wins.
    assert code == 3
    err = _stderr_after_progress(capsys)
    assert len(err) == 2 and err[0].startswith("unsafe: recovery or last-resort plans at")
    assert err[1].startswith("inspection incomplete: final covariance trace")
    summary = json.loads((out / "summary.json").read_text())
    counts = summary["plan_source_counts"]
    assert sum(counts.values()) == summary["steps"] == 10
    assert (counts["recovery"] + counts["last_resort"]) / 10 > MAX_RECOVERY_SHARE
    assert summary["recovery_share"] == pytest.approx((counts["recovery"] + counts["last_resort"]) / 10)
    with open(out / "trajectory.csv") as stream:
        sources = [row["plan_source"] for row in csv.DictReader(stream)]
    assert sources.count("recovery") + sources.count("last_resort") == counts["recovery"] + counts["last_resort"]
    # Recovery keeps the agent outside r_min at every sample meanwhile.
    assert summary["samples_inside_r_min"] == 0


def test_cli_exits_3_when_the_agent_is_inside_r_min_at_a_sample(tmp_path, capsys, monkeypatch):
    simulate = inspection_diagram.simulate

    def inside_at_one_sample(*args, **kwargs):
        run = simulate(*args, **kwargs)
        states = run.states.copy()
        states[2, :3] *= 0.9 * run.scenario.mpc.min_distance_km / np.linalg.norm(states[2, :3])
        return dataclasses.replace(run, states=states)

    monkeypatch.setattr(inspection_diagram, "simulate", inside_at_one_sample)
    code = inspection_diagram.main(["--duration", "600", "--no-plots", "--output-dir", str(tmp_path)])
    assert code == 3
    err = _stderr_after_progress(capsys)
    assert len(err) == 1 and err[0] == "unsafe: 1 sample(s) inside r_min = 50 m (closest 45.0 m)"
    assert json.loads((tmp_path / "summary.json").read_text())["samples_inside_r_min"] == 1


def test_a_continuous_dip_counts_as_unsafe_only_where_between_samples_was_asked_for():
    run = inspection_diagram.simulate(Scenario(), duration_s=180.0)
    dense = run.dense_positions_km.copy()
    dense[5] = [0.0, 0.045, 0.0]
    paper = dataclasses.replace(run, dense_positions_km=dense)
    assert paper.safety_failures() == []
    scenario = dataclasses.replace(run.scenario, mpc=dataclasses.replace(run.scenario.mpc, keep_out_between_samples=4))
    asked = dataclasses.replace(paper, scenario=scenario)
    assert (
        len(asked.safety_failures()) == 1
        and "45.0 m, inside r_min between samples despite 4" in asked.safety_failures()[0]
    )
    assert {s.word for s in PlanSource} == {"solved", "fallback", "recovery", "last_resort"}


@pytest.mark.slow
def test_a_sun_that_lights_only_plus_z_leaves_the_minus_z_corners_unseen_and_exits_5(tmp_path, capsys):
    """sunlit.yaml with theta_0 = 90 deg, beta = 80 deg: n . s > cos 60 deg only for +z (sin 80 deg = 0.98), so
    the -z corners are never lit (the +z ones need the agent 30 deg above them, which two minutes do not reach)."""
    scenario = tmp_path / "high_sun.yaml"
    text = (SCENARIOS / "sunlit.yaml").read_text()
    scenario.write_text(text.replace("sun_initial_angle_deg: 0.0", "sun_initial_angle_deg: 90.0")
                        .replace("sun_elevation_deg: 0.0", "sun_elevation_deg: 80.0"))  # fmt: skip
    assert load_scenario(scenario).sensor.sun_elevation_deg == 80.0
    out = tmp_path / "out"
    argv = ["--scenario", str(scenario), "--duration", "120", "--no-plots", "--output-dir", str(out)]
    assert inspection_diagram.main(argv) == INSPECTION_MISSED_EXIT_CODE
    captured = capsys.readouterr()
    summary = json.loads((out / "summary.json").read_text())
    never = summary["points_never_seen"]
    assert {0, 2, 4, 6} <= set(never)  # the -z corners (z is the last, fastest index)
    err = _stderr_after_progress_text(captured.err)
    assert len(err) == 1 and err[0] == "inspection incomplete: " + "; ".join(summary["inspection_failures"])
    assert err[0].startswith(f"inspection incomplete: {len(never)} of 8 points never seen (point")
    assert "points never seen                           " + ", ".join(map(str, never)) in captured.out
    # Written first.
    assert {p.name for p in out.iterdir()} == {"trajectory.csv", "summary.json", "points.csv", "plans.csv"}
