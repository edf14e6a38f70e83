"""docs/stability.md's evidence: recursive feasibility over the mesh, practical stability, average performance.

    python sims/stability_evidence.py --study recursive|practical|average|render [--scenario FILE]
        [--terminal-set paper|nmt] [--orbits K] [--horizons N ...]
        [--horizon-orbits N K ...] [--b-range MIN MAX] [--b-points K] [--phi-range MIN MAX] [--phi-points K]
        [--workers W | --dask-scheduler ADDRESS] [--work-dir DIR] [--resume] [--docs-dir DIR]

Each study runs its function of drake_inspect.studies (recursive_feasibility through the feasibility
mesh's --closed-loop-orbits, practical_stability's practical_stability and average_performance), puts
its numbers under its key of DOCS/stability_evidence.json (with the command that made them), draws
its figure into DOCS (stability_recursive_feasibility.png, stability_practical.png,
stability_average.png) and renders its section of DOCS/stability.md from the JSON
(drake_inspect.studies.stability_report).  The mesh's CSVs go into the work directory.  ``--study render``
runs nothing: it renders the three sections from the JSON as it is (after a merge of the doc's text).
"""

from __future__ import annotations

import dataclasses
import json
import shlex
import sys
from pathlib import Path

import feasibility_mesh

from drake_inspect.cli.runner import OneLineErrorParser, run_main
from drake_inspect.files import write_json
from drake_inspect.scenario import load_scenario
from drake_inspect.studies.feasibility_mesh import PAPER_GRID
from drake_inspect.studies.practical_stability import average_performance, practical_stability
from drake_inspect.studies.stability_report import update_doc
from drake_inspect.viz.stability_figures import (
    average_performance_figure,
    practical_stability_figure,
    recursive_feasibility_figure,
)

DEFAULT_SCENARIO = Path(__file__).parent / "scenarios" / "paper.yaml"
DOCS = Path(__file__).resolve().parents[1] / "docs"
EVIDENCE_JSON = "stability_evidence.json"
#: Each study's key in the JSON (drake_inspect.studies.stability_report.SECTIONS).
STUDY_KEYS = {
    "recursive": "recursive_feasibility",
    "practical": "practical_stability",
    "average": "average_performance",
}


#: Where and how a study runs, not what it computes: left out of the command the JSON records.
EXECUTION_OPTIONS = {"--workers": 1, "--dask-scheduler": 1, "--work-dir": 1, "--docs-dir": 1, "--resume": 0}


def recorded_arguments(argv: list[str]) -> list[str]:
    """``argv`` without :data:`EXECUTION_OPTIONS` (each with its value): the command that gives the same numbers."""
    kept, skip = [], 0
    for argument in argv:
        if skip:
            skip -= 1
        elif argument.split("=")[0] in EXECUTION_OPTIONS:
            skip = 0 if "=" in argument else EXECUTION_OPTIONS[argument]
        else:
            kept.append(argument)
    return kept


def grid_note(grid: dict) -> str:
    """The doc's words for the mesh grid a recursive-feasibility study flew: the paper's or which other."""
    if grid == PAPER_GRID:
        return "the paper's 40 x 37 grid"
    b, phi = grid["b_range"], grid["phi_range"]
    return (
        f"not the paper's 40 x 37 grid, which the code runs by default: b in [{b[0]:g}, {b[1]:g}] km at "
        f"{grid['b_points']} points and phi in [{phi[0]:g}, {phi[1]:g}] deg at {grid['phi_points']}"
    )


def run_study(args) -> dict:
    """The study's JSON entry: its numbers, the settings and the command."""
    scenario = load_scenario(args.scenario)
    mpc = dataclasses.replace(scenario.mpc, terminal_set=args.terminal_set)
    scenario = dataclasses.replace(scenario, mpc=mpc)
    scenario.validate()
    command = "python sims/stability_evidence.py " + shlex.join(recorded_arguments(args.argv))
    # The regime's radius: the planning r_min (r_min + keep_out_margin_km), the least range any plan may fly.
    radius = scenario.mpc.planning().min_distance_km
    entry = {"command": command, "scenario": args.scenario.name, "terminal_set": args.terminal_set}
    if args.study == "recursive":
        grid = {"b_range": tuple(args.b_range), "b_points": args.b_points}
        grid |= {"phi_range": tuple(args.phi_range), "phi_points": args.phi_points}
        result = feasibility_mesh.simulate(
            scenario,
            b_range_km=grid["b_range"],
            b_points=args.b_points,
            phi_range_deg=grid["phi_range"],
            phi_points=args.phi_points,
            workers=args.workers,
            dask_scheduler=args.dask_scheduler,
            output_dir=args.work_dir,
            resume=args.resume,
            plots=False,
            progress=True,
            closed_loop_orbits=args.orbits,
        )
        feasibility_mesh.print_closed_loop_summary(result.closed_loop_summary)
        recursive_feasibility_figure(
            result.rows, result.closed_loop_rows, args.docs_dir / "stability_recursive_feasibility.png"
        )
        note = grid_note(grid)
        entry.update(orbits=args.orbits, grid=grid, grid_note=note, summary=result.closed_loop_summary)
    elif args.study == "practical":
        shorter = {int(N): float(K) for N, K in zip(args.horizon_orbits[::2], args.horizon_orbits[1::2])}
        result = practical_stability(scenario, tuple(args.horizons), args.orbits, radius, shorter)
        practical_stability_figure(result, args.docs_dir / "stability_practical.png")
        entry.update(result=result)
    else:
        result = average_performance(scenario, args.orbits, radius)
        average_performance_figure(result, args.docs_dir / "stability_average.png")
        entry.update(result=result)
    return entry


def main(argv: list[str] | None = None) -> int:
    # No abbreviated options: the command the JSON records is argv with the execution options left out.
    parser = OneLineErrorParser(description=__doc__.split("\n")[0], allow_abbrev=False)
    parser.add_argument("--study", choices=("recursive", "practical", "average", "render"), required=True)
    parser.add_argument("--scenario", type=Path, default=DEFAULT_SCENARIO, help="scenario YAML (default: paper.yaml)")
    parser.add_argument("--terminal-set", choices=("paper", "nmt"), default="nmt", help="mpc.terminal_set")
    parser.add_argument(
        "--orbits", type=float, default=None, help="orbits flown (3 recursive, 3 practical, 10 average)"
    )
    parser.add_argument("--horizons", type=int, nargs="+", default=[4, 8, 16, 32], help="N of the practical study")
    parser.add_argument(
        "--horizon-orbits", type=float, nargs="+", default=[], metavar="N K",
        help="pairs N K: fly N's practical run K orbits instead of --orbits (a long horizon's slow solves)",
    )  # fmt: skip
    parser.add_argument("--b-range", type=float, nargs=2, default=PAPER_GRID["b_range"], metavar=("MIN", "MAX"))
    parser.add_argument("--b-points", type=int, default=PAPER_GRID["b_points"], metavar="K")
    parser.add_argument("--phi-range", type=float, nargs=2, default=PAPER_GRID["phi_range"], metavar=("MIN", "MAX"))
    parser.add_argument("--phi-points", type=int, default=PAPER_GRID["phi_points"], metavar="K")
    parser.add_argument("--workers", type=int, default=None, metavar="W", help="local processes (all cores)")
    parser.add_argument("--dask-scheduler", default=None, metavar="ADDRESS")
    parser.add_argument("--work-dir", type=Path, default=Path("output/stability_evidence"), metavar="DIR")
    parser.add_argument("--resume", action="store_true", help="keep the work directory's finished rows")
    parser.add_argument("--docs-dir", type=Path, default=DOCS, metavar="DIR")
    return run_main(parser, argv, lambda args: _run(args, argv), _interrupted)


def _run(args, argv: list[str] | None) -> int:
    args.argv = list(sys.argv[1:] if argv is None else argv)
    if args.orbits is None:
        args.orbits = 10.0 if args.study == "average" else 3.0
    path = args.docs_dir / EVIDENCE_JSON
    if args.study != "render":
        entry = run_study(args)
        evidence = json.loads(path.read_text()) if path.exists() else {}
        evidence[STUDY_KEYS[args.study]] = entry
        write_json(path, evidence)
    doc = args.docs_dir / "stability.md"
    if doc.exists():
        update_doc(doc, json.loads(path.read_text()))
    print(f"{path} and {doc.name} updated")
    return 0


def _interrupted(args) -> str:
    return "interrupted; the evidence JSON and the doc are as they were"


if __name__ == "__main__":
    sys.exit(main())
