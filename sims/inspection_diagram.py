"""The paper's example inspection trajectory, run as a Drake diagram.

    python sims/inspection_diagram.py [--scenario FILE] [--solver snopt|ipopt]
        [--duration SECONDS | --orbits K] [--output-dir DIR] [--no-plots]
        [--meshcat] [--meshcat-live] [--time-scale S] [--ellipsoid-scale K] [--target-scale K]

Writes trajectory.csv, points.csv, plans.csv, summary.json and the paper's figures into the output
directory (under an orbital truth, plant.model two_body or j2, also inertial.csv and
hcw_departure.png: docs/orbital_truth.md) and prints a short summary.  --meshcat also writes animation.html, a
3-D Meshcat animation of the run that opens from disk with no server and no
network; --meshcat-live draws the run in a Meshcat server while it goes, prints
its URL and, on a terminal, waits for Enter before exiting.
The outputs are written into a fresh directory inside the output directory and
moved into it when complete (drake_inspect.files.staged_outputs): an interrupted
run leaves the last complete run's files as they were, and a finished one
removes the earlier run's files it did not write anew.
Exit codes: 0 done; 2 bad input (one line on stderr; nothing created on disk);
3 the run was unsafe (ClosedLoopRun.safety_failures: the agent inside r_min at
a sample; recovery plans at more than 10% of the steps; with
mpc.keep_out_between_samples > 0, the continuous trajectory more than 1 m inside
r_min); 5 the run missed the inspection (ClosedLoopRun.inspection_failures:
points never seen, or a final covariance trace more than 10 times Gamma_f);
for 3 and 5 every output is written, then one line on stderr says why (3 wins
where both hold); 130 / 143 interrupted by SIGINT / SIGTERM.
"""

from __future__ import annotations

import sys
import time
from pathlib import Path

from pydrake.geometry import Meshcat

from drake_inspect.cli.progress import CountProgress
from drake_inspect.cli.runner import (
    INSPECTION_MISSED_EXIT_CODE,
    UNSAFE_EXIT_CODE,
    OneLineErrorParser,
    add_duration_arguments,
    add_solver_argument,
    duration_from_args,
    run_main,
)
from drake_inspect.files import staged_outputs
from drake_inspect.formatting import percent
from drake_inspect.scenario import Scenario, load_scenario
from drake_inspect.sim.closed_loop import ClosedLoopRun, run_closed_loop
from drake_inspect.sim.outputs import ORBITAL_RUN_FILES, RUN_FILES, write_run
from drake_inspect.viz.animation import record_animation, scene_legend_lines, write_animation_html
from drake_inspect.viz.meshcat_live import AddLiveInspectionScene
from drake_inspect.viz.plots import FIGURES, ORBITAL_FIGURES, write_figures
from drake_inspect.viz.scene import AnimationParams, InspectionScene

DEFAULT_SCENARIO = Path(__file__).parent / "scenarios" / "paper.yaml"
#: Every file a run may write into the output directory.
OUTPUT_FILES = (*RUN_FILES, *ORBITAL_RUN_FILES, *FIGURES, *ORBITAL_FIGURES, "animation.html")


def simulate(
    scenario: Scenario | None = None,
    solver: str | None = None,
    duration_s: float | None = None,
    progress: bool = False,
    meshcat: Meshcat | None = None,
    animation_params: AnimationParams | None = None,
) -> ClosedLoopRun:
    """Runs the closed loop; ``solver`` and ``duration_s`` override the scenario's.

    With a ``meshcat`` the run is drawn in it live (the data returned is the same).
    """
    scenario = (scenario if scenario is not None else Scenario()).with_overrides(solver, duration_s)
    prebuild = None
    if meshcat is not None:

        def prebuild(builder, loop):
            AddLiveInspectionScene(builder, loop, meshcat, scenario, animation_params)

    if not progress:
        return run_closed_loop(scenario, prebuild=prebuild)
    steps = scenario.num_steps
    with CountProgress("closed loop") as bar:

        def monitor(time_s: float) -> None:
            bar(scenario.steps_simulated(time_s), steps)

        run = run_closed_loop(scenario, monitor, prebuild)
        bar(steps, steps)
        return run


def write_outputs(
    run: ClosedLoopRun,
    output_dir: Path,
    plots: bool = True,
    animation_params: AnimationParams | None = None,
    *,
    scene: InspectionScene | None = None,
    meshcat: Meshcat | None = None,
) -> list[Path]:
    """Writes the CSV, the summary, the figures and, given ``animation_params``, animation.html.

    The page draws ``scene`` (InspectionScene.from_run(run) if None), recorded into ``meshcat``
    if given (a live view, which then replays the run) or into an offline Meshcat.
    """
    paths = write_run(run, output_dir)
    if plots:
        paths += write_figures(run, output_dir)
    if animation_params is not None:
        start = time.perf_counter()
        try:
            page = output_dir / "animation.html"
            paths.append(write_animation_html(run if scene is None else scene, page, animation_params, meshcat))
        except RuntimeError as error:  # e.g. Meshcat disabled by DRAKE_ALLOW_NETWORK
            raise ValueError(f"--meshcat: cannot record the animation: {error}") from None
        size_mb = paths[-1].stat().st_size / 1e6
        print(f"animation.html: {size_mb:.1f} MB, recorded in {time.perf_counter() - start:.2f} s", file=sys.stderr)
    return paths


def _bound(summary: dict) -> str:
    # summary.json's last_plan_coast_bound_km2 and last_plan_coast_unseen_points (docs/outputs.md).
    unseen = summary["last_plan_coast_unseen_points"]
    if unseen is None:
        return "n/a"
    if unseen:
        return "none: points " + ", ".join(map(str, unseen)) + " unseen"
    return f"{summary['last_plan_coast_bound_km2']:.4g}"


def print_summary(run: ClosedLoopRun, paths: list[Path]) -> None:
    s = run.summary()
    reach = s["time_to_within_1pct_of_r_min_s"]
    rows = [
        ("solver", s["solver"]),
        (f"steps (dt = {run.scenario.time_step_s:g} s)", s["steps"]),
        ("solver status counts", ", ".join(f"{k}={v}" for k, v in s["solver_status_counts"].items() if v)),
        ("plan followed", ", ".join(f"{k}={v}" for k, v in s["plan_source_counts"].items() if v)),
        ("certified / shifted plan feasible", _shares(s["certified_share"], s["shifted_feasible_share"])),
        ("solve time median / max [ms]", f"{1e3 * s['solve_time_median_s']:.1f} / {1e3 * s['solve_time_max_s']:.1f}"),
        (
            "total delta-v |F|_2 / per axis |F|_1 [m/s]",
            f"{s['total_delta_v_m_s']:.4f} / {s['total_delta_v_per_axis_sum_m_s']:.4f}",
        ),
        ("within 1% of r_min at [s]", "never" if reach is None else f"{reach:.0f}"),
        (
            "min distance samples / continuous [km]",
            f"{s['min_distance_at_samples_km']:.6f} / {s['min_distance_continuous_km']:.6f}",
        ),
        ("final distance [km]", f"{s['final_distance_km']:.6f}"),
        ("max |thrust| per axis [N]", f"{s['max_thrust_N']:.6f}"),
        ("final measurement variance [km^2]", f"{s['final_measurement_variance_km2']:.4g}"),
        ("final covariance trace [km^2]", f"{s['final_covariance_trace_km2']:.4g}"),
        ("largest final per-point trace [km^2]", f"{s['max_final_point_trace_km2']:.4g}"),
        ("largest point trace, 2nd-half mean [km^2]", f"{s['late_max_point_trace_mean_km2']:.4g}"),
        ("points never seen", ", ".join(map(str, s["points_never_seen"])) or "none"),
        ("wall time [s] (building the diagram apart)", f"{s['wall_time_s']:.2f} ({s['build_time_s']:.2f})"),
    ]
    if run.scenario.mpc.terminal_set == "nmt":
        rows.insert(-1, ("coasting from the last plan, bound [km^2]", _bound(s)))
    if run.scenario.plant.orbital:
        rows.insert(-1, ("truth / one-step HCW error max [m]", f"{run.scenario.plant.model} / "
                         f"{s['hcw_one_step_position_error_max_m']:.4f}"))  # fmt: skip
    if run.in_shadow is not None:
        rows.insert(-1, ("samples in shadow / measurements it took", f"{s['samples_in_shadow']} / "
                         f"{s['measurements_lost_to_shadow']}"))  # fmt: skip
    width = max(len(name) for name, _ in rows)
    for name, value in rows:
        print(f"{name:<{width}}  {value}")
    print(f"outputs in {paths[0].parent}: " + ", ".join(p.name for p in paths))


def _shares(*shares: float | None) -> str:
    """Shares as percentages, "n/a" where there is no step to count (a one-step run)."""
    return " / ".join(percent(share) for share in shares)


def main(argv: list[str] | None = None) -> int:
    parser = OneLineErrorParser(description=__doc__.split("\n")[0])
    parser.add_argument("--scenario", type=Path, default=DEFAULT_SCENARIO, help="scenario YAML (default: paper.yaml)")
    add_solver_argument(parser)
    add_duration_arguments(parser)
    parser.add_argument("--output-dir", type=Path, default=Path("output/inspection_diagram"), metavar="DIR")
    parser.add_argument("--no-plots", action="store_true", help="skip the figures")
    parser.add_argument("--meshcat", action="store_true", help="write animation.html (3-D, opens offline)")
    parser.add_argument("--meshcat-live", action="store_true", help="draw the run in a Meshcat server as it goes")
    defaults = AnimationParams()
    parser.add_argument(
        "--time-scale", type=float, default=defaults.time_scale, metavar="S",
        help=f"simulation seconds per animation second (default {defaults.time_scale:g})",
    )  # fmt: skip
    parser.add_argument(
        "--ellipsoid-scale", type=float, default=defaults.ellipsoid_scale, metavar="K",
        help=f"1-sigma ellipsoids drawn K times their size (default {defaults.ellipsoid_scale:g})",
    )  # fmt: skip
    parser.add_argument(
        "--target-scale", type=float, default=defaults.target_scale, metavar="K",
        help=f"target cube and points drawn K times true size (default {defaults.target_scale:g})",
    )  # fmt: skip
    return run_main(parser, argv, _run, _interrupted)


def _run(args) -> int:
    animation_params = AnimationParams(
        time_scale=args.time_scale, ellipsoid_scale=args.ellipsoid_scale, target_scale=args.target_scale
    )
    animation_params.validate("animation")
    scenario = load_scenario(args.scenario)
    # Every input checked before anything is created on disk.
    scenario = scenario.with_overrides(args.solver, duration_from_args(args, scenario.plant.orbital_period_s))
    live = _live_meshcat() if args.meshcat_live else None
    page_error = None
    with staged_outputs(args.output_dir, OUTPUT_FILES) as staging:
        run = simulate(scenario, progress=True, meshcat=live, animation_params=animation_params)
        # One scene and one recording serve the page and the live replay.
        scene = InspectionScene.from_run(run) if args.meshcat or live is not None else None
        page_params = animation_params if args.meshcat else None
        try:
            written = write_outputs(run, staging, not args.no_plots, page_params, scene=scene, meshcat=live)
        except ValueError as error:  # the page could not be recorded: the run's data and figures are kept
            page_error = error
            written = sorted(staging.iterdir())
    if page_error is not None:
        raise page_error
    paths = [args.output_dir / path.name for path in written]
    print_summary(run, paths)
    if live is not None:
        if not args.meshcat:  # else the page's recording, made in the live Meshcat, is the replay
            record_animation(live, scene, animation_params)
        print(f"Meshcat: the recorded run replays at {live.web_url()}")
        print("\n".join(scene_legend_lines(scene, animation_params)))
        if sys.stdin.isatty():
            input("Press Enter to exit (the Meshcat server stops). ")
    return outcome(run)


def outcome(run: ClosedLoopRun) -> int:
    """The run's exit code, with one line on stderr for each way it failed: unsafe (3), the inspection missed (5)."""
    unsafe, missed = run.safety_failures(), run.inspection_failures()
    if unsafe:
        print("unsafe: " + "; ".join(unsafe), file=sys.stderr)
    if missed:
        print("inspection incomplete: " + "; ".join(missed), file=sys.stderr)
    return UNSAFE_EXIT_CODE if unsafe else INSPECTION_MISSED_EXIT_CODE if missed else 0


def _interrupted(args) -> str:
    return f"interrupted; nothing written: {args.output_dir} keeps the last complete run's files, if any"


def _live_meshcat() -> Meshcat:
    try:
        meshcat = Meshcat()
    except RuntimeError as error:
        raise ValueError(f"--meshcat-live: cannot start a Meshcat server: {error}") from None
    print(f"Meshcat: the run is drawn live at {meshcat.web_url()}", flush=True)
    return meshcat


if __name__ == "__main__":
    sys.exit(main())
