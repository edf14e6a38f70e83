"""The paper's initial-condition feasibility mesh over NMC semi-minor axis b and phase phi.

    python sims/feasibility_mesh.py [--scenario FILE] [--solver snopt|ipopt]
        [--b-range MIN MAX] [--b-points K] [--phi-range MIN MAX] [--phi-points K]
        [--workers W | --dask-scheduler ADDRESS] [--resume] [--output-dir DIR] [--no-plots]
        [--closed-loop-orbits K]

Writes mesh.csv (one row per initial condition, sorted by b then phi) and the
maps value_function.png, solver_status.png, constraint_feasibility.png and
min_thrust_needed.png into the output directory, then prints a summary.
With --closed-loop-orbits K, the closed loop then flies K orbits from every feasible point of the mesh
(drake_inspect.studies.recursive_feasibility: recursive feasibility, certified per step; with
mpc.terminal_set nmt for docs/stability.md's theorem), on the same workers, into closed_loop.csv, and a
second summary says which share of the starts is certified at every step.
"""

from __future__ import annotations

import dataclasses
import sys
import time
from pathlib import Path

from drake_inspect.cli.progress import CountProgress
from drake_inspect.cli.runner import OneLineErrorParser, add_solver_argument, add_sweep_arguments, run_main
from drake_inspect.files import lock_output_dir, staged_outputs
from drake_inspect.formatting import percent
from drake_inspect.scenario import Scenario, load_scenario
from drake_inspect.studies.feasibility_mesh import (
    FIGURE_FILES,
    PAPER_GRID,
    MeshRow,
    make_grid,
    print_summary,
    run_mesh,
    summarize,
)
from drake_inspect.studies.recursive_feasibility import (
    CLOSED_LOOP_CSV,
    ClosedLoopRow,
    feasible_points,
    run_closed_loop_mesh,
    summarize_closed_loop,
)
from drake_inspect.validation import require_positive, require_positive_int
from drake_inspect.viz.mesh_figures import write_mesh_figures

DEFAULT_SCENARIO = Path(__file__).parent / "scenarios" / "paper.yaml"


@dataclasses.dataclass
class MeshResult:
    """What one mesh run returns."""

    rows: list[MeshRow]  # one per initial condition, sorted by (b, phi)
    summary: dict  # see drake_inspect.studies.feasibility_mesh.summarize, plus wall_time_s
    paths: list[Path]  # mesh.csv, then the figures (and closed_loop.csv, with closed_loop_orbits)
    # With closed_loop_orbits: the closed loop from every feasible start, and its summary (else empty).
    closed_loop_rows: list[ClosedLoopRow] = dataclasses.field(default_factory=list)
    closed_loop_summary: dict = dataclasses.field(default_factory=dict)


def simulate(
    scenario: Scenario | None = None,
    b_range_km: tuple[float, float] = PAPER_GRID["b_range"],
    b_points: int = PAPER_GRID["b_points"],
    phi_range_deg: tuple[float, float] = PAPER_GRID["phi_range"],
    phi_points: int = PAPER_GRID["phi_points"],
    solver: str | None = None,
    workers: int | None = None,
    dask_scheduler: str | None = None,
    output_dir: str | Path = "output/feasibility_mesh",
    resume: bool = False,
    plots: bool = True,
    progress: bool = False,
    closed_loop_orbits: float | None = None,
) -> MeshResult:
    """Runs the mesh (Table 1 unless ``scenario``) and writes its CSV and figures into ``output_dir``.

    With ``closed_loop_orbits`` K, then the closed loop from every feasible point for K orbits
    (closed_loop.csv; :mod:`~drake_inspect.studies.recursive_feasibility`).
    """
    scenario = dataclasses.replace(scenario) if scenario is not None else Scenario()
    scenario.validate()
    grid = make_grid(b_range_km, b_points, phi_range_deg, phi_points)
    if workers is not None:
        require_positive_int("workers", workers)
    if closed_loop_orbits is not None:
        require_positive("closed_loop_orbits", closed_loop_orbits)
    output_dir = Path(output_dir)
    csv_path = output_dir / "mesh.csv"
    start = time.perf_counter()
    with lock_output_dir(output_dir), CountProgress("feasibility mesh") as bar:
        rows = run_mesh(
            scenario,
            grid,
            csv_path,
            solver=solver,
            workers=workers,
            dask_scheduler=dask_scheduler,
            resume=resume,
            on_progress=bar if progress else None,
        )
        bar.close()  # the final line before the summary and the figures
        summary = summarize(rows, scenario.mpc.max_thrust_N)
        summary["wall_time_s"] = time.perf_counter() - start
        paths = [csv_path]
        # The maps appear together once every row is in (mesh.csv's earlier maps went with its earlier rows).
        with staged_outputs(output_dir, FIGURE_FILES) as staging:
            drawn = write_mesh_figures(rows, staging, scenario.mpc.max_thrust_N) if plots else []
        paths += [output_dir / path.name for path in drawn]
        result = MeshResult(rows=rows, summary=summary, paths=paths)
        if closed_loop_orbits is not None:
            starts = feasible_points(rows)
            with CountProgress("closed loop from the feasible starts") as bar:
                result.closed_loop_rows = run_closed_loop_mesh(
                    scenario,
                    starts,
                    output_dir / CLOSED_LOOP_CSV,
                    closed_loop_orbits,
                    workers=workers,
                    dask_scheduler=dask_scheduler,
                    resume=resume,
                    on_progress=bar if progress else None,
                )
            result.closed_loop_summary = summarize_closed_loop(
                result.closed_loop_rows, grid.size, scenario.mpc.min_distance_km
            )
            paths.append(output_dir / CLOSED_LOOP_CSV)
    return result


def main(argv: list[str] | None = None) -> int:
    parser = OneLineErrorParser(description=__doc__.split("\n")[0])
    parser.add_argument("--scenario", type=Path, default=DEFAULT_SCENARIO, help="scenario YAML (default: paper.yaml)")
    add_solver_argument(parser)
    grid = PAPER_GRID
    parser.add_argument("--b-range", type=float, nargs=2, metavar=("MIN", "MAX"), default=grid["b_range"], help="km")
    parser.add_argument("--b-points", type=int, default=grid["b_points"], metavar="K", help="b values, ends included")
    parser.add_argument(
        "--phi-range", type=float, nargs=2, metavar=("MIN", "MAX"), default=grid["phi_range"], help="deg"
    )
    parser.add_argument(
        "--phi-points", type=int, default=grid["phi_points"], metavar="K", help="phi values, ends included"
    )
    parser.add_argument(
        "--closed-loop-orbits", type=float, default=None, metavar="K",
        help="then fly the closed loop K orbits from every feasible point (closed_loop.csv, certified per step)",
    )  # fmt: skip
    add_sweep_arguments(parser, "output/feasibility_mesh", "rows")
    return run_main(parser, argv, _run, _interrupted)


def _run(args) -> int:
    result = simulate(
        load_scenario(args.scenario),
        b_range_km=tuple(args.b_range),
        b_points=args.b_points,
        phi_range_deg=tuple(args.phi_range),
        phi_points=args.phi_points,
        solver=args.solver,
        workers=args.workers,
        dask_scheduler=args.dask_scheduler,
        output_dir=args.output_dir,
        resume=args.resume,
        plots=not args.no_plots,
        progress=True,
        closed_loop_orbits=args.closed_loop_orbits,
    )
    print_summary(result.summary)
    if result.closed_loop_summary:
        print_closed_loop_summary(result.closed_loop_summary)
    print(f"outputs in {args.output_dir}: " + ", ".join(p.name for p in result.paths))
    return 0


def print_closed_loop_summary(summary: dict) -> None:
    """The closed-loop study's lines: starts certified at every step, step shares, the closest approach."""

    lines = [
        ("feasible starts flown", summary["feasible_starts"]),
        ("certified at every step", f"{summary['starts_certified_at_every_step']} "
         f"({percent(summary['starts_certified_at_every_step_share'])})"),
        ("steps certified / shifted plan feasible", f"{percent(summary['certified_step_share'])} / "
         f"{percent(summary['shifted_feasible_step_share'])}"),
        ("min distance samples / continuous [km]", f"{summary['min_distance_samples_km']} / "
         f"{summary['min_distance_continuous_km']}"),
    ]  # fmt: skip
    width = max(len(name) for name, _ in lines)
    for name, value in lines:
        print(f"{name:<{width}}  {value}")


def _interrupted(args) -> str:
    return f"interrupted; completed rows are in {args.output_dir / 'mesh.csv'} (rerun with --resume)"


if __name__ == "__main__":
    sys.exit(main())
