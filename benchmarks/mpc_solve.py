"""Times the MPC solve: the project's formulation against the literal transcription of eqs. 22-33.

    python benchmarks/mpc_solve.py [--sections paper geometry] [--quick] [--output-dir DIR]
    python benchmarks/mpc_solve.py --scenario FILE [--solver NAME] [--duration SECONDS | --orbits K]
        [--output-dir DIR]

The sections (drake_inspect.studies.benchmark; docs/benchmark.md says what each number means): "paper",
Table 1's scenario, the project's and the literal's closed loops with SNOPT and IPOPT, J* of both on the
same inputs, warm against cold starts, growth with the horizon and the number of points, the safety
features; "geometry", camera.yaml and sunlit.yaml.  --quick runs every part on the fewest steps that still
measure it (the tests' budget).  --scenario FILE times the closed loop of any scenario file instead, with
every registered solver (or --solver's): solve time median / p90 / max, iterations, status counts and the
plans followed.  Writes bench.json into the output directory and prints a table.
Exit codes: 0 done: the benchmark measured what it was asked (a missed target, or a timed run that was
unsafe or missed the inspection, is reported in the table and bench.json; sims/inspection_diagram.py is
the one whose exit code judges a run); 2 bad input (one line on stderr; nothing created on disk);
130 / 143 interrupted.
"""

from __future__ import annotations

import argparse
import logging
import sys
from pathlib import Path

from drake_inspect.cli.progress import CountProgress
from drake_inspect.cli.runner import (
    OneLineErrorParser,
    add_duration_arguments,
    add_solver_argument,
    duration_from_args,
    run_main,
)
from drake_inspect.mpc.solvers import SOLVERS
from drake_inspect.scenario import load_scenario
from drake_inspect.studies.benchmark.bench_json import write_bench_json
from drake_inspect.studies.benchmark.budget import FULL, QUICK, SECTIONS
from drake_inspect.studies.benchmark.report import report_lines
from drake_inspect.studies.benchmark.run import run_benchmark, run_scenario_timing

#: Where the geometry section reads camera.yaml and sunlit.yaml.
SCENARIOS = Path(__file__).resolve().parents[1] / "sims" / "scenarios"


def build_parser() -> argparse.ArgumentParser:
    parser = OneLineErrorParser(description=__doc__.split("\n")[0])
    parser.add_argument("--output-dir", type=Path, default=Path("output/benchmarks"), metavar="DIR")
    what = parser.add_mutually_exclusive_group()
    what.add_argument("--sections", nargs="+", choices=SECTIONS, help="which sections to run (default all)")
    what.add_argument("--scenario", type=Path, metavar="FILE", help="time this scenario's closed loop instead")
    parser.add_argument("--quick", action="store_true", help="the sections on the fewest steps that measure them")
    add_solver_argument(parser)
    add_duration_arguments(parser, "--scenario's simulated time")
    return parser


def run(args: argparse.Namespace) -> int:
    # IPOPT's iteration-limit warning would print hundreds of times (long horizons, literal steps);
    # every limit is counted in the records' status_counts instead.
    logging.getLogger("drake").setLevel(logging.ERROR)
    if args.scenario is None:
        if args.solver is not None or args.duration is not None or args.orbits is not None:
            raise ValueError("--solver, --duration and --orbits apply to --scenario; the sections run their own")
        with CountProgress("benchmark parts") as progress:
            report = run_benchmark(
                QUICK if args.quick else FULL, tuple(args.sections or SECTIONS), SCENARIOS, on_progress=progress
            )
    else:
        if args.quick:
            raise ValueError("--quick applies to the sections; shorten --scenario with --duration or --orbits")
        scenario = load_scenario(args.scenario)
        scenario = scenario.with_overrides(duration_s=duration_from_args(args, scenario.plant.orbital_period_s))
        solvers = SOLVERS if args.solver is None else (args.solver,)
        with CountProgress("closed-loop steps") as progress:
            report = run_scenario_timing(scenario, solvers, str(args.scenario), progress)
    args.output_dir.mkdir(parents=True, exist_ok=True)  # the input was valid: now something goes on disk
    path = write_bench_json(report, args.output_dir)
    print("\n".join(report_lines(report)))
    print(f"wrote {path} ({report.benchmark_wall_s:.0f} s)")
    return 0


def main(argv: list[str] | None = None) -> int:
    return run_main(build_parser(), argv, run)


if __name__ == "__main__":
    sys.exit(main())
