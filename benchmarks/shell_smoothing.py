"""Times the terminal set's shell rows against their smoothing sigma: convergence and solve time per value.

    python benchmarks/shell_smoothing.py [--scenario FILE ...] [--sigmas S ...] [--orbits K] [--output-dir DIR]

Each scenario runs with ``mpc.terminal_set: nmt`` once per sigma, with SNOPT, the shell rows smoothed by
that sigma (drake_inspect.mpc.terminal_set.SHELL_SMOOTHING, set for the run and restored after it): the
share of the steps at status 1, the solve time's median, p90 and max, the median major iterations, and
the closest continuous approach.  docs/stability.md ("The shell rows' smoothing") quotes its table.
Writes shell_smoothing.json into the output directory, with the commit, the machine and its load average.
Exit codes: 0 done, 2 bad input, 130 / 143 interrupted.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import logging
import os
import sys
from pathlib import Path

import drake_inspect.mpc.terminal_set as terminal_set
from drake_inspect.cli.progress import CountProgress
from drake_inspect.cli.runner import OneLineErrorParser, run_main
from drake_inspect.files import replace_text
from drake_inspect.scenario import Scenario, load_scenario
from drake_inspect.sim.closed_loop import run_closed_loop
from drake_inspect.studies.benchmark.programs import with_mpc
from drake_inspect.studies.benchmark.records import ClosedLoopTiming
from drake_inspect.studies.scenario_results import provenance
from drake_inspect.validation import require_positive

SCENARIOS = Path(__file__).resolve().parents[1] / "sims" / "scenarios"
DEFAULT_SCENARIOS = (SCENARIOS / "paper.yaml", SCENARIOS / "safe.yaml")
DEFAULT_SIGMAS = (1e-3, 5e-3, 1e-2, 2e-2)


def time_smoothing(scenario: Scenario, sigma: float) -> ClosedLoopTiming:
    """The closed loop of ``scenario`` with terminal_set nmt and SNOPT, its shell rows smoothed by ``sigma``."""
    require_positive("sigma", sigma)
    scenario = dataclasses.replace(scenario, mpc=dataclasses.replace(scenario.mpc, terminal_set="nmt"))
    shipped = terminal_set.SHELL_SMOOTHING
    terminal_set.SHELL_SMOOTHING = sigma
    try:
        return ClosedLoopTiming.of(run_closed_loop(with_mpc(scenario, "snopt")))
    finally:
        terminal_set.SHELL_SMOOTHING = shipped


def table_lines(rows: list[dict]) -> list[str]:
    """The markdown table of the rows :func:`run` returns."""
    lines = [
        "| scenario | sigma | status 1 | median solve [ms] | p90 [ms] | max [ms] | median iterations "
        "| continuous min [m] |",
        "| --- | --- | --- | --- | --- | --- | --- | --- |",
    ]
    for row in rows:
        timing = row["timing"]
        solve = timing["solve"]
        lines.append(
            f"| {row['scenario']} | {row['sigma']:g} | {100 * timing['converged_share']:.1f}% | "
            f"{solve['median_ms']:.0f} | {solve['p90_ms']:.0f} | {solve['max_ms']:.0f} | "
            f"{solve['median_iterations']:.0f} | {1e3 * timing['min_distance_continuous_km']:.2f} |"
        )
    return lines


def run(args: argparse.Namespace) -> int:
    for sigma in args.sigmas:
        require_positive("--sigmas", sigma)
    require_positive("--orbits", args.orbits)
    scenarios = [(path, load_scenario(path)) for path in args.scenario]
    logging.getLogger("drake").setLevel(logging.ERROR)
    rows = []
    with CountProgress("runs") as progress:
        total = len(scenarios) * len(args.sigmas)
        progress(0, total)
        for path, scenario in scenarios:
            scenario = scenario.with_overrides(duration_s=args.orbits * scenario.plant.orbital_period_s)
            for sigma in args.sigmas:
                timing = time_smoothing(scenario, sigma)
                rows.append({"scenario": path.name, "sigma": sigma, "timing": dataclasses.asdict(timing)})
                progress(len(rows), total)
    args.output_dir.mkdir(parents=True, exist_ok=True)
    record = {
        "provenance": provenance() | {"load_average": list(os.getloadavg())},
        "scenarios": [path.name for path, _ in scenarios],
        "orbits": args.orbits,
        "shipped_sigma": terminal_set.SHELL_SMOOTHING,
        "rows": rows,
    }
    path = args.output_dir / "shell_smoothing.json"
    replace_text(path, json.dumps(record, indent=1) + "\n")
    print("\n".join(table_lines(rows)))
    print(f"wrote {path}")
    return 0


def main(argv: list[str] | None = None) -> int:
    parser = OneLineErrorParser(description=__doc__.split("\n")[0])
    parser.add_argument("--scenario", type=Path, nargs="+", default=list(DEFAULT_SCENARIOS), metavar="FILE")
    parser.add_argument("--sigmas", type=float, nargs="+", default=list(DEFAULT_SIGMAS), metavar="S")
    parser.add_argument("--orbits", type=float, default=3.0, metavar="K", help="simulated orbits per run")
    parser.add_argument("--output-dir", type=Path, default=Path("output/benchmarks"), metavar="DIR")
    return run_main(parser, argv, run)


if __name__ == "__main__":
    sys.exit(main())
