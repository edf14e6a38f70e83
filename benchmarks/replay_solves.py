"""Replays a closed loop's solves, each from what the controller had at t_i, under the same or another program.

    python benchmarks/replay_solves.py --scenario FILE [--program FILE] [--option NAME=VALUE ...]
        [--steps I,J,...] [--output-dir DIR]

Runs the closed loop of --scenario, then solves each step again (drake_inspect.studies.benchmark.replay):
from the state the controller saw, P(t_i) and the plan followed at t_(i-1) shifted by one step.  With the
same program the iteration counts are the loop's, which the printout checks; --program replays the same
solves with another scenario's program (other mpc fields, the same horizon), and --option sets one of
the solver's own options (SNOPT's "Major print level", "Verify level", ...; a number where it parses as
one), to measure what a change does to the same solves.  Writes replay.json into the output directory.
Exit codes: 0 done, 2 bad input, 130 / 143 interrupted.
"""

from __future__ import annotations

import argparse
import json
import logging
import sys
from pathlib import Path

from drake_inspect.cli.progress import CountProgress
from drake_inspect.cli.runner import OneLineErrorParser, run_main
from drake_inspect.files import replace_text
from drake_inspect.mpc.program import InspectionMpcProgram
from drake_inspect.scenario import load_scenario
from drake_inspect.sim.closed_loop import run_closed_loop
from drake_inspect.studies.benchmark.replay import replay_solves
from drake_inspect.studies.scenario_results import provenance


def solver_option(text: str) -> tuple[str, float | int | str]:
    """NAME=VALUE, the value an int, else a float, else the string."""
    name, separator, value = text.partition("=")
    if not separator or not name.strip() or not value.strip():
        raise argparse.ArgumentTypeError(f"an option is NAME=VALUE, got {text!r}")
    for kind in (int, float):
        try:
            return name.strip(), kind(value)
        except ValueError:
            pass
    return name.strip(), value.strip()


def step_list(text: str) -> list[int]:
    try:
        return [int(step) for step in text.split(",")]
    except ValueError:
        raise argparse.ArgumentTypeError(f"steps are integers separated by commas, got {text!r}") from None


def run(args: argparse.Namespace) -> int:
    scenario = load_scenario(args.scenario)
    program_scenario = load_scenario(args.program) if args.program else scenario
    logging.getLogger("drake").setLevel(logging.ERROR)
    program = InspectionMpcProgram.from_scenario(program_scenario)
    for name, value in args.option:
        program.set_solver_option(name, value)
    with CountProgress("closed loop") as bar:
        loop = run_closed_loop(scenario, lambda time_s: bar(scenario.steps_simulated(time_s), scenario.num_steps))
    with CountProgress("replay") as bar:
        replayed = replay_solves(loop, program, args.steps, bar)
    summary = replayed.summary()
    record = {
        "provenance": provenance(),
        "scenario": str(args.scenario),
        "program": str(args.program or args.scenario),
        "options": dict(args.option),
        "summary": summary,
        "per_step": {
            "steps": replayed.steps,
            "iterations": replayed.iterations,
            "recorded_iterations": replayed.recorded_iterations,
            "converged": replayed.converged,
        },
    }
    args.output_dir.mkdir(parents=True, exist_ok=True)
    path = args.output_dir / "replay.json"
    replace_text(path, json.dumps(record, indent=1) + "\n")
    print(
        f"replayed {summary['steps']} steps: median iterations {summary['median_iterations']:g} (the loop's "
        f"{summary['recorded_median_iterations']:g}), mean {summary['mean_iterations']:.1f}, converged "
        f"{summary['converged']}, median solve {summary['solve_time_median_ms']:.0f} ms; "
        f"{summary['same_iterations_as_recorded']} of {summary['steps']} with the loop's iteration count"
    )
    print(f"wrote {path}")
    return 0


def main(argv: list[str] | None = None) -> int:
    parser = OneLineErrorParser(description=__doc__.split("\n")[0])
    parser.add_argument("--scenario", type=Path, required=True, metavar="FILE", help="the closed loop to replay")
    parser.add_argument("--program", type=Path, metavar="FILE", help="the scenario whose program replays it")
    parser.add_argument(
        "--option", type=solver_option, action="append", default=[], metavar="NAME=VALUE", help="a solver option"
    )
    parser.add_argument("--steps", type=step_list, metavar="I,J,...", help="the steps to replay (default: 1..M-1)")
    parser.add_argument("--output-dir", type=Path, default=Path("output/benchmarks"), metavar="DIR")
    return run_main(parser, argv, run)


if __name__ == "__main__":
    sys.exit(main())
