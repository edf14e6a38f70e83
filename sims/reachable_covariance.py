"""The smallest terminal covariance trace a zero-thrust orbit of the set of natural motion holds in steady state.

    python sims/reachable_covariance.py [--scenario FILE] [--orbits K]

Prints the scenario's reachable Gamma_f (drake_inspect.mpc.terminal_covariance.reachable_terminal_trace),
the orbit that holds it and, for the isotropic model, the range at which the scenario's own Gamma_f stops
being reachable.  A Gamma_f below the reachable value acts as a hidden terminal weight, not a bound.
Exit codes: 0 done, 2 bad input, 130/143 interrupted.
"""

from __future__ import annotations

import math
import sys
from pathlib import Path

from drake_inspect.cli.runner import OneLineErrorParser, run_main
from drake_inspect.mpc.terminal_covariance import (
    STEADY_ORBITS,
    ReachableTrace,
    isotropic_reach_km,
    isotropic_steady_trace,
    reachable_terminal_trace,
)
from drake_inspect.scenario import load_scenario
from drake_inspect.sensing.model import MeasurementModel

DEFAULT_SCENARIO = Path(__file__).resolve().parent / "scenarios" / "paper.yaml"


def simulate(scenario, orbits: int = STEADY_ORBITS) -> ReachableTrace:
    """The scenario's reachable terminal trace (see the module docstring)."""
    return reachable_terminal_trace(scenario, orbits=orbits)


def main(argv: list[str] | None = None) -> int:
    parser = OneLineErrorParser(description=__doc__.split("\n")[0])
    parser.add_argument("--scenario", type=Path, default=DEFAULT_SCENARIO, help="scenario YAML (default: paper.yaml)")
    parser.add_argument("--orbits", type=int, default=STEADY_ORBITS, help="orbits the Kalman map is iterated for")
    return run_main(parser, argv, _run)


def _run(args) -> int:
    if args.orbits < 2:
        raise ValueError(f"--orbits must be >= 2 (the regime is judged over the last two), got {args.orbits}")
    scenario = load_scenario(args.scenario)
    result = simulate(scenario, args.orbits)
    mpc = scenario.mpc
    print(f"scenario                                    {args.scenario}")
    print(f"reachable Gamma_f [km^2]                    {result.trace_km2:.4g}")
    print(f"scenario's Gamma_f [km^2]                   {mpc.terminal_covariance_trace_km2:.4g}")
    print(f"largest per-point steady trace [km^2]       {max(result.point_traces_km2):.4g}")
    print(f"settled within the last orbit               {'yes' if result.settled else 'no'}")
    print(f"orbits searched                             {result.orbits_searched}")
    print("its state [km, km/s]                        " + ", ".join(f"{x:.6g}" for x in result.state))
    model = MeasurementModel.from_scenario(scenario)
    if model.isotropic and not model.gated:
        w = scenario.estimator.process_noise_km2
        reach = isotropic_reach_km(model, w, mpc.terminal_covariance_trace_km2)
        floor = isotropic_steady_trace(model, w, mpc.planning().min_distance_km)
        print(f"floor 3 a lambda* at r_min [km^2]           {floor:.4g}")
        print(f"Gamma_f reachable within [km]               {reach:.5g}")
    if not math.isfinite(result.trace_km2):
        print("no searched orbit sees every point: no steady bound (seek hidden points)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
