"""Propellant trade study: delta-v per orbit against the final largest per-point trace over a grid of weights.

    python sims/trade_study.py [--scenario FILE] [--control-weights R [R ...]] [--covariance-weights S [S ...]]
        [--solver snopt|ipopt] [--duration SECONDS | --orbits K] [--workers W | --dask-scheduler ADDRESS]
        [--resume] [--output-dir DIR] [--no-plots]

Runs the scenario's closed loop for every (R, S) of the grid (R = mpc.control_weight_per_kN2, S =
mpc.covariance_weight_per_km2; S defaults to the scenario's own) and writes trade.csv (one row per
pair, appended as runs finish), summary.json, propellant.md (the table and what the scenario's own
weights buy, every number from the rows) and propellant_pareto.png, then prints the Pareto front.
Exit codes as the other sims (2 bad input, 4 a worker died, 130/143 interrupted: finished rows kept,
--resume computes the rest).
"""

from __future__ import annotations

import shlex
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
from drake_inspect.studies.trade_study import TradeResult, pareto_front, run_trade_study, weight_grid
from drake_inspect.validation import require_positive_int
from drake_inspect.viz.trade_figures import write_trade_figures

DEFAULT_SCENARIO = Path(__file__).parent / "scenarios" / "camera.yaml"
#: R per kN^2: the shipped 1 (thrust nearly free) up to 1e6, the "R = I per N^2" reading.
DEFAULT_CONTROL_WEIGHTS = (1.0, 10.0, 100.0, 1e3, 1e4, 1e5, 1e6)


def simulate(
    scenario: Scenario | None = None,
    control_weights=DEFAULT_CONTROL_WEIGHTS,
    covariance_weights=None,
    solver: str | None = None,
    duration_s: float | None = None,
    workers: int | None = None,
    dask_scheduler: str | None = None,
    output_dir: str | Path = "output/trade_study",
    resume: bool = False,
    plots: bool = True,
    progress: bool = False,
    name: str = "scenario",
    command: str = "",
) -> TradeResult:
    """Runs the (R, S) grid on ``scenario`` (camera.yaml's fields unless given: Table 1 if None)."""
    scenario = (scenario if scenario is not None else Scenario()).with_overrides(solver, duration_s)
    if covariance_weights is None:
        covariance_weights = (scenario.mpc.covariance_weight_per_km2,)
    grid = weight_grid(control_weights, covariance_weights)
    if workers is not None:
        require_positive_int("workers", workers)
    with lock_output_dir(output_dir), CountProgress("trade study runs") as bar:
        return run_trade_study(
            scenario,
            grid,
            output_dir,
            name=name,
            command=command,
            workers=workers,
            dask_scheduler=dask_scheduler,
            resume=resume,
            on_progress=bar if progress else None,
            figures=write_trade_figures if plots else None,
        )


def print_summary(result: TradeResult, stream=None) -> None:
    stream = sys.stdout if stream is None else stream
    shipped = tuple(result.summary["shipped_weights"])
    front = {row.weights for row in pareto_front(result.rows)}
    print(f"{'R [1/kN^2]':>11} {'S [1/km^2]':>11} {'dv [m/s/orbit]':>15} {'max final tr P_j [km^2]':>24}  outcome",
          file=stream)  # fmt: skip
    for row in result.rows:
        outcome = "unsafe (3)" if row.unsafe else "inspection missed (5)" if row.inspection_missed else "done"
        marks = "".join([" shipped" if row.weights == shipped else "", " Pareto" if row.weights in front else ""])
        print(
            f"{row.control_weight_per_kN2:>11g} {row.covariance_weight_per_km2:>11g} "
            f"{row.delta_v_per_orbit_m_s:>15.2f} {row.max_final_point_trace_km2:>24.4g}  {outcome}{marks}",
            file=stream,
        )
    print(f"wall time {result.summary['wall_time_s']:.1f} s", file=stream)
    print(f"outputs in {result.paths[0].parent}: " + ", ".join(p.name for p in result.paths), file=stream)


def main(argv: list[str] | None = None) -> int:
    parser = OneLineErrorParser(description=__doc__.split("\n")[0])
    parser.add_argument("--scenario", type=Path, default=DEFAULT_SCENARIO, help="scenario YAML (default: camera.yaml)")
    parser.add_argument(
        "--control-weights", type=float, nargs="+", default=DEFAULT_CONTROL_WEIGHTS, metavar="R",
        help="R values, per kN^2 (default: 1 to 1e6 by decades)",
    )  # fmt: skip
    parser.add_argument(
        "--covariance-weights", type=float, nargs="+", metavar="S", help="S values, per km^2 (default: the scenario's)"
    )
    add_solver_argument(parser)
    add_duration_arguments(parser, "simulated time per run")
    add_sweep_arguments(parser, "output/trade_study", "runs")
    # The command as typed, quoted in propellant.md.
    words = sys.argv[1:] if argv is None else argv
    parser.set_defaults(command=" ".join(["python sims/trade_study.py", *(shlex.quote(w) for w in words)]))
    return run_main(parser, argv, _run, _interrupted)


def _run(args) -> int:
    scenario = load_scenario(args.scenario)
    result = simulate(
        scenario,
        control_weights=args.control_weights,
        covariance_weights=args.covariance_weights,
        solver=args.solver,
        duration_s=duration_from_args(args, scenario.plant.orbital_period_s),
        workers=args.workers,
        dask_scheduler=args.dask_scheduler,
        output_dir=args.output_dir,
        resume=args.resume,
        plots=not args.no_plots,
        progress=True,
        name=Path(args.scenario).name,
        command=args.command,
    )
    print_summary(result)
    return 0


def _interrupted(args) -> str:
    return f"interrupted; finished runs are in {args.output_dir / 'trade.csv'} (rerun with --resume)"


if __name__ == "__main__":
    sys.exit(main())
