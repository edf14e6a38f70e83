"""The docs' results tables come from runs: rendered from the results file, and current."""

import dataclasses
import json

import numpy as np
import pytest
import results_tables

from drake_inspect.scenario import Scenario, load_scenario
from drake_inspect.sim.closed_loop import run_closed_loop
from drake_inspect.studies.scenario_results import (
    read_results,
    render_markdown,
    result_of,
    scenario_digest,
    tabled_scenarios,
    write_results,
)

META = {"commit": "abc1234", "machine": "test", "drake_version": "1.51.1"}


@pytest.fixture(scope="module")
def short_result():
    scenario = Scenario()
    scenario.duration_orbits = 5 * scenario.time_step_s / scenario.plant.orbital_period_s
    run = run_closed_loop(scenario)
    return run, result_of(run, "paper", 5)


def test_a_result_holds_what_its_run_did(short_result):
    run, dut = short_result
    summary = run.summary()
    assert (dut.steps, dut.points, dut.exit_code) == (5, 8, 5)
    assert dut.converged_steps == summary["solver_status_counts"]["CONVERGED"]
    np.testing.assert_allclose(dut.delta_v_m_s, summary["total_delta_v_m_s"], rtol=0)
    np.testing.assert_allclose(dut.min_distance_samples_m, 1e3 * summary["min_distance_at_samples_km"], rtol=1e-15)
    np.testing.assert_allclose(dut.solve_median_ms, 1e3 * np.median(run.solve_time_s), rtol=1e-15)
    assert (
        dut.late_max_point_trace_mean_km2
        == run.late_max_point_trace_mean_km2
        == summary["late_max_point_trace_mean_km2"]
    )
    # Every corner is measured from t_1 on: the last first sight is t_1.
    assert dut.points_never_seen == [] and dut.last_first_sight_s == 60.0
    np.testing.assert_allclose(dut.delta_v_per_orbit_m_s, dut.delta_v_m_s / dut.orbits, rtol=0)
    # The certificate's share over the steps t_1.. (t_0 has none), as summary.json gives it.
    assert dut.certified_share == summary["certified_share"] == np.mean(run.certified[1:])
    assert dut.scenario_sha256 == scenario_digest(run.scenario)


def test_a_scenario_file_is_stale_when_a_field_changes_not_a_comment(tmp_path):
    text = (results_tables.SCENARIOS / "camera.yaml").read_text()
    digests = []
    for edited in (
        text,
        "# a new comment\n" + text,
        text.replace("keep_out_between_samples: 14", "keep_out_between_samples: 13"),
    ):
        (tmp_path / "camera.yaml").write_text(edited)
        digests.append(scenario_digest(load_scenario(tmp_path / "camera.yaml")))
    assert digests[0] == digests[1] != digests[2]


def test_tables_render_from_the_data_and_round_trip_through_the_file(short_result, tmp_path):
    _, result = short_result
    other = dataclasses.replace(result, name="camera", points_never_seen=[3, 4], last_first_sight_s=None)
    path = tmp_path / "scenarios.json"
    write_results(path, {"paper": result, "camera": other}, META)
    meta, results = read_results(path)
    assert meta == META and results == {"paper": result, "camera": other}
    text = "intro\n<!-- results:scenarios camera paper -->\nold table\n<!-- /results:scenarios -->\nafter\n"
    rendered = render_markdown(text, results, meta)
    assert tabled_scenarios(text) == ["camera", "paper"]
    lines = rendered.splitlines()
    assert lines[0] == "intro" and lines[-1] == "after" and "old table" not in rendered
    rows = [line for line in lines if line.startswith("| camera") or line.startswith("| paper")]
    assert [row.split("|")[1].strip() for row in rows] == ["camera", "paper"]
    assert "| 2 of 8 |" in rows[0] and "| none |" in rows[1] and f"{result.delta_v_per_orbit_m_s:.1f}" in rows[1]
    assert "abc1234" in rendered
    # Rendering is idempotent: a current document renders to itself.
    assert render_markdown(rendered, results, meta) == rendered
    with pytest.raises(ValueError, match="no result: \\['sunlit'\\]"):
        render_markdown("<!-- results:scenarios sunlit -->\n<!-- /results:scenarios -->", results, meta)
    # A file of another version's results is named, with the command that replaces it.
    stored = json.loads(path.read_text())
    del stored["runs"]["paper"]["late_max_point_trace_mean_km2"]
    path.write_text(json.dumps(stored))
    with pytest.raises(ValueError, match=r"run of paper .*missing \['late_max_point_trace_mean_km2'\].*--run"):
        read_results(path)
    stored["runs"]["paper"]["late_max_point_trace_mean_km2"] = 1e-6
    stored["runs"]["camera"]["retired_field"] = 1.0
    path.write_text(json.dumps(stored))
    with pytest.raises(ValueError, match=r"run of camera .*unknown \['retired_field'\].*--run"):
        read_results(path)


def test_every_table_in_the_docs_is_current():
    # Only once the docs have tables: then the results file must exist, render every table as it is,
    # and every scenario file must be the one that was run.
    tabled = [name for path in results_tables.documents() for name in tabled_scenarios(path.read_text())]
    if not tabled:
        pytest.skip("no results table in the docs yet")
    assert results_tables.DEFAULT_RESULTS.is_file()
    assert results_tables.stale(results_tables.DEFAULT_RESULTS) == []


def test_a_partial_run_at_another_commit_is_refused():
    # The tables carry one commit: rerunning some scenarios elsewhere would relabel the rest.
    meta, results = {"commit": "aaaaaaa"}, {"paper": None, "safe": None}
    with pytest.raises(ValueError, match="paper"):
        results_tables.check_partial_run(meta, results, ["safe"], "bbbbbbb")
    results_tables.check_partial_run(meta, results, ["safe"], "aaaaaaa")
    results_tables.check_partial_run(meta, results, ["paper", "safe"], "bbbbbbb")
