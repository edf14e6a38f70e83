"""Monte Carlo study of the closed loop: K seeds, filter consistency (NEES) and the spread of outcomes.

    python sims/monte_carlo.py [--scenario FILE] [--seeds K] [--first-seed S] [--solver snopt|ipopt]
        [--duration SECONDS | --orbits K] [--workers W | --dask-scheduler ADDRESS] [--resume]
        [--output-dir DIR] [--no-plots]

Seed s sets the scenario's sensor.noise_seed, faults.seed and dispersion.seed
to s and draws the filter's initial estimate from N(truth, P(t_0)).  Writes
runs.csv (one row per seed, appended as seeds finish), nees.csv, summary.json
and the figures nees.png and distributions.png, then prints a summary.
"""

from __future__ import annotations

import sys
from pathlib import Path

from drake_inspect.cli.progress import CountProgress
from drake_inspect.cli.runner import (
    OneLineErrorParser,
    add_duration_arguments,
    add_solver_argument,
    add_sweep_arguments,
    duration_from_args,
    run_main,
)
from drake_inspect.files import lock_output_dir
from drake_inspect.scenario import Scenario, load_scenario
from drake_inspect.studies.monte_carlo import MonteCarloResult, check_seeds, run_monte_carlo
from drake_inspect.validation import require_positive_int
from drake_inspect.viz.monte_carlo_figures import write_monte_carlo_figures

DEFAULT_SCENARIO = Path(__file__).parent / "scenarios" / "paper.yaml"


def simulate(
    scenario: Scenario | None = None,
    seeds: int = 100,
    first_seed: int = 0,
    solver: str | None = None,
    duration_s: float | None = None,
    workers: int | None = None,
    dask_scheduler: str | None = None,
    output_dir: str | Path = "output/monte_carlo",
    resume: bool = False,
    plots: bool = True,
    progress: bool = False,
) -> MonteCarloResult:
    """Runs seeds first_seed .. first_seed + seeds - 1 of ``scenario`` (Table 1 unless given)."""
    require_positive_int("seeds", seeds)
    if isinstance(first_seed, bool) or not isinstance(first_seed, int) or first_seed < 0:
        raise ValueError(f"first seed must be an integer >= 0, got {first_seed!r}")
    scenario = (scenario if scenario is not None else Scenario()).with_overrides(solver, duration_s)
    if workers is not None:
        require_positive_int("workers", workers)
    # Every seed's scenario valid before the output directory is created.
    seed_list = check_seeds(scenario, range(first_seed, first_seed + seeds))

    def figures(rows, table, directory):
        return write_monte_carlo_figures(rows, table, directory, scenario)

    with lock_output_dir(output_dir), CountProgress("Monte Carlo seeds") as bar:
        return run_monte_carlo(
            scenario,
            seed_list,
            output_dir,
            workers=workers,
            dask_scheduler=dask_scheduler,
            resume=resume,
            on_progress=bar if progress else None,
            figures=figures if plots else None,
        )


def print_summary(result: MonteCarloResult, stream=None) -> None:
    stream = sys.stdout if stream is None else stream
    s = result.summary
    lower, upper = s["nees_band_95"]

    def spread(key, scale=1.0, unit=""):
        d = s[key]
        if not d["count"]:
            return "none"
        return f"{scale * d['mean']:.4g} mean, {scale * d['min']:.4g} .. {scale * d['max']:.4g}{unit}"

    if s["nees_share_inside_expected_band"] is None:
        against_truth = "unknown (no expectation for a tumbling target)"
    else:
        against_truth = (
            f"median {s['expected_nees_median']:.4g}, mean NEES - expected {s['nees_minus_expected_mean']:+.3g}; "
            f"{100 * s['nees_share_inside_expected_band']:.1f}% of the steps inside the 95% band about it, "
            f"{s['nees_steps_above_expected_band']} above, {s['nees_steps_below_expected_band']} below"
        )
    rows = [
        ("seeds x points", f"{s['seeds']} x {s['points']}"),
        ("mean NEES 95% band about 3", f"[{lower:.4f}, {upper:.4f}] (a filter whose model is the truth)"),
        (
            "mean NEES after t_0",
            f"median {s['nees_median']:.4g}; {100 * s['nees_share_inside_band']:.1f}% of {s['nees_steps_after_t0']} "
            f"steps inside the band about 3, {s['nees_steps_above_band']} above, {s['nees_steps_below_band']} below",
        ),
        ("expected NEES for this truth", against_truth),
        ("max mean NEES / upper edge", f"{s['nees_max_over_upper']:.4g}"),
        ("total delta-v [m/s]", spread("total_delta_v_m_s")),
        ("min distance at samples [m]", spread("min_distance_at_samples_km", 1e3)),
        ("min distance between samples [m]", spread("min_distance_continuous_km", 1e3)),
        ("seeds with a sample inside r_min", s["seeds_inside_r_min"]),
        ("final covariance trace [km^2]", spread("final_covariance_trace_km2")),
        ("steps per plan source", ", ".join(f"{k}={v}" for k, v in s["plan_source_steps"].items())),
        ("samples lost (dropout)", s["samples_lost"]),
        ("seeds with NaN or inf", s["seeds_with_non_finite_values"]),
    ]
    width = max(len(name) for name, _ in rows)
    for name, value in rows:
        print(f"{name:<{width}}  {value}", file=stream)
    print(f"outputs in {result.paths[0].parent}: " + ", ".join(p.name for p in result.paths), file=stream)


def main(argv: list[str] | None = None) -> int:
    parser = OneLineErrorParser(description=__doc__.split("\n")[0])
    parser.add_argument("--scenario", type=Path, default=DEFAULT_SCENARIO, help="scenario YAML (default: paper.yaml)")
    parser.add_argument("--seeds", type=int, default=100, metavar="K", help="number of seeds (default 100)")
    parser.add_argument("--first-seed", type=int, default=0, metavar="S", help="seeds S .. S+K-1 (default 0)")
    add_solver_argument(parser)
    add_duration_arguments(parser, "simulated time per seed")
    add_sweep_arguments(parser, "output/monte_carlo", "seeds")
    return run_main(parser, argv, _run, _interrupted)


def _run(args) -> int:
    scenario = load_scenario(args.scenario)
    duration = duration_from_args(args, scenario.plant.orbital_period_s)
    result = simulate(
        scenario,
        seeds=args.seeds,
        first_seed=args.first_seed,
        solver=args.solver,
        duration_s=duration,
        workers=args.workers,
        dask_scheduler=args.dask_scheduler,
        output_dir=args.output_dir,
        resume=args.resume,
        plots=not args.no_plots,
        progress=True,
    )
    print_summary(result)
    return 0


def _interrupted(args) -> str:
    return f"interrupted; finished seeds are in {args.output_dir / 'runs.csv'} (rerun with --resume)"


if __name__ == "__main__":
    sys.exit(main())
