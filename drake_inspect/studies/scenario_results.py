"""The shipped scenarios' results as data, and the docs' tables rendered from that data.

Numbers in the README and the docs are never typed by hand: a run of each scenario is reduced to a
:class:`ScenarioResult`, the results are kept in one JSON file with the commit, the machine and a hash
of each scenario file, and every results table in the docs sits between markers

    <!-- results:scenarios NAME NAME ... -->
    ...the table, rendered...
    <!-- /results:scenarios -->

that :func:`render_markdown` fills from the data.  A test renders them again and compares, and checks
that every scenario file still hashes to what was run, so a table can go stale only loudly.
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import platform
import re
import subprocess
from importlib.metadata import version
from pathlib import Path

import numpy as np

from drake_inspect.files import write_json
from drake_inspect.scenario import Scenario
from drake_inspect.sim.closed_loop import ClosedLoopRun

#: The marker that opens a results table; its words after the kind are the scenarios, in order.
_MARKER = re.compile(
    r"<!-- results:(?P<kind>[a-z_]+)(?P<names>(?: [A-Za-z0-9_.-]+)*) -->\n"
    r"(?P<body>.*?)<!-- /results:(?P=kind) -->",
    re.S,
)


@dataclasses.dataclass
class ScenarioResult:
    """What one run of a scenario file did (units in the names)."""

    name: str  # the scenario file's stem
    scenario_sha256: str  # of the scenario's fields (scenario_digest; comments aside), to tell a stale result
    plant_model: str  # the truth: hcw, two_body or j2
    orbits: float  # t_f / T
    steps: int
    converged_steps: int  # solver status 1
    plans_followed: dict[str, int]  # steps per plan source
    solve_median_ms: float
    solve_p90_ms: float
    solve_max_ms: float
    points: int
    points_never_seen: list[int]
    last_first_sight_s: float | None  # the latest time a point was first measured; None if one never was
    max_final_point_trace_km2: float
    late_max_point_trace_mean_km2: float  # the second half's mean of max_j tr P_j (ClosedLoopRun's)
    final_covariance_trace_km2: float
    min_distance_samples_m: float
    min_distance_continuous_m: float
    delta_v_m_s: float  # of |F|_2, the command
    exit_code: int  # of sims/inspection_diagram.py: 0, 3 unsafe, 5 inspection missed
    certified_share: float | None = None  # of the steps t_1.., those certified (mpc.certificate); None: one step

    @property
    def delta_v_per_orbit_m_s(self) -> float:
        return self.delta_v_m_s / self.orbits


def scenario_digest(scenario: Scenario) -> str:
    """sha256 of a scenario's fields: what a run depends on, so that editing a file's comments keeps its results."""
    return hashlib.sha256(json.dumps(dataclasses.asdict(scenario), sort_keys=True).encode()).hexdigest()


def result_of(run: ClosedLoopRun, name: str, exit_code: int) -> ScenarioResult:
    """The result of ``run`` of the scenario file ``name``."""
    summary = run.summary()
    seen = run.visible.max(axis=0) > 0
    first = [float(run.times_s[np.flatnonzero(run.visible[:, j] > 0)[0]]) for j in np.flatnonzero(seen)]
    times_ms = 1e3 * np.asarray(run.solve_time_s)
    return ScenarioResult(
        name=name,
        scenario_sha256=scenario_digest(run.scenario),
        plant_model=getattr(run.scenario.plant, "model", "hcw"),
        orbits=float(run.scenario.duration_orbits),
        steps=int(summary["steps"]),
        converged_steps=int(summary["solver_status_counts"]["CONVERGED"]),
        plans_followed={word: int(count) for word, count in summary["plan_source_counts"].items() if count},
        solve_median_ms=float(np.median(times_ms)),
        solve_p90_ms=float(np.percentile(times_ms, 90)),
        solve_max_ms=float(times_ms.max()),
        points=int(run.visible.shape[1]),
        points_never_seen=[int(j) for j in summary["points_never_seen"]],
        last_first_sight_s=max(first) if seen.all() else None,
        max_final_point_trace_km2=float(summary["max_final_point_trace_km2"]),
        late_max_point_trace_mean_km2=float(summary["late_max_point_trace_mean_km2"]),
        final_covariance_trace_km2=float(summary["final_covariance_trace_km2"]),
        min_distance_samples_m=1e3 * float(summary["min_distance_at_samples_km"]),
        min_distance_continuous_m=1e3 * float(summary["min_distance_continuous_km"]),
        delta_v_m_s=float(summary["total_delta_v_m_s"]),
        exit_code=int(exit_code),
        certified_share=run.certificate_shares()["certified_share"],
    )


def provenance() -> dict:
    """The commit (with a mark if the tree had changes), the machine and the Drake version of a set of runs."""

    def git(*args) -> str:
        try:
            return subprocess.run(["git", *args], capture_output=True, text=True, check=True).stdout.strip()
        except (OSError, subprocess.CalledProcessError):
            return "unknown"

    dirty = bool(git("status", "--porcelain", "--untracked-files=no"))
    return {
        "commit": git("rev-parse", "--short", "HEAD") + ("+changes" if dirty else ""),
        "machine": f"{platform.processor() or platform.machine()}, {platform.system()}",
        "drake_version": version("drake"),
    }


def write_results(path: Path, results: dict[str, ScenarioResult], meta: dict) -> None:
    write_json(path, {"meta": meta, "runs": {name: dataclasses.asdict(r) for name, r in sorted(results.items())}})


def read_results(path: Path) -> tuple[dict, dict[str, ScenarioResult]]:
    """(meta, results by name) of a results file written by :func:`write_results`."""
    data = json.loads(Path(path).read_text())
    fields = {field.name for field in dataclasses.fields(ScenarioResult)}
    required = {f.name for f in dataclasses.fields(ScenarioResult) if f.default is dataclasses.MISSING}
    for name, row in data["runs"].items():
        missing, unknown = sorted(required - set(row)), sorted(set(row) - fields)
        if missing or unknown:
            raise ValueError(
                f"{path}: the run of {name} has other fields than this version's results (missing {missing}, "
                f"unknown {unknown}): run every tabled scenario again (python sims/results_tables.py --run)"
            )
    return data["meta"], {name: ScenarioResult(**row) for name, row in data["runs"].items()}


def _number(value: float | None, digits: int = 3) -> str:
    return "-" if value is None else f"{value:.{digits}g}"


def scenarios_table(results: dict[str, ScenarioResult], names: list[str], meta: dict) -> str:
    """The markdown table of ``names`` (rows in that order), with the runs' provenance under it."""
    header = (
        "| scenario | truth | orbits | status 1 | plans followed | solve median / p90 / max [ms] | points never seen "
        "| last first sight [s] | max tr P_j final / second half's mean [km^2] | min distance samples / continuous [m] "
        "| delta-v per orbit [m/s] | certified | exit |\n"
        "| --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- |\n"
    )
    rows = []
    for name in names:
        r = results[name]
        never = f"{len(r.points_never_seen)} of {r.points}" if r.points_never_seen else "none"
        plans = ", ".join(f"{word} {count}" for word, count in r.plans_followed.items())
        certified = "-" if r.certified_share is None else f"{100 * r.certified_share:.0f}%"
        rows.append(
            f"| {r.name} | {r.plant_model} | {r.orbits:g} | {r.converged_steps}/{r.steps} | {plans} "
            f"| {r.solve_median_ms:.0f} / {r.solve_p90_ms:.0f} / {r.solve_max_ms:.0f} | {never} "
            f"| {_number(r.last_first_sight_s, 4)} | {r.max_final_point_trace_km2:.2g} / "
            f"{r.late_max_point_trace_mean_km2:.2g} "
            f"| {r.min_distance_samples_m:.1f} / {r.min_distance_continuous_m:.1f} | {r.delta_v_per_orbit_m_s:.1f} "
            f"| {certified} | {r.exit_code} |"
        )
    footer = (
        f"\nGenerated by `python sims/results_tables.py` from runs at {meta['commit']} "
        f"({meta['machine']}, Drake {meta['drake_version']}); solve times are wall times on that machine.\n"
    )
    return header + "\n".join(rows) + "\n" + footer


TABLES = {"scenarios": scenarios_table}


def render_markdown(text: str, results: dict[str, ScenarioResult], meta: dict) -> str:
    """``text`` with every results table between its markers rendered again from ``results``."""

    def fill(match: re.Match) -> str:
        kind, names = match["kind"], match["names"].split()
        if kind not in TABLES:
            raise ValueError(f"unknown results table {kind!r} (known: {sorted(TABLES)})")
        missing = [name for name in names if name not in results]
        if missing:
            raise ValueError(f"results table {kind!r} names scenarios with no result: {missing}")
        return f"<!-- results:{kind}{match['names']} -->\n{TABLES[kind](results, names, meta)}<!-- /results:{kind} -->"

    return _MARKER.sub(fill, text)


def tabled_scenarios(text: str) -> list[str]:
    """Every scenario some results table in ``text`` names."""
    return [name for match in _MARKER.finditer(text) for name in match["names"].split()]
