"""Propellant trade study: the closed loop over a grid of control weights R (and covariance weights S).

Each task (R, S) runs the scenario's closed loop with ``mpc.control_weight_per_kN2 = R`` and
``mpc.covariance_weight_per_km2 = S`` and keeps what a mission designer trades: delta-v per orbit against
the largest per-point trace max_j tr P_j, as its mean over the run's second half (the Pareto front's measure:
the last step's value swings with the phase at which the run stops) and at the last step, with the runs'
safety and inspection outcomes.
Only R / S shapes the plan: eq. 22's covariance term and the soft terminal bound's penalty S Gamma_f
rho_s sigma both scale with S, so (c R, c S) is the problem (R, S) times c.

The sweep runs on :mod:`drake_inspect.studies.sweep` like the mesh and the Monte Carlo (local
processes or Dask, resume, the lock); the derived files (summary.json, propellant.md, propellant_pareto.png) are
written together once every row is in.
"""

from __future__ import annotations

import copy
import dataclasses
import json
import math
import time
from collections.abc import Callable, Iterable
from pathlib import Path

import numpy as np

from drake_inspect.files import lock_output_dir, staged_outputs, write_json
from drake_inspect.mpc.solution import SolverStatus
from drake_inspect.scenario import Scenario
from drake_inspect.sim.closed_loop import run_closed_loop
from drake_inspect.studies.rows import RowTable
from drake_inspect.studies.sweep import run_sweep
from drake_inspect.studies.workers import Sweep
from drake_inspect.validation import require_positive


@dataclasses.dataclass
class TradeRow:
    """One (R, S) closed loop (one row of trade.csv)."""

    control_weight_per_kN2: float  # R, per kN^2 (task key)
    covariance_weight_per_km2: float  # S, per km^2 (task key)
    delta_v_per_orbit_m_s: float  # total delta-v of |F|_2 over the run's orbits, m/s per orbit
    total_delta_v_m_s: float  # m/s
    max_final_point_trace_km2: float  # max_j tr P_j(t_M-1), km^2
    late_max_point_trace_mean_km2: float  # mean of max_j tr P_j(t_i) over t_i >= t_M-1 / 2, km^2
    final_covariance_trace_km2: float  # tr P(t_M-1), km^2
    points_never_seen: int  # points no posterior absorbed a measurement of
    steps: int  # MPC steps
    steps_converged: int  # solves of status 1
    recovery_share: float  # steps that followed a recovery or last-resort plan, share
    min_distance_continuous_km: float  # closest approach along the continuous trajectory, km
    unsafe: bool  # ClosedLoopRun.safety_failures() not empty (the sim's exit code 3)
    inspection_missed: bool  # ClosedLoopRun.inspection_failures() not empty (exit code 5)
    solve_time_median_s: float  # s
    wall_time_s: float  # the run's simulation wall time, s

    @property
    def weights(self) -> tuple[float, float]:
        return (self.control_weight_per_kN2, self.covariance_weight_per_km2)


TRADE_TABLE = RowTable.of(TradeRow, key=("control_weight_per_kN2", "covariance_weight_per_km2"))
FIGURE_FILES = ("propellant_pareto.png",)
#: What the study writes from trade.csv once every row is in.
DERIVED_FILES = ("summary.json", "propellant.md", *FIGURE_FILES)


def weight_grid(control_weights: Iterable[float], covariance_weights: Iterable[float]) -> list[tuple[float, float]]:
    """Every (R, S), R and S each > 0 and distinct, sorted by S then R: the study's tasks."""
    grid = []
    for name, values in (("control weight", control_weights), ("covariance weight", covariance_weights)):
        values = [float(v) for v in values]
        if not values or len(set(values)) != len(values):
            raise ValueError(f"the {name}s must be distinct and at least one")
        for value in values:
            require_positive(name, value)
        grid.append(sorted(values))
    return [(r, s) for s in grid[1] for r in grid[0]]


def weighted_scenario(scenario: Scenario, weights: tuple[float, float]) -> Scenario:
    """The scenario with mpc.control_weight_per_kN2 = R and mpc.covariance_weight_per_km2 = S."""
    weighted = copy.deepcopy(scenario)
    weighted.mpc.control_weight_per_kN2, weighted.mpc.covariance_weight_per_km2 = (float(w) for w in weights)
    return weighted


def run_weights(scenario: Scenario, weights: tuple[float, float]) -> TradeRow:
    """One (R, S) closed loop reduced to its row: the sweep's evaluate function."""
    run = run_closed_loop(weighted_scenario(scenario, weights))
    summary = run.summary()
    return TradeRow(
        control_weight_per_kN2=float(weights[0]),
        covariance_weight_per_km2=float(weights[1]),
        delta_v_per_orbit_m_s=summary["total_delta_v_m_s"] / run.scenario.duration_orbits,
        total_delta_v_m_s=summary["total_delta_v_m_s"],
        max_final_point_trace_km2=summary["max_final_point_trace_km2"],
        late_max_point_trace_mean_km2=summary["late_max_point_trace_mean_km2"],
        final_covariance_trace_km2=summary["final_covariance_trace_km2"],
        points_never_seen=len(summary["points_never_seen"]),
        steps=summary["steps"],
        steps_converged=int(np.sum(run.solver_status == SolverStatus.CONVERGED)),
        recovery_share=summary["recovery_share"],
        min_distance_continuous_km=summary["min_distance_continuous_km"],
        unsafe=bool(summary["safety_failures"]),
        inspection_missed=bool(summary["inspection_failures"]),
        solve_time_median_s=summary["solve_time_median_s"],
        wall_time_s=summary["wall_time_s"],
    )


def pareto_front(rows: list[TradeRow]) -> list[TradeRow]:
    """The safe rows no other safe row beats in both delta-v per orbit and the second half's mean largest
    per-point trace (at least as low in both, lower in one), by increasing delta-v."""
    safe = [row for row in rows if not row.unsafe]

    def beats(a: TradeRow, b: TradeRow) -> bool:
        no_worse = a.delta_v_per_orbit_m_s <= b.delta_v_per_orbit_m_s and (
            a.late_max_point_trace_mean_km2 <= b.late_max_point_trace_mean_km2
        )
        return no_worse and (a.delta_v_per_orbit_m_s, a.late_max_point_trace_mean_km2) != (
            b.delta_v_per_orbit_m_s,
            b.late_max_point_trace_mean_km2,
        )

    front = [row for row in safe if not any(beats(other, row) for other in safe)]
    return sorted(front, key=lambda row: row.delta_v_per_orbit_m_s)


@dataclasses.dataclass
class TradeResult:
    """What :func:`run_trade_study` returns."""

    rows: list[TradeRow]  # trade.csv, in task order
    summary: dict  # see trade_summary
    paths: list[Path]  # trade.csv, summary.json, propellant.md, then the figures


def trade_summary(rows: list[TradeRow], scenario: Scenario, name: str, wall_time_s: float, workers: str) -> dict:
    """The study's numbers: the scenario's own weights, the Pareto front, and how the study ran."""
    shipped = (scenario.mpc.control_weight_per_kN2, scenario.mpc.covariance_weight_per_km2)
    return {
        "scenario_name": name,
        "scenario": dataclasses.asdict(scenario),
        "duration_orbits": scenario.duration_orbits,
        "shipped_weights": list(shipped),
        "shipped_in_grid": any(row.weights == shipped for row in rows),
        "pareto_front": [list(row.weights) for row in pareto_front(rows)],
        "rows": len(rows),
        "wall_time_s": wall_time_s,
        "workers": workers,
        "run_wall_time_sum_s": float(sum(row.wall_time_s for row in rows)),
    }


def run_trade_study(
    scenario: Scenario,
    weights: Iterable[tuple[float, float]],
    output_dir: str | Path,
    *,
    name: str = "scenario",
    command: str = "",
    workers: int | None = None,
    dask_scheduler: str | None = None,
    resume: bool = False,
    on_progress: Callable[[int, int], None] | None = None,
    figures: Callable[[list[TradeRow], dict, Path], list[Path]] | None = None,
) -> TradeResult:
    """Runs every (R, S) (rows appended to trade.csv as they finish), then writes summary.json, propellant.md
    (:func:`propellant_markdown`) and the figures (``figures(rows, summary, directory)``, e.g.
    :mod:`drake_inspect.viz.trade_figures`').

    Args:
        scenario: every other field of the runs.
        weights: distinct (R per kN^2, S per km^2) pairs (:func:`weight_grid`).
        output_dir: trade.csv, its settings, the derived files.
        name: what the scenario is called in the summary and propellant.md (its file name).
        command: the command that ran the study, quoted in propellant.md.
        workers, dask_scheduler, resume, on_progress: as :func:`~drake_inspect.studies.sweep.run_sweep`.
    """
    scenario.validate()
    weights = [tuple(float(w) for w in pair) for pair in weights]
    for pair in weights:
        weighted_scenario(scenario, pair).validate()
    output_dir = Path(output_dir)
    sweep = Sweep(
        name="trade study",
        setup=copy.copy,
        setup_args=(scenario,),
        evaluate=run_weights,
        table=TRADE_TABLE,
        settings=json.dumps({"scenario": _without_weights(scenario)}, sort_keys=True),
        derived=DERIVED_FILES,
    )
    start = time.perf_counter()
    with lock_output_dir(output_dir):
        rows = run_sweep(
            sweep,
            weights,
            output_dir / "trade.csv",
            workers=workers,
            dask_scheduler=dask_scheduler,
            resume=resume,
            on_progress=on_progress,
        )
        where = f"Dask at {dask_scheduler}" if dask_scheduler else f"{workers or 'all'} local worker(s)"
        summary = trade_summary(rows, scenario, name, time.perf_counter() - start, where)
        summary["command"] = command
        with staged_outputs(output_dir, DERIVED_FILES) as staging:
            write_json(staging / "summary.json", summary)
            (staging / "propellant.md").write_text(propellant_markdown(rows, summary))
            drawn = figures(rows, summary, staging) if figures is not None else []
    paths = [output_dir / name for name in ("trade.csv", "summary.json", "propellant.md")]
    return TradeResult(rows=rows, summary=summary, paths=paths + [output_dir / path.name for path in drawn])


def _without_weights(scenario: Scenario) -> dict:
    # The rows of any (R, S) of one scenario belong together: the settings leave the two weights out.
    settings = dataclasses.asdict(scenario)
    for key in ("control_weight_per_kN2", "covariance_weight_per_km2"):
        settings["mpc"].pop(key)
    return settings


def _row_line(row: TradeRow, shipped: tuple[float, float], front: set) -> str:
    marks = [word for word, holds in (("shipped", row.weights == shipped), ("Pareto", row.weights in front)) if holds]
    outcome = "unsafe (3)" if row.unsafe else "inspection missed (5)" if row.inspection_missed else "done (0)"
    return (
        f"| {row.control_weight_per_kN2:g} | {row.covariance_weight_per_km2:g} | {row.delta_v_per_orbit_m_s:.1f} | "
        f"{row.late_max_point_trace_mean_km2:.3g} | {row.max_final_point_trace_km2:.3g} | "
        f"{row.final_covariance_trace_km2:.3g} | {row.points_never_seen} | "
        f"{row.steps_converged}/{row.steps} | {100 * row.recovery_share:.0f}% | "
        f"{1e3 * row.min_distance_continuous_km:.1f} | {outcome} | {', '.join(marks)} |"
    )


def propellant_markdown(rows: list[TradeRow], summary: dict) -> str:
    """docs/propellant.md: what delta-v buys on the study's scenario, every number from ``rows`` and ``summary``."""
    shipped = tuple(summary["shipped_weights"])
    front = {tuple(pair) for pair in summary["pareto_front"]}
    by_weights = {row.weights: row for row in rows}
    orbits = summary["duration_orbits"]
    lines = [
        "# Propellant: what delta-v buys",
        "",
        "<!-- Generated by sims/trade_study.py from its trade.csv and summary.json (kept beside this file as",
        "     propellant_trade.csv and propellant_summary.json); tests/test_trade_study.py checks it. -->",
        "",
        f"The closed loop of `{summary['scenario_name']}` over {orbits:g} orbit(s) for each pair of weights of eq. 22:",
        "R (`mpc.control_weight_per_kN2`, thrust in kN) and S (`mpc.covariance_weight_per_km2`). Only R / S shapes",
        "the plan (the covariance term and the soft terminal bound's penalty both scale with S). Delta-v is of",
        "|F|_2; the trace is the largest per-point tr P_j, as its mean over the run's second half (the front's",
        "measure: the last step's swings with the phase at which the run stops) and at the last step; the outcome",
        "is the sim's exit code (3 unsafe, 5 inspection missed: points never seen or the final trace over 10",
        "Gamma_f).",
        "",
        f"Command: `{summary['command']}` ({summary['rows']} runs on {summary['workers']}, "
        f"{summary['wall_time_s']:.0f} s wall time; the runs' own wall times sum to "
        f"{summary['run_wall_time_sum_s']:.0f} s).",
        "",
        "| R [1/kN^2] | S [1/km^2] | delta-v [m/s per orbit] | max tr P_j, second half's mean [km^2] | "
        "max final tr P_j [km^2] | final tr P [km^2] | never seen | status 1 | recovery | min distance [m] | "
        "outcome | |",
        "| --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- |",
        *(_row_line(row, shipped, front) for row in rows),
        "",
        "![delta-v per orbit against the largest per-point trace](propellant_pareto.png)",
        "",
    ]
    base = by_weights.get(shipped)
    if base is None:
        lines.append(f"The scenario's own weights (R = {shipped[0]:g}, S = {shipped[1]:g}) are not in this grid.")
        return "\n".join(lines) + "\n"
    lines += [
        "## What the shipped weights buy",
        "",
        f"The shipped weights (R = {shipped[0]:g}, S = {shipped[1]:g}) spend {base.delta_v_per_orbit_m_s:.1f} m/s per "
        f"orbit and hold a largest per-point trace of {base.late_max_point_trace_mean_km2:.3g} km^2 over the second "
        f"half (sigma {_sigma_m(base.late_max_point_trace_mean_km2):.2g} m per axis; "
        f"{base.max_final_point_trace_km2:.3g} km^2 at the last step).",
    ]
    cheaper = sorted(
        (row for row in rows if row.weights in front and row.delta_v_per_orbit_m_s < base.delta_v_per_orbit_m_s),
        key=lambda row: -row.delta_v_per_orbit_m_s,
    )
    for row in cheaper:
        saved = 1 - row.delta_v_per_orbit_m_s / base.delta_v_per_orbit_m_s
        lines.append(
            f"* R = {row.control_weight_per_kN2:g}: {row.delta_v_per_orbit_m_s:.1f} m/s per orbit ({100 * saved:.0f}% "
            f"less) for {row.late_max_point_trace_mean_km2:.3g} km^2 "
            f"({row.late_max_point_trace_mean_km2 / base.late_max_point_trace_mean_km2:.3g} times the shipped trace; "
            f"sigma {_sigma_m(row.late_max_point_trace_mean_km2):.2g} m){_outcome_note(row)}."
        )
    done = [row for row in cheaper if not row.inspection_missed]
    if done:
        cheapest = min(done, key=lambda row: row.delta_v_per_orbit_m_s)
        lines += [
            "",
            f"So the cheapest run here that completes the inspection (exit 0) is R = "
            f"{cheapest.control_weight_per_kN2:g}, at {cheapest.delta_v_per_orbit_m_s:.1f} m/s per orbit: the shipped "
            f"weights' further {base.delta_v_per_orbit_m_s - cheapest.delta_v_per_orbit_m_s:.1f} m/s per orbit buy a "
            f"largest per-point trace over the second half "
            f"{cheapest.late_max_point_trace_mean_km2 / base.late_max_point_trace_mean_km2:.3g} times smaller "
            f"(sigma {_sigma_m(base.late_max_point_trace_mean_km2):.2g} m against "
            f"{_sigma_m(cheapest.late_max_point_trace_mean_km2):.2g} m per axis).",
        ]
    beaten = [row for row in rows if not row.unsafe and row.weights not in front]
    if beaten:
        names = ", ".join(f"R = {row.control_weight_per_kN2:g}" for row in beaten)
        lines += [
            "",
            f"Off the front: {names}, each beaten on both counts by another weight. The closed loop is not "
            "monotonic in R: read neighbouring weights as a band, not a ranking.",
        ]
    return "\n".join(lines) + "\n"


def _sigma_m(trace_km2: float) -> float:
    """1-sigma per axis of an isotropic block of this trace, m."""
    return 1e3 * math.sqrt(trace_km2 / 3.0)


def _outcome_note(row: TradeRow) -> str:
    if row.unsafe:
        return ", unsafe"
    if row.inspection_missed:
        never = f"; {row.points_never_seen} points never seen" if row.points_never_seen else ""
        return f", inspection missed (exit 5{never})"
    return ""
