"""How far the orbital truth departs from HCW, and what it costs: the numbers behind issue 18's motivation.

For a natural-motion circumnavigation designed with HCW (closed in HCW: back at x(t_0) after every
period), the OrbitalPlant's relative position after each orbit, minus x(t_0), under

* two-body gravity about the circular orbit (HCW's linearization error alone),
* J2 (inclination 51.6 deg),
* an eccentric target orbit (e = 0.01, two-body and J2),

and the wall time of a ten-orbit OrbitalPlant simulation at the documented integrator setting.
Writes ``orbital_truth.json`` and its table for docs/orbital_truth.md, ``orbital_truth.md``, into
``--output-dir`` and prints a table.  About a minute on two cores.
"""

import argparse
import dataclasses
import json
import time
from pathlib import Path

import numpy as np
from pydrake.systems.analysis import Simulator

from drake_inspect.dynamics.hcw import clohessy_wiltshire_stm, natural_motion_circumnavigation
from drake_inspect.dynamics.params import PlantParams
from drake_inspect.systems.integrator import INTEGRATOR_ACCURACY, INTEGRATOR_SCHEME, configure_integrator
from drake_inspect.systems.orbital_plant import OrbitalPlant

#: The cases: name, the orbit's changes from the paper's.
CASES = (
    ("two_body", {"model": "two_body"}),
    ("j2", {"model": "j2"}),
    ("two_body_e0.01", {"model": "two_body", "eccentricity": 0.01}),
    ("j2_e0.01", {"model": "j2", "eccentricity": 0.01}),
)


def departure_per_orbit(orbit: PlantParams, semi_minor_axis_km: float, orbits: int, sample_s: float = 60.0) -> dict:
    """The natural motion from the HCW NMC of semi-minor axis b under ``orbit``, against HCW's prediction.

    Per orbit k: the departure x(kT) - x(0) (HCW closes the NMC) and the largest |x(t) - Phi(t) x(0)|
    over the orbit, sampled every ``sample_s``.  Positions in km; the run's wall time in s.
    """
    # HCW about the circular orbit of radius a (the MPC's model whatever the truth).
    n, period = orbit.mean_motion_rad_s, orbit.orbital_period_s
    x0 = natural_motion_circumnavigation(semi_minor_axis_km, 0.0, n)
    dut = OrbitalPlant(orbit, x0)
    simulator = Simulator(dut)
    context = simulator.get_mutable_context()
    dut.get_thrust_input_port().FixValue(context, np.zeros(3))
    configure_integrator(simulator, sample_s)
    samples = round(period / sample_s)
    departures, largest = [], []
    start = time.perf_counter()
    for k in range(orbits):
        worst = 0.0
        for j in range(1, samples + 1):
            t = (k + j / samples) * period
            simulator.AdvanceTo(t)
            position = dut.get_state_output_port().Eval(context)[:3]
            worst = max(worst, float(np.linalg.norm(position - (clohessy_wiltshire_stm(n, t) @ x0)[:3])))
        departures.append(position - x0[:3])
        largest.append(worst)
    wall = time.perf_counter() - start
    departures = np.array(departures)
    return {
        "departure_km": departures.tolist(),
        "departure_norm_km": np.linalg.norm(departures, axis=1).tolist(),
        "largest_deviation_km": largest,
        "wall_s": wall,
        "steps": simulator.get_integrator().get_num_steps_taken(),
    }


def markdown(results: dict) -> str:
    """The table of docs/orbital_truth.md: per case and b, the departure after the first and the last orbit
    and the largest deviation from HCW's prediction within them, m."""
    orbits = len(next(iter(results["cases"].values()))["departure_norm_km"])
    lines = [
        f"| truth | b [m] | \\|x(T) - x0\\| [m] | \\|x({orbits} T) - x0\\| [m] | max deviation, orbit 1 [m] "
        f"| max deviation, orbit {orbits} [m] |",
        "| --- " * 6 + "|",
    ]
    for name, case in results["cases"].items():
        norms, largest = case["departure_norm_km"], case["largest_deviation_km"]
        lines.append(
            f"| {name.split('/')[0]} | {1e3 * case['semi_minor_axis_km']:g} | {1e3 * norms[0]:.3f} "
            f"| {1e3 * norms[-1]:.3f} | {1e3 * largest[0]:.3f} | {1e3 * largest[-1]:.3f} |"
        )
    return "\n".join(lines) + "\n"


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--output-dir", type=Path, required=True)
    parser.add_argument("--orbits", type=int, default=10)
    parser.add_argument("--semi-minor-axis-km", type=float, nargs="+", default=[0.05, 0.1])
    args = parser.parse_args(argv)
    results = {"integrator": INTEGRATOR_SCHEME, "target_accuracy": INTEGRATOR_ACCURACY, "cases": {}}
    print(
        f"{'case':>16} {'b km':>6} {'|x(T)-x0| m':>12} {'|x(NT)-x0| m':>14} {'max dev orbit 1 m':>18}"
        f" {'max dev last orbit m':>21} {'wall s':>7}"
    )
    for name, changes in CASES:
        orbit = dataclasses.replace(PlantParams(), **changes)
        for b in args.semi_minor_axis_km:
            run = departure_per_orbit(orbit, b, args.orbits)
            results["cases"][f"{name}/b={b}"] = {"orbit": dataclasses.asdict(orbit), "semi_minor_axis_km": b, **run}
            norms = np.array(run["departure_norm_km"]) * 1e3
            largest = np.array(run["largest_deviation_km"]) * 1e3
            print(
                f"{name:>16} {b:6.3f} {norms[0]:12.3f} {norms[-1]:14.3f} {largest[0]:18.3f} {largest[-1]:21.3f}"
                f" {run['wall_s']:7.2f}"
            )
    args.output_dir.mkdir(parents=True, exist_ok=True)
    (args.output_dir / "orbital_truth.json").write_text(json.dumps(results, indent=1))
    (args.output_dir / "orbital_truth.md").write_text(markdown(results))


if __name__ == "__main__":
    main()
