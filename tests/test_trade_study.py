"""The propellant trade study (drake_inspect/studies/trade_study.py, sims/trade_study.py) and docs/propellant.md."""

import dataclasses
import json
from pathlib import Path

import pytest
import trade_study as trade_sim

from drake_inspect.scenario import Scenario
from drake_inspect.sim.closed_loop import run_closed_loop
from drake_inspect.studies.rows import read_rows
from drake_inspect.studies.trade_study import (
    TRADE_TABLE,
    TradeRow,
    pareto_front,
    propellant_markdown,
    run_trade_study,
    run_weights,
    weight_grid,
    weighted_scenario,
)

DOCS = Path(__file__).resolve().parents[1] / "docs"


def _refuse_constant(constant):
    raise ValueError(f"not strict JSON: {constant}")


def _short(duration_s: float = 300.0) -> Scenario:
    scenario = Scenario()
    scenario.duration_orbits = duration_s / scenario.plant.orbital_period_s
    return scenario


def _row(r: float, delta_v: float, trace: float, unsafe: bool = False, final: float | None = None) -> TradeRow:
    # trace: the second half's mean of max_j tr P_j, the front's measure; final: the last step's (default trace).
    final = trace if final is None else final
    return TradeRow(r, 10.0, delta_v, delta_v, final, trace, 8 * final, 0, 93, 93, 0.0, 0.05, unsafe, False, 0.1, 10.0)


def test_the_grid_is_every_pair_once_and_refuses_repeats_and_non_positive_weights():
    assert weight_grid([100, 1], [10, 1]) == [(1.0, 1.0), (100.0, 1.0), (1.0, 10.0), (100.0, 10.0)]
    with pytest.raises(ValueError, match="distinct"):
        weight_grid([1, 1], [10])
    with pytest.raises(ValueError, match="control weight must be > 0"):
        weight_grid([0], [10])
    weighted = weighted_scenario(Scenario(), (1e3, 5.0))
    assert (weighted.mpc.control_weight_per_kN2, weighted.mpc.covariance_weight_per_km2) == (1e3, 5.0)
    assert Scenario().mpc.control_weight_per_kN2 == 1.0  # a copy


def test_the_pareto_front_keeps_the_safe_runs_nothing_beats_on_both():
    rows = [
        _row(1, 120.0, 1e-5),
        _row(10, 60.0, 2e-5),
        _row(100, 70.0, 3e-5),  # beaten by R = 10 on both
        _row(1000, 10.0, 1e-3),
        _row(1e4, 5.0, 1e-6, unsafe=True),  # would beat every row, but it is unsafe
        _row(1e5, 60.0, 2e-5),  # ties R = 10: neither beats the other
    ]
    assert [row.control_weight_per_kN2 for row in pareto_front(rows)] == [1000, 10, 1e5, 1]


def test_the_front_is_drawn_on_the_second_halfs_mean_not_the_last_step():
    # R = 10 ends on a lucky phase (the last step's trace below R = 1's) but holds more over the second half:
    # R = 1 is not beaten, and R = 100, cheaper and better held than R = 10, beats it.
    rows = [_row(1, 120.0, 1e-5, final=2e-5), _row(10, 80.0, 4e-5, final=5e-6), _row(100, 70.0, 3e-5, final=6e-5)]
    assert [row.control_weight_per_kN2 for row in pareto_front(rows)] == [100, 1]


def test_a_row_is_the_closed_loop_of_its_weights_and_costlier_thrust_spends_less():
    scenario = _short()
    row = run_weights(scenario, (1e3, 10.0))
    run = run_closed_loop(weighted_scenario(scenario, (1e3, 10.0)))
    summary = run.summary()
    assert row.total_delta_v_m_s == summary["total_delta_v_m_s"]
    assert row.delta_v_per_orbit_m_s == pytest.approx(summary["total_delta_v_m_s"] / scenario.duration_orbits)
    assert row.max_final_point_trace_km2 == summary["max_final_point_trace_km2"]
    assert row.late_max_point_trace_mean_km2 == summary["late_max_point_trace_mean_km2"]
    assert (row.unsafe, row.inspection_missed) == (bool(run.safety_failures()), bool(run.inspection_failures()))
    cheap = run_weights(scenario, (1.0, 10.0))
    # The paper's R makes thrust nearly free: a thousand times dearer thrust approaches on less propellant.
    assert row.total_delta_v_m_s < 0.5 * cheap.total_delta_v_m_s


def test_the_study_writes_rows_summary_doc_and_figure_and_resumes(tmp_path, capsys):
    paper = Path(trade_sim.__file__).parent / "scenarios" / "paper.yaml"
    argv = ["--scenario", str(paper), "--duration", "180",
            "--control-weights", "1", "1000", "--workers", "1", "--output-dir", str(tmp_path)]  # fmt: skip
    assert trade_sim.main(argv) == 0
    out = capsys.readouterr().out
    assert "shipped" in out and "Pareto" in out
    rows = read_rows(tmp_path / "trade.csv", TRADE_TABLE)
    assert [row.weights for row in rows] == [(1.0, 10.0), (1000.0, 10.0)]
    summary = json.loads((tmp_path / "summary.json").read_text(), parse_constant=_refuse_constant)
    assert summary["shipped_weights"] == [1.0, 10.0] and summary["scenario_name"] == "paper.yaml"
    assert summary["command"].startswith("python sims/trade_study.py --scenario ")
    assert (tmp_path / "propellant.md").read_text() == propellant_markdown(rows, summary)
    assert (tmp_path / "propellant_pareto.png").stat().st_size > 10_000
    # One more weight: the finished rows are kept (the settings leave the weights out), one run more.
    scenario = trade_sim.load_scenario(paper).with_overrides(duration_s=180.0)
    more = run_trade_study(scenario, weight_grid([1, 1000, 1e6], [10]), tmp_path, workers=1, resume=True)
    assert [TRADE_TABLE.to_csv(row) for row in more.rows[:2]] == [TRADE_TABLE.to_csv(row) for row in rows]
    assert more.rows[2].control_weight_per_kN2 == 1e6 and not (tmp_path / "propellant_pareto.png").exists()


def test_docs_propellant_md_is_its_studys_rendering():
    """docs/propellant.md is propellant_markdown of the study run it keeps beside it: no number typed by hand."""
    rows = read_rows(DOCS / "propellant_trade.csv", TRADE_TABLE)
    summary = json.loads((DOCS / "propellant_summary.json").read_text(), parse_constant=_refuse_constant)
    assert (DOCS / "propellant.md").read_text() == propellant_markdown(rows, summary)
    assert summary["pareto_front"] == [list(row.weights) for row in pareto_front(rows)]
    assert summary["scenario_name"] == "camera.yaml" and summary["duration_orbits"] == 1.0
    assert summary["shipped_in_grid"] and (DOCS / "propellant_pareto.png").is_file()
    # The runs are of camera.yaml as shipped, but for the two weights; one orbit of 93 steps each.
    camera = Path(trade_sim.__file__).parent / "scenarios" / "camera.yaml"
    assert summary["scenario"] == dataclasses.asdict(trade_sim.load_scenario(camera))
    assert {row.steps for row in rows} == {93}
