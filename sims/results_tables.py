"""Runs the shipped scenarios and writes the README's and the docs' results tables from those runs.

    python sims/results_tables.py [--run [NAME ...]] [--results FILE] [--check]

Every results table in README.md and docs/*.md sits between ``<!-- results:scenarios NAME ... -->`` and
``<!-- /results:scenarios -->`` markers.  With --run, the named scenarios (all the tables name, if none
is given) are run from sims/scenarios/NAME.yaml, one after another, and their results replace theirs in
the results file (docs/results/scenarios.json); then every table is rendered from that file.  --check
renders nothing: it exits 1 if a table differs from its rendering, or a scenario file from the one run
(its fields, by scenario_digest: a comment edited keeps the results).
Exit codes: 0 done, 1 a table or a scenario is stale (--check), 2 bad input, 130/143 interrupted.
"""

from __future__ import annotations

import sys
from pathlib import Path

from inspection_diagram import outcome, simulate

from drake_inspect.cli.runner import OneLineErrorParser, run_main
from drake_inspect.files import replace_text
from drake_inspect.scenario import load_scenario
from drake_inspect.studies.scenario_results import (
    provenance,
    read_results,
    render_markdown,
    result_of,
    scenario_digest,
    tabled_scenarios,
    write_results,
)

ROOT = Path(__file__).resolve().parents[1]
SCENARIOS = ROOT / "sims" / "scenarios"
DEFAULT_RESULTS = ROOT / "docs" / "results" / "scenarios.json"


def documents() -> list[Path]:
    """README.md and every docs/*.md: where results tables may sit."""
    return [ROOT / "README.md", *sorted((ROOT / "docs").glob("*.md"))]


def stale(results_path: Path) -> list[str]:
    """What is out of date: tables that differ from their rendering, scenario files that changed since their run."""
    meta, results = read_results(results_path)
    problems = []
    for path in documents():
        text = path.read_text()
        if render_markdown(text, results, meta) != text:
            problems.append(f"{path.relative_to(ROOT)}: a results table differs from {results_path.name}")
    for name, result in sorted(results.items()):
        scenario = SCENARIOS / f"{name}.yaml"
        if not scenario.is_file():
            problems.append(f"{name}: its scenario file is gone")
        elif scenario_digest(load_scenario(scenario)) != result.scenario_sha256:
            problems.append(f"{name}: sims/scenarios/{name}.yaml changed since its run")
    return problems


def check_partial_run(meta: dict, results: dict, names: list[str], commit: str) -> None:
    """Raises ValueError where running ``names`` alone would label the other stored runs with ``commit``.

    The tables carry one commit (the results file's meta), so a run of some scenarios at another commit
    than the stored ones' would claim the rest were run there too.
    """
    others = sorted(set(results) - set(names))
    if others and meta.get("commit") != commit:
        raise ValueError(
            f"--run {' '.join(names)}: the other stored runs ({', '.join(others)}) are from {meta.get('commit')}, "
            f"this tree is {commit}, and the tables carry one commit: run them all (--run with no names)"
        )


def main(argv: list[str] | None = None) -> int:
    parser = OneLineErrorParser(description=__doc__.split("\n")[0])
    parser.add_argument("--run", nargs="*", metavar="NAME", help="run these scenarios (none: every tabled one)")
    parser.add_argument("--results", type=Path, default=DEFAULT_RESULTS, metavar="FILE")
    parser.add_argument("--check", action="store_true", help="only check that every table and scenario is current")
    return run_main(parser, argv, _run)


def _run(args) -> int:
    if args.check:
        problems = stale(args.results)
        for problem in problems:
            print(problem, file=sys.stderr)
        return 1 if problems else 0
    # A full run replaces every stored result, so it does not read them (they may be of an older version).
    full_run = args.run == []
    meta, results = read_results(args.results) if args.results.is_file() and not full_run else ({}, {})
    if args.run is not None:
        names = args.run or sorted({name for path in documents() for name in tabled_scenarios(path.read_text())})
        for name in names:
            if not (SCENARIOS / f"{name}.yaml").is_file():
                raise ValueError(f"no scenario sims/scenarios/{name}.yaml")
        check_partial_run(meta, results, names, provenance()["commit"])
        for name in names:
            print(f"{name}:", file=sys.stderr)
            run = simulate(load_scenario(SCENARIOS / f"{name}.yaml"), progress=True)
            results[name] = result_of(run, name, outcome(run))
        meta = provenance()
        args.results.parent.mkdir(parents=True, exist_ok=True)
        write_results(args.results, results, meta)
    if not results:
        raise ValueError(f"{args.results} holds no results: run with --run first")
    for path in documents():
        text = path.read_text()
        rendered = render_markdown(text, results, meta)
        if rendered != text:
            replace_text(path, rendered)
            print(f"tables rendered in {path.relative_to(ROOT)}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
