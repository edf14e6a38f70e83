"""Coverage study: the face-point runs of camera.yaml with and without the mechanism, against the corners.

    python sims/coverage_study.py [--output-dir DIR] [--docs-dir DIR] [--case NAME ...]

Runs each case of drake_inspect.studies.coverage.CASES into DIR/<case>/ (trajectory.csv, points.csv,
summary.json; a case already there with the same scenario is read back, not run again), then writes
coverage.json and coverage.md (every number from the runs) into --docs-dir (default docs/).  With
--case only the named cases are run or read and nothing is written but their runs (so that the slow
cases can run in parallel processes); the full study then reads them back.
Exit codes: 0 done, 2 bad input, 130/143 interrupted (finished cases kept).
"""

from __future__ import annotations

import shlex
import sys
from pathlib import Path

from drake_inspect.cli.runner import OneLineErrorParser, run_main
from drake_inspect.studies.coverage import CASES, coverage_study, run_case
from drake_inspect.studies.coverage_report import write_study

ROOT = Path(__file__).resolve().parents[1]
SCENARIOS = ROOT / "sims" / "scenarios"


def _print_row(row: dict) -> None:
    seen = "never" if row["all_seen_s"] is None else f"{row['all_seen_s']:.0f} s"
    print(
        f"{row['name']}: {row['num_points']} points, all seen by {seen}, max final tr P_j "
        f"{row['max_final_point_trace_km2']:.3g} km^2, {row['delta_v_per_orbit_m_s']:.1f} m/s per orbit, "
        f"median solve {1e3 * row['solve_time_median_s']:.0f} ms",
        flush=True,
    )


def main(argv: list[str] | None = None) -> int:
    parser = OneLineErrorParser(description=__doc__.split("\n")[0])
    parser.add_argument("--output-dir", type=Path, default=Path("output/coverage_study"), metavar="DIR")
    parser.add_argument("--docs-dir", type=Path, default=ROOT / "docs", metavar="DIR")
    parser.add_argument("--case", nargs="+", choices=[case.name for case in CASES], metavar="NAME")
    return run_main(parser, argv, _run)


def _run(args) -> int:
    if args.case:
        for case in CASES:
            if case.name in args.case:
                _print_row(run_case(case, SCENARIOS, args.output_dir).__dict__)
        return 0
    command = "python sims/coverage_study.py " + shlex.join(["--output-dir", str(args.output_dir)])
    study = coverage_study(SCENARIOS, args.output_dir, command=command, on_case=_print_row)
    for path in write_study(study, args.docs_dir):
        print(f"wrote {path}", file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main())
