"""Evidence of the terminal set's invariance: states sampled in it coast for orbits and never leave the shell.

    python sims/stability.py [--scenario FILE] [--states S] [--orbits K] [--seed N] [--output-dir DIR]
                             [--no-plots]
    python sims/stability.py --compare NAME RUN_DIR BASELINE_DIR [--compare ...] --output-dir DIR

Samples S states meeting the rows of ``mpc.terminal_set: nmt`` for the scenario's bounds (two thirds on
the set's boundaries), coasts each K orbits by the ZOH propagator (dense, every dt / 60) and counts the
states that leave [r_min + delta_r, r_max] (drake_inspect.studies.invariance).  Writes invariance.json
and invariance.png to the output directory; the docs' copies are docs/stability_invariance.json and
docs/stability_invariance.png from the default run (``--output-dir docs`` renames nothing: copy them).
With --compare it runs nothing: it reads the summary.json of closed-loop runs (sims/inspection_diagram.py
--output-dir RUN_DIR) and of their baselines and writes scenarios.json, the issue's targets per scenario
(docs/stability_scenarios.json is its copy; docs/stability.md quotes its table, :func:`scenario_table`).
Exit codes: 0 done (also with violations, which the JSON and the printout report), 2 bad input,
130/143 interrupted.
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

from drake_inspect.cli.runner import OneLineErrorParser, run_main
from drake_inspect.files import write_json
from drake_inspect.scenario import load_scenario
from drake_inspect.studies.invariance import InvarianceResult, invariance_study
from drake_inspect.validation import require_positive, require_positive_int

DEFAULT_SCENARIO = Path(__file__).resolve().parent / "scenarios" / "safe.yaml"
JSON_NAME = "invariance.json"
FIGURE_NAME = "invariance.png"


def simulate(
    scenario, states: int = 1000, orbits: float = 10.0, seed: int = 0, output_dir: Path | None = None, plots=True
) -> tuple[InvarianceResult, dict]:
    """Runs the study; with ``output_dir``, writes its JSON (and figure, with ``plots``) there."""
    require_positive_int("--states", states)
    require_positive("--orbits", orbits)
    result = invariance_study(scenario, states, orbits, seed)
    summary = {"seed": seed, **result.summary()}
    if output_dir is not None:
        output_dir = Path(output_dir)
        output_dir.mkdir(parents=True, exist_ok=True)
        write_json(output_dir / JSON_NAME, summary)
        if plots:
            from drake_inspect.viz.invariance_figures import write_invariance_figure

            write_invariance_figure(result, output_dir / FIGURE_NAME)
    return result, summary


def invariance_sentence(summary: dict) -> str:
    """The docs' sentence of the study's numbers (docs/stability.md quotes it; a test compares)."""
    return (
        f"{summary['states']} states sampled in the set (seed {summary['seed']}, {summary['candidates_drawn']} "
        f"candidates drawn) coasted {summary['orbits']:g} orbits each with {summary['violations']} violations: the "
        f"least distance was {summary['least_distance_km'] * 1e3:.4f} m against r_min + delta_r = "
        f"{summary['inner_km'] * 1e3:.4f} m, the largest {summary['largest_distance_km'] * 1e3:.2f} m against "
        f"the outer radius {summary['outer_km'] * 1e3:.2f} m."
    )


SCENARIOS_JSON = "scenarios.json"


def run_numbers(run_dir: Path) -> dict:
    """The targets' numbers of one closed-loop run, from its summary.json."""
    summary = json.loads((Path(run_dir) / "summary.json").read_text())
    counts = summary["solver_status_counts"]
    return {
        "steps": summary["steps"],
        "terminal_set": summary["scenario"]["mpc"].get("terminal_set", "paper"),
        "horizon_steps": summary["scenario"]["mpc"]["horizon_steps"],
        "min_distance_km": summary["scenario"]["mpc"]["min_distance_km"],
        "status_1_share": counts.get("CONVERGED", 0) / summary["steps"],
        "certified_share": summary["certified_share"],
        "plan_sources": summary["plan_source_counts"],
        "samples_inside_r_min": summary["samples_inside_r_min"],
        "min_distance_continuous_km": summary["min_distance_continuous_km"],
        "max_final_point_trace_km2": summary["max_final_point_trace_km2"],
        "late_max_point_trace_mean_km2": summary["late_max_point_trace_mean_km2"],
        "solve_time_median_s": summary["solve_time_median_s"],
        "iterations_median": summary["iterations_median"],
        "total_delta_v_m_s": summary["total_delta_v_m_s"],
    }


#: Issue 16's targets for a scenario with the set, and one of ours, against its baseline run in the same sitting:
#: (name, holds).
ISSUE_TARGETS = (
    ("certified", lambda run, base: run["certified_share"] == 1.0),
    ("status 1", lambda run, base: run["status_1_share"] >= 0.98),
    ("inside r_min", lambda run, base: run["samples_inside_r_min"] == 0),
    ("continuous min", lambda run, base: run["min_distance_continuous_km"] >= run["min_distance_km"] - 1e-3),
    ("final trace", lambda run, base: run["max_final_point_trace_km2"] <= 1.2 * base["max_final_point_trace_km2"]),
    # Not the issue's: the final instant's trace swings with the phase at which a run stops, so the same bound on
    # the second half's mean, lest a lucky last step hide a regime that holds more.
    (
        "second-half trace",
        lambda run, base: run["late_max_point_trace_mean_km2"] <= 1.2 * base["late_max_point_trace_mean_km2"],
    ),
    ("solve time", lambda run, base: run["solve_time_median_s"] <= base["solve_time_median_s"]),
)


def missed_targets(pair: dict) -> list[str]:
    """The names of the :data:`ISSUE_TARGETS` a {"run", "baseline"} pair of :func:`compare_runs` misses."""
    return [name for name, holds in ISSUE_TARGETS if not holds(pair["run"], pair["baseline"])]


def compare_runs(comparisons: list[tuple[str, Path, Path]]) -> dict:
    """{name: {"run": run_numbers, "baseline": run_numbers}} for (name, run dir, baseline dir)."""
    return {name: {"run": run_numbers(run), "baseline": run_numbers(base)} for name, run, base in comparisons}


def scenario_table(scenarios: dict) -> str:
    """The docs' markdown table of :func:`compare_runs` (docs/stability.md quotes it; a test compares)."""
    lines = [
        "| scenario | N (baseline) | certified | status 1 | plans followed | inside r_min | continuous min [m] | "
        "final max tr P_j [km^2] (x baseline) | second half's mean max tr P_j [km^2] (x baseline) | "
        "median solve [ms] (baseline) | median iterations (baseline) | delta-v [m/s] (baseline) | targets missed |",
        "| --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- |",
    ]
    for name, pair in scenarios.items():
        run, base = pair["run"], pair["baseline"]
        sources = ", ".join(f"{key.lower()} {value}" for key, value in sorted(run["plan_sources"].items()) if value)
        ratio = run["max_final_point_trace_km2"] / base["max_final_point_trace_km2"]
        late = run["late_max_point_trace_mean_km2"]
        late_ratio = late / base["late_max_point_trace_mean_km2"]
        lines.append(
            f"| {name} | {run['horizon_steps']} ({base['horizon_steps']}) | {run['certified_share']:.1%} | "
            f"{run['status_1_share']:.1%} | {sources} | {run['samples_inside_r_min']} | "
            f"{run['min_distance_continuous_km'] * 1e3:.2f} | {run['max_final_point_trace_km2']:.3g} ({ratio:.2f}) | "
            f"{late:.3g} ({late_ratio:.2f}) | "
            f"{run['solve_time_median_s'] * 1e3:.0f} ({base['solve_time_median_s'] * 1e3:.0f}) | "
            f"{_count(run['iterations_median'])} ({_count(base['iterations_median'])}) | "
            f"{run['total_delta_v_m_s']:.1f} ({base['total_delta_v_m_s']:.1f}) | "
            f"{', '.join(missed_targets(pair)) or 'none'} |"
        )
    return "\n".join(lines)


def _count(value: float | None) -> str:
    return "n/a" if value is None else f"{value:g}"


def main(argv: list[str] | None = None) -> int:
    parser = OneLineErrorParser(description=__doc__.split("\n")[0])
    parser.add_argument("--scenario", type=Path, default=DEFAULT_SCENARIO, help="scenario YAML (default: safe.yaml)")
    parser.add_argument("--states", type=int, default=1000, help="states sampled in the set")
    parser.add_argument("--orbits", type=float, default=10.0, help="orbits each state coasts")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--output-dir", type=Path, default=Path("output/stability"))
    parser.add_argument("--no-plots", action="store_true", help="skip the figure")
    parser.add_argument(
        "--compare",
        nargs=3,
        action="append",
        metavar=("NAME", "RUN_DIR", "BASELINE_DIR"),
        help="tabulate a closed-loop run against its baseline instead (repeatable)",
    )
    return run_main(parser, argv, _run)


def _run(args) -> int:
    if args.compare:
        scenarios = compare_runs([(name, Path(run), Path(base)) for name, run, base in args.compare])
        args.output_dir.mkdir(parents=True, exist_ok=True)
        write_json(args.output_dir / SCENARIOS_JSON, scenarios)
        print(scenario_table(scenarios))
        return 0
    _, summary = simulate(
        load_scenario(args.scenario), args.states, args.orbits, args.seed, args.output_dir, not args.no_plots
    )
    for key, value in summary.items():
        print(f"{key:<28}{value}")
    print(invariance_sentence(summary))
    print(f"outputs in {args.output_dir}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
