"""Monte Carlo study: per-seed runs, the NEES table and band, resume, the command line."""

import copy
import csv
import dataclasses
import json
import re

import monte_carlo as monte_carlo_sim
import numpy as np
import pytest

import drake_inspect.studies.workers as workers_module
from drake_inspect.estimation.chi_square import chi_square_quantile
from drake_inspect.mpc.safety import PlanSource
from drake_inspect.scenario import Scenario
from drake_inspect.sim.closed_loop import run_closed_loop
from drake_inspect.studies.monte_carlo import (
    NEES_COLUMNS,
    RUN_COLUMNS,
    RUNS_TABLE,
    expected_nees,
    moment_band,
    nees_band,
    nees_moments,
    nees_table,
    run_monte_carlo,
    run_seed,
    seed_scenario,
)
from drake_inspect.viz.monte_carlo_figures import histogram_bins, write_monte_carlo_figures


def _refuse_constant(constant):
    raise ValueError(f"not strict JSON: {constant}")


def _short(duration_s: float = 300.0, **sensor) -> Scenario:
    scenario = Scenario()
    scenario.duration_orbits = duration_s / scenario.plant.orbital_period_s
    for name, value in sensor.items():
        setattr(scenario.sensor, name, value)
    return scenario


def test_band_is_the_chi_square_band_of_the_mean():
    lower, upper = nees_band(800)
    assert lower == chi_square_quantile(0.025, 2400) / 800 and upper == chi_square_quantile(0.975, 2400) / 800
    assert lower < 3 < upper
    narrow = nees_band(8000)
    assert lower < narrow[0] < 3 < narrow[1] < upper


def test_the_band_about_the_expectation_is_the_band_about_3_for_a_consistent_filter():
    # Each term chi-square(3): mean 3, variance 6; the mean of 800 terms has variance 6 / 800.
    # chi_square_quantile converges to 1e-13 relative: the two computations agree to 1e-12.
    np.testing.assert_allclose(moment_band(3.0, 6.0 / 800), nees_band(800), rtol=1e-12)
    assert all(np.isnan(moment_band(float("nan"), 1.0))) and all(np.isnan(moment_band(3.0, 0.0)))


def test_the_band_about_the_expectation_holds_95_percent_of_means_of_a_conservative_filter():
    """e ~ N(0, Sigma) with Sigma below P (a rigid truth under the filter's W): the NEES terms are not chi-square(3)."""
    rng = np.random.default_rng(17)
    P = np.diag([1.0, 2.0, 4.0])
    sigma = np.diag([0.5, 1.9, 2.0])
    ratio = np.linalg.solve(P, sigma)
    terms = 40  # K a terms in each mean
    mean, variance = np.trace(ratio), 2.0 * np.trace(ratio @ ratio) / terms
    lower, upper = moment_band(mean, variance)
    draws = rng.multivariate_normal(np.zeros(3), sigma, size=(20000, terms))
    means = np.einsum("ska,ab,skb->sk", draws, np.linalg.inv(P), draws).mean(axis=1)
    inside = np.mean((means >= lower) & (means <= upper))
    # 20000 means: the share's standard deviation is 0.0015; the two-moment fit is good to a few 1e-3 here.
    assert abs(inside - 0.95) < 0.006, inside
    # The band about 3 would call this filter inconsistent at most steps (tr A = 1.85: below its lower edge).
    assert np.mean(means >= nees_band(terms)[0]) < 0.2


def test_histogram_bins_hold_every_value_when_all_seeds_agree():
    for values, log in ((np.full(30, 8.125e-7), True), (np.full(5, 14.1), False), (np.array([1e-7, 3e-5]), True)):
        edges = histogram_bins(values, 10, log)
        counts, _ = np.histogram(values, edges)
        assert counts.sum() == len(values) and len(edges) == 11


def test_seed_scenario_varies_every_seed_field_and_nothing_else():
    base = _short()
    base.faults.measurement_dropout_probability = 0.2
    seeded = seed_scenario(base, 7)
    assert (seeded.sensor.noise_seed, seeded.faults.seed, seeded.dispersion.seed) == (7, 7, 7)
    assert seeded.dispersion.initial_estimate_from_prior and not base.dispersion.initial_estimate_from_prior
    assert seeded.faults.measurement_dropout_probability == 0.2 and base.sensor.noise_seed == 0
    # The row of a seed is what run_closed_loop gives on its scenario.
    row = run_seed(base, 7)
    run = run_closed_loop(seeded)
    assert tuple(row) == tuple(RUN_COLUMNS)
    np.testing.assert_allclose(row["nees_per_step"], run.nees().mean(axis=1))
    assert row["total_delta_v_m_s"] == run.summary()["total_delta_v_m_s"]
    assert sum(row[f"steps_{source.word}"] for source in PlanSource) == len(run.times_s)
    assert row["nees_per_step"][0] > 0  # the initial estimate is a draw, not the truth


def test_nees_is_consistent_when_the_truth_takes_the_filters_random_walk():
    """With the truth moving by W, every NEES term is chi-square(3): the mean over seeds, points, steps is 3."""
    scenario = _short(600.0, point_random_walk_km2=1e-6)
    terms = np.concatenate([run_seed(scenario, seed)["nees_per_step"][1:] for seed in range(4)])
    # 4 seeds x 10 steps x 8 points: the mean of 320 chi-square(3) terms, standard deviation sqrt(6 / 320).
    assert abs(terms.mean() - 3.0) < 4 * np.sqrt(6.0 / 320)


def test_expected_nees_is_3_where_the_truth_has_the_filters_w_and_below_for_a_rigid_truth():
    walking = run_closed_loop(seed_scenario(_short(600.0, point_random_walk_km2=1e-6), 1))
    np.testing.assert_allclose(expected_nees(walking), 3.0, rtol=1e-9)
    # Sigma = P: A = I, variance 2 tr(I) = 6, a chi-square(3) term's.
    np.testing.assert_allclose(nees_moments(walking)[1], 6.0, rtol=1e-9)
    rigid = run_closed_loop(seed_scenario(_short(600.0), 1))
    expected = expected_nees(rigid)
    np.testing.assert_allclose(expected[:2], 3.0, rtol=1e-9)  # P(t_0), then one update from the same prior
    assert np.all(expected[2:] < 2.95) and np.all(expected[2:] > 2.5)
    # With dropout a lost sample keeps Sigma + q I against P + W.
    lossy = _short(600.0)
    lossy.faults.measurement_dropout_probability = 0.5
    run = run_closed_loop(seed_scenario(lossy, 2))
    assert np.any(run.visible[1:] == 0) and np.all(np.isfinite(expected_nees(run)))


def test_expected_nees_and_band_count_the_targets_points():
    scenario = _short(300.0)
    scenario.target.points = "face_points"
    scenario.target.num_face_points = 6
    run = run_closed_loop(seed_scenario(scenario, 1))
    expected = expected_nees(run)
    assert expected.shape == (5, 6) and np.all(np.isfinite(expected)) and np.all(expected[2:] < 3.0)
    table = nees_table([run_seed(scenario, 1), run_seed(scenario, 2)], scenario)
    assert (table.points, (table.lower_95, table.upper_95)) == (6, nees_band(12))
    # A tumbling target's A_theta is not in the recursion: no number rather than a wrong one.
    spinning = copy.deepcopy(scenario)
    spinning.target.spin_rate_deg_s = 0.5
    assert np.all(np.isnan(expected_nees(dataclasses.replace(run, scenario=spinning))))


def _read(path):
    with open(path, newline="") as stream:
        return list(csv.DictReader(stream))


def test_run_writes_runs_nees_summary_and_figures_and_resumes(tmp_path):
    scenario = _short()
    progress = []
    result = run_monte_carlo(scenario, range(3), tmp_path, workers=1, on_progress=lambda *a: progress.append(a))
    assert progress[0] == (0, 3) and progress[-1] == (3, 3)
    assert [p.name for p in result.paths] == ["runs.csv", "nees.csv", "summary.json"]
    figures = write_monte_carlo_figures(result.rows, result.nees, tmp_path, scenario)
    assert [p.name for p in figures] == ["nees.png", "distributions.png"] and all(p.stat().st_size for p in figures)
    runs = _read(tmp_path / "runs.csv")
    assert tuple(runs[0]) == tuple(RUN_COLUMNS) and [int(r["seed"]) for r in runs] == [0, 1, 2]
    nees = _read(tmp_path / "nees.csv")
    assert tuple(nees[0]) == NEES_COLUMNS and len(nees) == scenario.num_steps
    per_seed = np.array([[float(v) for v in r["nees_per_step"].split()] for r in runs])
    np.testing.assert_allclose([float(r["mean_nees"]) for r in nees], per_seed.mean(axis=0), rtol=1e-14)
    np.testing.assert_allclose([float(r["t_s"]) for r in nees], 60.0 * np.arange(scenario.num_steps))
    lower, upper = nees_band(3 * 8)
    assert {(float(r["lower_95"]), float(r["upper_95"])) for r in nees} == {(lower, upper)}
    # The band about the expectation: the seeds' expectation and variance of their mean.
    expected = np.array([[float(v) for v in r["expected_nees_per_step"].split()] for r in runs]).mean(axis=0)
    variance = np.array([[float(v) for v in r["nees_variance_per_step"].split()] for r in runs]).sum(axis=0) / 9
    np.testing.assert_allclose([float(r["expected_nees"]) for r in nees], expected, rtol=1e-14)
    bands = np.array([moment_band(m, v) for m, v in zip(expected, variance)])
    np.testing.assert_allclose([[float(r["expected_lower_95"]), float(r["expected_upper_95"])] for r in nees], bands)
    summary = json.loads((tmp_path / "summary.json").read_text(), parse_constant=_refuse_constant)
    after = np.arange(scenario.num_steps) > 0
    mean_nees = np.array([float(r["mean_nees"]) for r in nees])[after]
    inside = (mean_nees >= bands[after, 0]) & (mean_nees <= bands[after, 1])
    assert summary["nees_share_inside_expected_band"] == pytest.approx(inside.mean())
    assert summary["nees_steps_below_expected_band"] == int(np.sum(mean_nees < bands[after, 0]))
    assert summary["seeds"] == 3 and summary["nees_steps_after_t0"] == scenario.num_steps - 1
    assert summary["seeds_with_non_finite_values"] == 0
    for path in result.paths:
        assert path.stat().st_size > 0
    # Resume with one more seed: only seed 3 runs, the others are kept as they were.
    progress.clear()
    more = run_monte_carlo(
        scenario, range(4), tmp_path, workers=1, resume=True, on_progress=lambda *a: progress.append(a)
    )
    assert progress[0] == (0, 1)
    assert [RUNS_TABLE.to_csv(r) for r in more.rows[:3]] == [RUNS_TABLE.to_csv(r) for r in result.rows]
    assert more.rows[3]["seed"] == 3
    with pytest.raises(ValueError, match="other settings"):
        run_monte_carlo(_short(240.0), range(4), tmp_path, workers=1, resume=True)


def test_cli_runs_on_two_workers_and_reports(tmp_path, capsys):
    code = monte_carlo_sim.main(
        ["--seeds", "2", "--duration", "180", "--workers", "2", "--no-plots", "--output-dir", str(tmp_path)]
    )
    assert code == 0
    out = capsys.readouterr().out
    assert "mean NEES 95% band about 3" in out and "2 x 8" in out
    assert re.search(r"expected NEES for this truth +median [0-9.]+, mean NEES - expected [-+][0-9.e-]+; ", out)
    assert len(_read(tmp_path / "runs.csv")) == 2 and not (tmp_path / "nees.png").exists()


@pytest.mark.parametrize(
    "args, message",
    [
        (["--seeds", "0"], "seeds must be an integer >= 1"),
        (["--first-seed", "-1"], "first seed must be an integer >= 0"),
        (["--workers", "2", "--dask-scheduler", "tcp://x:1"], "not allowed with argument"),
        (["--duration", "-1"], "duration must be > 0"),
    ],
)
def test_cli_bad_input_is_one_line_and_exit_2(tmp_path, capsys, args, message):
    assert monte_carlo_sim.main(args + ["--output-dir", str(tmp_path)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and message in err[0]


def test_an_unreachable_dask_scheduler_fails_with_its_one_line_before_any_progress_bar(tmp_path, capsys, monkeypatch):
    monkeypatch.setattr(workers_module, "DASK_CONNECT_TIMEOUT_S", 0.5)
    argv = ["--seeds", "3", "--duration", "120", "--dask-scheduler", "tcp://127.0.0.1:1", "--output-dir", str(tmp_path)]
    assert monte_carlo_sim.main(argv) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("error: cannot reach the Dask scheduler at 'tcp://127.0.0.1:1'"), err
    assert not (tmp_path / "runs.csv").exists()


def test_a_seed_whose_dispersion_enters_the_keep_out_sphere_stops_before_any_run(tmp_path):
    scenario = _short()
    scenario.initial_state = [0.0, 0.05, 0.0, 0.0, 0.0, 0.0]
    scenario.dispersion.initial_position_sigma_km = 1e-3
    with pytest.raises(ValueError, match=r"dispersion \(seed 3\) puts initial_state inside"):
        run_monte_carlo(scenario, range(5), tmp_path, workers=1)
    assert not (tmp_path / "runs.csv").exists()


@pytest.mark.slow  # a local Dask cluster's start: about 5 s
def test_dask_cluster_gives_the_rows_of_a_local_run(tmp_path):
    import distributed

    scenario = _short(180.0)
    scenario.faults.measurement_dropout_probability = 0.3
    local = run_monte_carlo(scenario, range(2), tmp_path / "local", workers=1)
    with distributed.LocalCluster(n_workers=2, processes=True, threads_per_worker=1, dashboard_address=None) as cluster:
        remote = run_monte_carlo(scenario, range(2), tmp_path / "dask", dask_scheduler=cluster.scheduler_address)
    assert [RUNS_TABLE.to_csv(r) for r in remote.rows] == [RUNS_TABLE.to_csv(r) for r in local.rows]
    assert (tmp_path / "dask" / "nees.csv").read_text() == (tmp_path / "local" / "nees.csv").read_text()


def test_a_tumbling_study_writes_strict_json_with_null_where_no_expectation_exists(tmp_path):
    scenario = _short(120.0)
    scenario.target.spin_rate_deg_s = 0.2
    result = run_monte_carlo(scenario, range(2), tmp_path, workers=1)
    text = (tmp_path / "summary.json").read_text()
    summary = json.loads(text, parse_constant=_refuse_constant)  # no NaN, Infinity
    assert summary["expected_nees_median"] is None and summary["nees_share_inside_expected_band"] is None
    assert result.summary["nees_share_inside_expected_band"] is None
    assert np.all(np.isnan(result.nees.expected_lower_95))
