"""The benchmark (drake_inspect.studies.benchmark, benchmarks/mpc_solve.py) on its quick budget.

Timings are not asserted (speed targets live in the benchmark itself); what is asserted is that every
part of each section ran on the inputs it names, that its records hold what they claim (counts add up,
values finite where the part measured them, NaN only where the record says nothing was measured), that
the targets are judged from the fields they name, and that bench.json reads back into the same records.
"""

import copy
import dataclasses
import io
import json
import math
import operator
import re
from contextlib import redirect_stdout

import mpc_solve
import numpy as np
import pytest

from drake_inspect.mpc.solution import SolverStatus
from drake_inspect.mpc.solvers import SOLVERS as REGISTERED_SOLVERS
from drake_inspect.studies.benchmark.bench_json import from_json, read_bench_json, to_json, write_bench_json
from drake_inspect.studies.benchmark.budget import QUICK, SECTIONS, SOLVERS, Budget
from drake_inspect.studies.benchmark.geometry import GEOMETRY_SCENARIOS, spread_steps
from drake_inspect.studies.benchmark.report import report_lines
from drake_inspect.studies.benchmark.run import run_benchmark
from drake_inspect.studies.benchmark.safety import SAFETY_VARIANTS
from drake_inspect.studies.benchmark.targets import TARGETS, judge, read_field

#: J* of two solves of one problem: ten times the solvers' own tolerances (SNOPT's "Major optimality
#: tolerance" and IPOPT's constr_viol_tol, 1e-6), relative, as in test_reference_mpc.py.
SOLVER_AGREEMENT = 1e-5
COMPARE = {">=": operator.ge, "<=": operator.le, "<": operator.lt, "==": operator.eq}


@pytest.fixture(scope="module")
def quick():
    """Both sections on the quick budget: the report, its progress reports and its bench.json text."""
    progress = []
    report = run_benchmark(QUICK, SECTIONS, mpc_solve.SCENARIOS, on_progress=lambda *a: progress.append(a))
    return report, progress


def floats(record, path=""):
    """(dotted path, value) of every float in ``record``, through records, dicts and lists."""
    if dataclasses.is_dataclass(record):
        for field in dataclasses.fields(record):
            yield from floats(getattr(record, field.name), f"{path}.{field.name}".lstrip("."))
    elif isinstance(record, dict):
        for key, value in record.items():
            yield from floats(value, f"{path}.{key}")
    elif isinstance(record, list):
        for i, value in enumerate(record):
            yield from floats(value, f"{path}[{i}]")
    elif isinstance(record, float):
        yield path, record


def unmeasured_in_series(series, prefix: str) -> set[str]:
    """A growth series' fields its rows say were not measured."""
    out = set()
    if len({r.size for r in series.rows}) < 2:  # an exponent needs two sizes
        out |= {f"{prefix}.{f}" for f in vars(series) if f.startswith("growth_exponent")}
    for i, row in enumerate(series.rows):
        if row.status_counts["CONVERGED"] == 0:
            out |= {f"{prefix}.rows[{i}].median_ms_converged_steps", f"{prefix}.growth_exponent_converged_steps"}
        if series.fitted_on != "median_call_ms":  # the series timed the solve alone
            out.add(f"{prefix}.rows[{i}].median_call_ms")
    return out


def unmeasured_comparison(comparison, prefix: str) -> set[str]:
    """A comparison of J* over no step where both converged measures nothing but its count."""
    if comparison.steps_both_converged:
        return set()
    return {f"{prefix}.{f}" for f, v in vars(comparison).items() if isinstance(v, float)}


def unmeasured(report) -> set[str]:
    """The fields the records themselves say were not measured, each by its documented reason."""
    out = set()
    paper, geometry = report.paper, report.geometry
    for group in ("horizon_growth", "point_growth"):
        for name, series in getattr(paper, group).items():
            out |= unmeasured_in_series(series, f"paper.{group}.{name}")
    for solver, literal in paper.literal.items():
        for key, comparison in literal.value_comparison.items():
            out |= unmeasured_comparison(comparison, f"paper.literal.{solver}.value_comparison.{key}")
    out |= unmeasured_comparison(paper.reference_accuracy, "paper.reference_accuracy")
    for name, run in paper.safety.runs.items():
        if run.variant == "paper":  # the ratios' reference
            out.add(f"paper.safety.runs.{name}.median_solve_ratio_to_paper")
    for name, scenario in geometry.scenarios.items():
        prefix = f"geometry.scenarios.{name}"
        if "ipopt" not in scenario.literal.solvers:
            out.add(f"{prefix}.speedup_project_snopt_vs_literal_ipopt")
        for solver, literal in scenario.literal.solvers.items():
            for key, comparison in literal.value_comparison.items():
                out |= unmeasured_comparison(comparison, f"{prefix}.literal.solvers.{solver}.value_comparison.{key}")
    growth = geometry.point_growth
    if not {8, 98} <= {r.size for r in growth.series.rows}:
        out.add("geometry.point_growth.median_ratio_98_to_8")
    out |= unmeasured_in_series(growth.series, "geometry.point_growth.series")
    out |= {f"targets[{i}].value" for i, v in enumerate(report.targets) if v.held is None}
    return out


@pytest.mark.slow
def test_every_value_is_finite_where_its_record_says_it_was_measured(quick):
    report, _ = quick
    not_finite = {path for path, value in floats(report) if not math.isfinite(value)}
    assert not_finite <= unmeasured(report), sorted(not_finite - unmeasured(report))
    # In the quick budget some are expected not measured: the literal's one-size series, the geometry IPOPT.
    assert "geometry.scenarios.camera.speedup_project_snopt_vs_literal_ipopt" in not_finite


@pytest.mark.slow
def test_the_paper_section_runs_on_the_inputs_it_names(quick):
    paper = quick[0].paper
    steps = QUICK.paper_steps
    assert paper.steps == steps
    for solver in SOLVERS:
        project = paper.project[solver]
        assert project.run.solve.steps == steps == sum(project.run.status_counts.values())
        assert sum(project.run.plan_source_counts.values()) == steps
        assert 0.0 < project.glue_fraction < 1.0 and project.solver_fraction == pytest.approx(1 - project.glue_fraction)
        literal = paper.literal[solver]
        assert literal.solve.steps == QUICK.literal_steps == sum(literal.status_counts.values())
        # The build is inside the timed call: build + solve is never faster than the solve.
        assert literal.per_step_with_build.median_ms >= literal.solve.median_ms
        assert set(literal.value_comparison) == {f"project_{s}" for s in SOLVERS}
    assert paper.reference_accuracy.steps == QUICK.literal_steps
    assert set(paper.warm_versus_cold) == set(QUICK.warm_start_solvers)
    for replay in paper.warm_versus_cold.values():
        assert replay.warm.solve.steps == replay.cold.solve.steps == replay.cold_zero_plan.solve.steps == steps
        assert (
            replay.warm_to_cold_median_iterations
            == replay.warm.solve.median_iterations / replay.cold.solve.median_iterations
        )
    assert set(paper.horizon_growth) == {f"project_{s}{p}" for s in SOLVERS for p in ("", "_station_keeping")} | {
        "literal_ipopt"
    }
    for name, series in paper.horizon_growth.items():
        horizons = QUICK.literal_horizons if name == "literal_ipopt" else QUICK.horizons
        assert [row.size for row in series.rows] == list(horizons)
        runs = QUICK.literal_scaling_steps if name == "literal_ipopt" else QUICK.scaling_steps
        assert all(row.solve.steps == runs == sum(row.status_counts.values()) for row in series.rows)
    assert [row.size for row in paper.point_growth["project_snopt"].rows] == list(QUICK.point_counts)
    assert [row.size for row in paper.point_growth["literal_ipopt"].rows] == list(QUICK.literal_point_counts)
    # The point series is fitted on the whole call, which holds the solve.
    for row in paper.point_growth["project_snopt"].rows:
        assert row.median_call_ms >= row.solve.median_ms
    runs = paper.safety.runs
    assert set(runs) == {f"{v}_{s}" for v, (_, solvers) in SAFETY_VARIANTS.items() for s in solvers}
    for run in runs.values():
        assert run.solve.steps == steps * run.runs
        assert sum(run.plan_source_counts.values()) == steps
        assert run.continuous_dip_km == pytest.approx(paper.min_distance_km - run.min_distance_continuous_km)
        if run.variant != "paper":
            paper_run = runs[f"paper_{run.solver}"]
            assert run.median_solve_ratio_to_paper == pytest.approx(run.solve.median_ms / paper_run.solve.median_ms)
    assert paper.safety.fallback_recheck.steps == steps - 1


@pytest.mark.slow
def test_both_formulations_reach_one_optimum_where_both_converged(quick):
    paper = quick[0].paper
    comparison = paper.literal["ipopt"].value_comparison["project_snopt"]
    # One literal step, at x(t_0), where both converge (the budget says so); a NaN would fail here.
    assert comparison.steps_both_converged >= 1
    assert comparison.max_relative_difference <= SOLVER_AGREEMENT
    accuracy = paper.reference_accuracy
    assert accuracy.steps_both_converged >= 1 and accuracy.max_relative_difference <= SOLVER_AGREEMENT


@pytest.mark.slow
def test_the_geometry_section_runs_on_the_inputs_it_names(quick):
    geometry = quick[0].geometry
    assert list(geometry.scenarios) == list(GEOMETRY_SCENARIOS)
    for scenario in geometry.scenarios.values():
        assert set(scenario.project) == {"snopt", *QUICK.geometry_solvers}
        snopt = scenario.project["snopt"]
        assert snopt.solve.steps == QUICK.geometry_steps == sum(snopt.status_counts.values())
        assert snopt.converged_share == snopt.status_counts["CONVERGED"] / QUICK.geometry_steps
        literal = scenario.literal
        assert literal.steps == spread_steps(QUICK.geometry_literal_steps, QUICK.geometry_steps)
        assert set(literal.solvers) == set(QUICK.geometry_solvers)
        for r in literal.solvers.values():
            assert r.solve.steps == len(literal.steps)
            assert r.solve.max_ms <= r.per_step_with_build.max_ms
            assert r.solve.median_iterations <= QUICK.geometry_literal_max_iterations
            for comparison in r.value_comparison.values():
                assert comparison.steps_both_converged <= r.status_counts["CONVERGED"]
    rows = geometry.point_growth.series.rows
    assert [row.size for row in rows] == list(QUICK.geometry_point_counts)
    assert all(row.solve.steps == QUICK.geometry_point_steps for row in rows)


@pytest.mark.slow
def test_targets_are_judged_from_the_fields_they_name(quick):
    report, _ = quick
    paper = report.paper
    verdicts = {v.name: v for v in report.targets}
    assert list(verdicts) == [t.name for t in TARGETS]  # both sections ran: every target judged
    for target in TARGETS:
        verdict = verdicts[target.name]
        assert (verdict.field, verdict.comparison, verdict.threshold) == (
            target.field,
            target.comparison,
            target.threshold,
        )
        value = float(read_field(report, target.field))
        np.testing.assert_equal(verdict.value, value)
        expected = None if math.isnan(value) else COMPARE[target.comparison](value, target.threshold)
        assert verdict.held is expected
    # Two read by hand: the fields hold what their names say.
    speedup = paper.literal["ipopt"].solve.median_ms / paper.project["snopt"].run.solve.median_ms
    np.testing.assert_allclose(verdicts["speedup_project_snopt_vs_literal_ipopt"].value, speedup)
    glue = verdicts["glue_fraction_project_snopt"]
    assert glue.value == paper.project["snopt"].glue_fraction and glue.comparison == "<"


@pytest.mark.slow
def test_a_fabricated_record_fails_its_target_and_the_table_says_so(quick):
    report, _ = quick
    for target in TARGETS:
        for missed in (True, False):
            fabricated = copy.deepcopy(report)
            value = fabricated_value(target, missed)
            set_field(fabricated, target.field, value)
            fabricated.targets = judge(fabricated)
            (verdict,) = [v for v in fabricated.targets if v.name == target.name]
            assert verdict.held is (not missed), (target.name, value)
            line = next(line for line in report_lines(fabricated) if line.strip().startswith(target.name + ":"))
            assert line.endswith("MISSED" if missed else "held")
    set_field(fabricated, TARGETS[0].field, float("nan"))
    (verdict,) = [v for v in judge(fabricated) if v.name == TARGETS[0].name]
    assert verdict.held is None


def fabricated_value(target, missed: bool) -> float:
    """A value on the failing (``missed``) or holding side of ``target``'s threshold."""
    step = max(abs(target.threshold), 1.0) * 0.01
    if target.comparison == "==":
        return target.threshold + step if missed else target.threshold
    if target.comparison == "<":  # strict: the threshold itself misses
        return target.threshold if missed else target.threshold - step
    above = target.comparison == "<="
    return target.threshold + (step if above == missed else -step)


def set_field(record, path: str, value) -> None:
    *parents, last = path.split(".")
    for part in parents:
        record = record[part] if isinstance(record, dict) else getattr(record, part)
    if isinstance(record, dict):
        record[last] = value
    else:
        setattr(record, last, value)


@pytest.mark.slow
def test_bench_json_reads_back_into_the_same_records(quick, tmp_path):
    report, progress = quick
    path = write_bench_json(report, tmp_path)
    text = path.read_text()
    json.loads(text, parse_constant=lambda name: pytest.fail(f"{name} in bench.json: not strict JSON"))
    back = read_bench_json(path)
    assert to_json(back) == to_json(report) == text.rstrip("\n")
    assert type(back.paper.safety.runs["paper_snopt"].solve) is type(report.paper.safety.runs["paper_snopt"].solve)
    assert math.isnan(back.geometry.point_growth.median_ratio_98_to_8)  # null in the file, NaN again
    # A key the records do not have is refused, naming where.
    data = json.loads(text)
    data["paper"]["project"]["snopt"]["run"]["solve"]["mean_ms"] = 1.0
    with pytest.raises(ValueError, match=r"bench\.paper\.project\.snopt\.run\.solve: SolveStats keys differ"):
        from_json(json.dumps(data))
    # Progress: from (0, total) to (total, total), one part at a time.
    total = progress[0][1]
    assert progress == [(done, total) for done in range(total + 1)]


@pytest.mark.slow
def test_the_command_line_prints_and_writes_the_report_of_the_quick_budget(quick, tmp_path, monkeypatch):
    report, _ = quick
    calls = []

    def run_benchmark_stub(budget, sections, scenario_dir, on_progress):
        calls.append((budget, sections, scenario_dir))
        return report

    monkeypatch.setattr(mpc_solve, "run_benchmark", run_benchmark_stub)
    printed = io.StringIO()
    with redirect_stdout(printed):
        assert mpc_solve.main(["--quick", "--sections", "geometry", "paper", "--output-dir", str(tmp_path)]) == 0
    assert calls == [(QUICK, ("geometry", "paper"), mpc_solve.SCENARIOS)]
    assert (tmp_path / "bench.json").read_text().rstrip("\n") == to_json(report)
    lines = printed.getvalue().splitlines()
    assert lines[: len(report_lines(report))] == report_lines(report)
    for expected in (
        "paper: 11 steps",
        "horizon project_snopt_station_keeping",
        "fallback re-check",
        "camera project snopt",
    ):
        assert any(expected in line for line in lines), expected
    assert lines[-1].startswith(f"wrote {tmp_path / 'bench.json'}")


@pytest.mark.slow
def test_scenario_times_the_closed_loop_of_a_scenario_file(tmp_path):
    printed = io.StringIO()
    scenario = mpc_solve.SCENARIOS / "paper.yaml"
    with redirect_stdout(printed):
        assert mpc_solve.main(["--scenario", str(scenario), "--duration", "180", "--output-dir", str(tmp_path)]) == 0
    report = read_bench_json(tmp_path / "bench.json")
    assert report.sections == ["scenario"] and report.paper is None and report.targets == []
    timing = report.scenario
    assert timing.steps == 3 and timing.path == str(scenario)
    # t_f goes through duration_orbits (t_f / T) and back: equal to rounding.
    np.testing.assert_allclose(timing.duration_s, 180.0, rtol=1e-12)
    assert list(timing.loops) == list(REGISTERED_SOLVERS)  # every registered solver without --solver
    for loop in timing.loops.values():
        assert loop.solve.steps == 3 == sum(loop.status_counts.values()) == sum(loop.plan_source_counts.values())
        assert loop.converged_share == loop.status_counts[SolverStatus.CONVERGED.name] / 3
        assert loop.solve.median_ms <= loop.solve.p90_ms <= loop.solve.max_ms
        # A short run may be unsafe or miss the inspection: the benchmark still measured it (exit 0), and
        # the table says so under the loop's row.
        for failure in loop.safety_failures + loop.inspection_failures:
            assert failure in printed.getvalue()
    for solver in REGISTERED_SOLVERS:
        assert any(line.startswith(f"project {solver}") for line in printed.getvalue().splitlines())
    with redirect_stdout(io.StringIO()):
        assert mpc_solve.main(["--scenario", str(scenario), "--orbits", "0.02", "--solver", "snopt",
                               "--output-dir", str(tmp_path)]) == 0  # fmt: skip
    assert list(read_bench_json(tmp_path / "bench.json").scenario.loops) == ["snopt"]


@pytest.mark.parametrize(
    "argv, message",
    [
        (["--quick", "--scenario", "x.yaml"], "--quick applies to the sections"),
        (["--solver", "snopt"], "apply to --scenario"),
        (["--sections", "paper", "--scenario", "x.yaml"], "not allowed with argument"),
        (["--scenario", "no_such_file.yaml"], "does not exist"),
        (["--sections", "nonsense"], "invalid choice"),
    ],
)
def test_the_command_line_refuses_bad_input_with_one_line(argv, message, tmp_path, capsys):
    output_dir = tmp_path / "bench"
    assert mpc_solve.main([*argv, "--output-dir", str(output_dir)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and message in err[0]
    assert not output_dir.exists()  # nothing on disk before the input is valid


def test_a_budget_that_cannot_measure_names_its_field():
    with pytest.raises(ValueError, match="budget.scaling_steps must be >= 1"):
        dataclasses.replace(QUICK, scaling_steps=0).validate()
    with pytest.raises(ValueError, match="budget.geometry_solvers must be a subset"):
        Budget(None, None, 1, 1, (8,), (8,), 1, geometry_solvers=("cplex",)).validate()
    with pytest.raises(ValueError, match="sections must be a non-empty subset"):
        run_benchmark(QUICK, ("nonsense",))


def test_spread_steps_take_the_middle_of_equal_parts():
    assert spread_steps(2, 93) == [23, 69]
    assert spread_steps(5, 3) == [0, 1, 2]


def test_the_docs_list_every_target_as_the_table_says():
    text = (mpc_solve.SCENARIOS.parents[1] / "docs" / "benchmark.md").read_text()
    table = re.search(r"<!-- targets-table -->\n(.*?)<!-- /targets-table -->", text, re.S)
    assert table is not None, "docs/benchmark.md lost its targets table"
    rows = [
        [cell.strip().strip("`") for cell in line.strip("|").split("|")] for line in table.group(1).splitlines()[2:]
    ]
    listed = [(name, field, holds.split()[0], float(holds.split()[1]), meaning) for name, field, holds, meaning in rows]
    assert listed == [(t.name, t.field, t.comparison, t.threshold, t.meaning) for t in TARGETS]
