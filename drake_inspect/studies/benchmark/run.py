"""A benchmark run: the sections asked for (or one scenario's closed loop), the machine, and the targets."""

from __future__ import annotations

import os
import platform
import subprocess
import time
from collections.abc import Callable, Sequence
from importlib.metadata import version
from pathlib import Path

from drake_inspect.scenario import Scenario
from drake_inspect.studies.benchmark.budget import QUICK, SECTIONS, Budget
from drake_inspect.studies.benchmark.geometry import geometry_section, geometry_units
from drake_inspect.studies.benchmark.paper import paper_section, paper_units
from drake_inspect.studies.benchmark.records import BenchmarkReport, Machine
from drake_inspect.studies.benchmark.scenario_timing import time_scenario
from drake_inspect.studies.benchmark.targets import judge


def cpu_name() -> str:
    try:
        for line in subprocess.run(["lscpu"], capture_output=True, text=True, check=True).stdout.splitlines():
            if line.startswith("Model name"):
                return line.split(":", 1)[1].strip()
    except (OSError, subprocess.CalledProcessError):
        pass
    return platform.processor() or "unknown"


def _load_average() -> list[float]:
    return [round(x, 2) for x in os.getloadavg()]


def run_benchmark(
    budget: Budget,
    sections: Sequence[str] = SECTIONS,
    scenario_dir: Path | None = None,
    paper_scenario: Scenario | None = None,
    on_progress: Callable[[int, int], None] | None = None,
) -> BenchmarkReport:
    """Every part of ``sections`` within ``budget``, and the targets judged on their records.

    Args:
        budget: how much of each measurement (budget.FULL, budget.QUICK or one's own).
        sections: a non-empty subset of SECTIONS.
        scenario_dir: where the geometry section reads camera.yaml and sunlit.yaml (needed for "geometry").
        paper_scenario: the paper section's scenario (Table 1's if None).
        on_progress: called with (parts done, parts to do), first with (0, total).
    """
    if not sections or not set(sections) <= set(SECTIONS):
        raise ValueError(f"sections must be a non-empty subset of {SECTIONS}, got {list(sections)}")
    if "geometry" in sections and scenario_dir is None:
        raise ValueError("the geometry section needs the scenario directory (camera.yaml, sunlit.yaml)")
    budget.validate()
    total = paper_units(budget) * ("paper" in sections) + geometry_units(budget) * ("geometry" in sections)
    done = 0

    def tick() -> None:
        nonlocal done
        done += 1
        if on_progress is not None:
            on_progress(done, total)

    if on_progress is not None:
        on_progress(0, total)
    load_start, start = _load_average(), time.perf_counter()
    paper = paper_section(paper_scenario or Scenario(), budget, tick) if "paper" in sections else None
    geometry = geometry_section(scenario_dir, budget, tick) if "geometry" in sections else None
    report = BenchmarkReport(
        machine=_machine(load_start),
        budget=budget,
        quick=budget == QUICK,
        sections=[s for s in SECTIONS if s in sections],
        paper=paper,
        geometry=geometry,
        scenario=None,
        targets=[],
        benchmark_wall_s=time.perf_counter() - start,
    )
    report.targets = judge(report)
    return report


def run_scenario_timing(
    scenario: Scenario,
    solvers: Sequence[str],
    path: str = "",
    on_progress: Callable[[int, int], None] | None = None,
) -> BenchmarkReport:
    """The closed loop of ``scenario`` with each of ``solvers`` (:func:`~.scenario_timing.time_scenario`)."""
    load_start, start = _load_average(), time.perf_counter()
    timing = time_scenario(scenario, solvers, path, on_progress)
    return BenchmarkReport(
        machine=_machine(load_start),
        budget=None,
        quick=False,
        sections=["scenario"],
        paper=None,
        geometry=None,
        scenario=timing,
        targets=[],
        benchmark_wall_s=time.perf_counter() - start,
    )


def _machine(load_average_start: list[float]) -> Machine:
    return Machine(
        cpu=cpu_name(),
        cpus=os.cpu_count() or 0,
        load_average_start=load_average_start,
        load_average_end=_load_average(),
        python=platform.python_version(),
        drake=version("drake"),
    )
