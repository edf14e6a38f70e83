"""The benchmark end to end on a short run (benchmarks/mpc_solve.py): it runs and its report adds up.

Timings are not asserted (speed targets live in the benchmark itself); what is
asserted is that every section ran on the inputs it names and that the targets
are judged from the values reported beside them.
"""

import dataclasses
import json

import mpc_solve
import pytest

from drake_inspect.scenario import Scenario

SMOKE = mpc_solve.Budget(
    literal_steps=2,
    scaling_steps=2,
    literal_scaling_steps=1,
    literal_point_counts=(8,),
    literal_horizons=(8,),
    closed_loop_repeats=1,
    horizons=(8, 16),
    point_counts=(8, 64),
)


@pytest.fixture(scope="module")
def short_run():
    # 0.15 orbits (833 s) reaches station keeping (t >= 600 s), where the second horizon series starts.
    scenario = dataclasses.replace(Scenario(), duration_orbits=0.15)
    return scenario, mpc_solve.run_benchmark(scenario, SMOKE, ("paper",))


GEOMETRY_SMOKE = dataclasses.replace(
    SMOKE,
    geometry_steps=2,
    geometry_literal_steps=1,
    geometry_point_steps=1,
    geometry_point_counts=(8, 26),
    # The literal with IPOPT takes 200 iterations (tens of seconds) on these states; the full run has it.
    geometry_solvers=("snopt",),
)


@pytest.fixture(scope="module")
def geometry_run():
    return mpc_solve.run_benchmark(Scenario(), GEOMETRY_SMOKE, ("geometry",))


@pytest.mark.slow
def test_every_section_runs_on_the_inputs_it_names(short_run):
    scenario, report = short_run
    json.dumps(report)
    steps = scenario.num_steps
    for solver in mpc_solve.SOLVERS:
        project = report["closed_loop"]["project"][solver]
        assert project["steps"] == steps == sum(project["status_counts"].values())
        assert 0.0 < project["glue_fraction"] < 1.0
        literal = report["closed_loop"]["literal"][solver]
        assert literal["steps"] == SMOKE.literal_steps
        replay = report["cold_versus_warm"][solver]
        assert all(replay[start]["steps"] == steps for start in ("warm", "cold", "cold_zero_plan"))
    assert report["reference_accuracy"]["steps"] == SMOKE.literal_steps
    series = report["horizon_scaling"]
    assert set(series) == {
        "project_snopt",
        "project_snopt_station_keeping",
        "project_ipopt",
        "project_ipopt_station_keeping",
        "literal_ipopt",
    }
    for name, r in series.items():
        horizons = SMOKE.literal_horizons if name == "literal_ipopt" else SMOKE.horizons
        assert [row["horizon_steps"] for row in r["rows"]] == list(horizons)
    assert [row["points"] for row in report["point_scaling"]["project_snopt"]["rows"]] == list(SMOKE.point_counts)
    safety = report["safety"]
    for name in mpc_solve.SAFETY_VARIANTS:
        assert safety[f"{name}_snopt"]["steps"] == steps * safety[f"{name}_snopt"]["runs"]
        assert sum(safety[f"{name}_snopt"]["plan_source_counts"].values()) == steps
    assert safety["fallback_recheck"]["steps"] == steps - 1


@pytest.mark.slow
def test_targets_are_judged_from_the_reported_values(short_run, capsys):
    _, report = short_run
    targets, held = report["targets"], report["targets"]["held"]
    literal_ipopt = report["closed_loop"]["literal"]["ipopt"]
    project_snopt = report["closed_loop"]["project"]["snopt"]
    speedup = literal_ipopt["median_ms"] / project_snopt["median_ms"]
    assert targets["speedup_project_snopt_vs_literal_ipopt"]["value"] == pytest.approx(speedup)
    assert held["speedup"] == (speedup >= mpc_solve.MIN_SPEEDUP)
    assert held["glue"] == (project_snopt["glue_fraction"] < mpc_solve.MAX_GLUE_FRACTION)
    between = report["safety"]["between_samples_4_snopt"]
    ratio = between["median_ms"] / report["safety"]["paper_snopt"]["median_ms"]
    assert targets["between_samples_median_solve_ratio_snopt"]["value"] == pytest.approx(ratio)
    assert held["between_samples_solve_ratio"] == (ratio <= mpc_solve.MAX_BETWEEN_SAMPLES_SOLVE_RATIO)
    dip = report["scenario_min_distance_km"] - between["min_distance_continuous_km"]
    assert held["between_samples_continuous"] == (dip <= mpc_solve.MAX_CONTINUOUS_DIP_KM)
    exponent = report["horizon_scaling"]["project_snopt"]["growth_exponent"]
    assert held["horizon_growth"] == (exponent <= mpc_solve.MAX_GROWTH_EXPONENT)
    # Both formulations solve the same problem: where both converged, J* agrees (the 1e-6).
    comparison = literal_ipopt["value_comparison"]["project_snopt"]
    assert comparison["steps_both_converged"] >= 1
    assert comparison["max_relative_difference"] <= mpc_solve.MAX_VALUE_RELATIVE_DIFFERENCE
    mpc_solve.print_table(report)
    printed = capsys.readouterr().out
    assert "targets:" in printed and "horizon project_snopt_station_keeping" in printed
    assert "safety between_samples_4_snopt" in printed and "fallback re-check" in printed


@pytest.mark.slow
def test_the_geometry_section_runs_on_the_inputs_it_names_and_judges_its_targets(geometry_run, capsys):
    report = geometry_run
    json.dumps(report)
    assert "closed_loop" not in report and report["sections"] == ["geometry"]
    held = report["targets"]["held"]
    for name in mpc_solve.GEOMETRY_SCENARIOS:
        project = report["geometry"][name]["project"]
        assert set(project) == {"snopt"}
        snopt = project["snopt"]
        assert snopt["steps"] == 2 == sum(snopt["status_counts"].values())
        assert snopt["converged_share"] == snopt["status_counts"]["CONVERGED"] / 2
        assert held[f"geometry_{name}_converged_share"] == (
            snopt["converged_share"] >= mpc_solve.MIN_GEOMETRY_CONVERGED_SHARE
        )
        assert held[f"geometry_{name}_none_inside_r_min"] == (snopt["samples_inside_r_min"] == 0)
        assert held[f"geometry_{name}_median_solve"] == (snopt["median_ms"] <= mpc_solve.MAX_GEOMETRY_MEDIAN_SOLVE_MS)
        literal = report["geometry"][name]["literal"]
        # One state, the middle of the two-step run; no IPOPT in this budget, so no speedup judged.
        assert literal["steps"] == [1] and literal["snopt"]["steps"] == 1 and "ipopt" not in literal
        assert literal["snopt"]["per_step_with_build"]["median_ms"] >= literal["snopt"]["median_ms"]
        for comparison in literal["snopt"]["value_comparison"].values():
            assert comparison["steps_both_converged"] <= literal["snopt"]["status_counts"]["CONVERGED"]
        assert held[f"geometry_{name}_speedup"] is None
    growth = report["geometry"]["point_growth"]
    assert [row["points"] for row in growth["rows"]] == [8, 26]
    assert all(row["steps"] == 1 for row in growth["rows"])
    assert held["geometry_point_ratio_98_to_8"] is None
    mpc_solve.print_table(report)
    printed = capsys.readouterr().out
    assert "camera project snopt" in printed and "geometry_point_ratio_98_to_8 not measured" in printed


def test_spread_steps_take_the_middle_of_equal_parts():
    assert mpc_solve.spread_steps(2, 93) == [23, 69]
    assert mpc_solve.spread_steps(5, 3) == [0, 1, 2]
