"""The smallest terminal covariance trace a zero-thrust orbit of the set of natural motion holds in steady state.

    python sims/reachable_covariance.py [--scenario FILE] [--orbits K] [--json FILE]

Prints the scenario's reachable Gamma_f (drake_inspect.mpc.terminal_covariance.reachable_terminal_trace),
the orbit that holds it, the filter's prior-free bound on that orbit's coast (coast_trace_bound) and, for
the isotropic model, the range at which the scenario's own Gamma_f stops being reachable.  A Gamma_f below
the reachable value acts as a hidden terminal weight, not a bound.  --json FILE adds (or replaces) the
scenario's record in FILE, keyed by its file name: docs/reachable_covariance.json holds the ones
docs/stability.md tabulates (:func:`bound_table`).
Exit codes: 0 done, 2 bad input, 130/143 interrupted.
"""

from __future__ import annotations

import json
import math
import sys
from pathlib import Path

from drake_inspect.cli.runner import OneLineErrorParser, run_main
from drake_inspect.files import replace_text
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


def _json_number(value: float) -> float | str:
    return float(value) if math.isfinite(value) else "inf"


def record_of(result: ReachableTrace) -> dict:
    """The JSON record of a result: the regime, the orbit and its prior-free bound (None where there is none)."""
    bound = result.coast_bound
    return {
        "trace_km2": _json_number(result.trace_km2),
        "settled": result.settled,
        "orbits_searched": result.orbits_searched,
        "state": result.state.tolist(),
        # A point unseen makes a bound infinite: kept as the string "inf" (JSON has no infinity).
        "bound_total_km2": None if bound is None else _json_number(bound.total_km2),
        "bound_largest_point_km2": None if bound is None else _json_number(bound.point_km2.max()),
        "provable_total_km2": None if result.provable_bound is None else _json_number(result.provable_bound.total_km2),
        "provable_state": None if result.provable_state is None else result.provable_state.tolist(),
    }


def bound_table(records: dict) -> str:
    """The docs' markdown table of the records, in their order: the steady regime against the prior-free bound."""
    lines = [
        "| scenario | steady regime [km^2] | prior-free bound on its orbit [km^2] | least prior-free bound [km^2] |",
        "| --- | --- | --- | --- |",
    ]

    def shown(bound: float | str | None) -> str:
        if bound is None:
            return "n/a"
        return "none (a point unseen)" if math.isinf(float(bound)) else f"{float(bound):.4g}"

    for name, record in records.items():
        lines.append(
            f"| {Path(name).stem} | {shown(record['trace_km2'])} | {shown(record['bound_total_km2'])} "
            f"| {shown(record['provable_total_km2'])} |"
        )
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    parser = OneLineErrorParser(description=__doc__.split("\n")[0])
    parser.add_argument("--scenario", type=Path, default=DEFAULT_SCENARIO, help="scenario YAML (default: paper.yaml)")
    parser.add_argument("--orbits", type=int, default=STEADY_ORBITS, help="orbits the Kalman map is iterated for")
    parser.add_argument("--json", type=Path, default=None, metavar="FILE", help="add the scenario's record to FILE")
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
    bound = result.coast_bound
    if bound is None:
        print("prior-free bound on its coast [km^2]        n/a (tumbling target, ephemeris sun or dropout)")
    else:
        # The filter's covariance at every sample of that coast, any prior, from a period after it begins.
        print(f"prior-free bound on its coast [km^2]        {bound.total_km2:.4g}")
        print(f"  largest per point [km^2]                  {bound.point_km2.max():.4g}")
        print(f"least prior-free bound, searched [km^2]     {result.provable_bound.total_km2:.4g}")
        print("  its state [km, km/s]                      " + ", ".join(f"{x:.6g}" for x in result.provable_state))
    if not math.isfinite(result.trace_km2):
        print("no searched orbit sees every point: no steady bound (seek hidden points)")
    if args.json is not None:
        records = json.loads(args.json.read_text()) if args.json.exists() else {}
        records[args.scenario.name] = record_of(result) | {"orbits": args.orbits}
        replace_text(args.json, json.dumps(records, indent=1, allow_nan=False) + "\n")
        print(f"wrote {args.json}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
