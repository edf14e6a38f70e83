"""Issue 18's closed-loop targets: the HCW MPC under the orbital truths, and Earth's shadow.

Cases (each a scenario file and its twin, run one after the other):

* ``j2``: sims/scenarios/j2.yaml (ten orbits) against the same scenario under the HCW truth;
* ``eccentric``: sims/scenarios/eccentric.yaml (three orbits) against the same under HCW (e = 0);
* ``eclipse``: sims/scenarios/eclipse.yaml (one orbit) against the same with the MPC's prediction blind to
  the shadow (mpc.predict_shadow: false), to show the plan looking ahead of it.

Each run's outputs and figures go to ``--output-dir/<run>/``; the numbers to
``--output-dir/orbital_closed_loop.json`` and, as the tables docs/orbital_truth.md shows, to
``orbital_closed_loop.md``; each target met or missed to stdout.  Exit codes: 0 done, the benchmark measured
what it was asked (a missed target is reported in the table and the JSON, not as a failure of the run:
sims/inspection_diagram.py is the command whose exit code judges a run); 2 bad input.  On two shared cores the
three cases took about 35 minutes at the docs' run (j2 and its twin 20 of them).
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import sys
from pathlib import Path

import numpy as np

from drake_inspect.dynamics.params import PlantParams
from drake_inspect.mpc.solution import SolverStatus
from drake_inspect.scenario import Scenario, load_scenario
from drake_inspect.sim.closed_loop import ClosedLoopRun, run_closed_loop
from drake_inspect.sim.outputs import write_run
from drake_inspect.viz.plots import write_figures

SCENARIOS = Path(__file__).resolve().parents[1] / "sims" / "scenarios"
#: Issue 18: the share of steps whose main solve converged (status 1) the orbital runs must reach.
MIN_CONVERGED_SHARE = 0.98
#: Issue 18: the continuous trajectory may dip at most this far inside r_min, km (1 m).
CONTINUOUS_DIP_KM = 1e-3


def hcw_twin(scenario: Scenario) -> Scenario:
    """The same scenario under the HCW truth: the plant's elements back at their defaults (HCW has none)."""
    defaults = PlantParams()
    plant = dataclasses.replace(
        scenario.plant,
        model="hcw",
        **{name: getattr(defaults, name) for name in ("eccentricity", "inclination_deg", "raan_deg",
                                                       "argument_of_perigee_deg", "true_anomaly_deg")},
    )  # fmt: skip
    twin = dataclasses.replace(scenario, plant=plant)
    twin.validate()
    return twin


def blind_twin(scenario: Scenario) -> Scenario:
    """The same scenario with the MPC's prediction blind to Earth's shadow (the sensor still loses it)."""
    twin = dataclasses.replace(scenario, mpc=dataclasses.replace(scenario.mpc, predict_shadow=False))
    twin.validate()
    return twin


def outcome(run: ClosedLoopRun) -> dict:
    """The numbers every case reports: safety, convergence, coverage, effort and the final per-point traces."""
    summary = run.summary()
    r_min = run.scenario.mpc.min_distance_km
    return {
        "plant_model": run.scenario.plant.model,
        "steps": summary["steps"],
        "samples_inside_r_min": summary["samples_inside_r_min"],
        "min_distance_at_samples_m": 1e3 * summary["min_distance_at_samples_km"],
        "min_distance_continuous_m": 1e3 * summary["min_distance_continuous_km"],
        "continuous_margin_to_r_min_m": 1e3 * (summary["min_distance_continuous_km"] - r_min),
        "converged_share": float(np.mean(run.solver_status == int(SolverStatus.CONVERGED))),
        "plan_source_counts": summary["plan_source_counts"],
        "points_never_seen": summary["points_never_seen"],
        "total_delta_v_m_s": summary["total_delta_v_m_s"],
        "final_point_traces_km2": run.final_point_traces_km2.tolist(),
        "max_final_point_trace_km2": summary["max_final_point_trace_km2"],
        "late_max_point_trace_mean_km2": summary["late_max_point_trace_mean_km2"],
        "hcw_one_step_position_error_max_m": summary["hcw_one_step_position_error_max_m"],
        "hcw_one_step_inward_error_near_r_min_max_m": near_r_min_inward_error_m(run),
        # Status -2 whose plan passed and was followed: the check's only objection was the measured state's
        # own row (eq. 25 at k = 0, inside the planning radius r_min + delta_r: the margin at work).
        "infeasible_only_at_the_measured_state": int(
            np.count_nonzero((run.solver_status == int(SolverStatus.INFEASIBLE)) & (run.plan_source == "solved"))
        ),
        "keep_out_margin_m": 1e3 * run.scenario.mpc.keep_out_margin_km,
        "samples_in_shadow": summary["samples_in_shadow"],
        "measurements_lost_to_shadow": summary["measurements_lost_to_shadow"],
        "wall_time_s": summary["wall_time_s"],
    }


def near_r_min_inward_error_m(run: ClosedLoopRun, within: float = 1.5) -> float:
    """The largest inward radial part (m) of the one-step HCW error at samples within ``within`` r_min.

    |x(t_{i+1})| = |x_hat| + e . x_hat / |x_hat| to first order in the error e (the transverse part adds
    |e_t|^2 / (2 |x|), 0.2 mm at 0.1 m and 50 m): what keep_out_margin_km must cover so that a plan riding
    r_min + delta_r keeps the truth outside r_min.
    """
    errors = run.hcw_one_step_errors()[:, :3]
    positions = run.states[1:, :3]
    distances = np.linalg.norm(positions, axis=1)
    inward = -np.einsum("ia,ia->i", errors, positions) / distances
    near = distances < within * run.scenario.mpc.min_distance_km
    return float(1e3 * max(0.0, inward[near].max(initial=0.0)))


def look_ahead(run: ClosedLoopRun) -> dict:
    """How the plan meets the first shadow: what it expects of the filter in it, where it goes, what it spends.

    Steps: e = the first sample in shadow, x = the first lit one after.  ``in_shadow_prediction_ratio``:
    for the steps whose whole horizon lies in the shadow (e <= i, i + N < x), the median of the plan's
    tr(Gamma_N) over the filter's tr P(t_{i+N}): 1 if the plan knows nothing can be measured there, below 1
    if it counts on measurements the shadow takes.  Delta-v (|F|_2 dt / m, m/s) and the distance to the
    target over the shadow show what the plan does with that knowledge.
    """
    N = run.scenario.mpc.horizon_steps
    dark = np.flatnonzero(run.in_shadow)
    e, x = int(dark[0]), int(dark[-1]) + 1
    inside = [i for i in range(e, x - N) if i + N < len(run.times_s)]
    ratios = [run.planned_covariance_trace_km2[i, -1] / run.covariance_trace_km2[i + N] for i in inside]
    delta_v = (
        np.linalg.norm(run.commanded_thrust_N, axis=1) * run.scenario.time_step_s / run.scenario.plant.agent_mass_kg
    )
    distance_m = 1e3 * np.linalg.norm(run.states[:, :3], axis=1)
    return {
        "shadow_s": run.shadow_intervals_s[0].tolist(),
        "first_dark_step": e,
        "first_lit_step": x,
        "in_shadow_prediction_ratio": float(np.median(ratios)) if ratios else None,
        "delta_v_before_m_s": float(delta_v[:e].sum()),
        "delta_v_in_shadow_m_s": float(delta_v[e:x].sum()),
        "delta_v_after_m_s": float(delta_v[x:].sum()),
        "distance_at_entry_m": float(distance_m[e]),
        "max_distance_in_shadow_m": float(distance_m[e:x].max()),
        "distance_at_exit_m": float(distance_m[x]) if x < len(run.times_s) else None,
        "measurements": int(run.visible.sum()),
        "measurements_in_the_horizon_after_exit": int(run.visible[x : x + N].sum()),
    }


def targets(name: str, result: dict) -> list[tuple[str, bool]]:
    """Issue 18's targets for a case, each (what, met)."""
    checks = []
    if name in ("j2", "eccentric"):
        truth = result["truth"]
        checks += [
            ("no sample inside r_min", truth["samples_inside_r_min"] == 0),
            ("continuous minimum >= r_min - 1 m", truth["continuous_margin_to_r_min_m"] >= -1e3 * CONTINUOUS_DIP_KM),
            (f"status 1 at >= {MIN_CONVERGED_SHARE:.0%} of the steps", truth["converged_share"] >= MIN_CONVERGED_SHARE),
            ("every point seen", not truth["points_never_seen"]),
            (
                "keep_out_margin_km covers the one-step error's inward part near r_min",
                truth["hcw_one_step_inward_error_near_r_min_max_m"] <= truth["keep_out_margin_m"],
            ),
        ]
    if name == "eclipse":
        aware = result["truth"]
        seen, blind = result["look_ahead"]["truth"], result["look_ahead"]["twin"]
        checks += [
            ("every point seen", not aware["points_never_seen"]),
            # Counted where the gates would have let them through: the blind plan, which rides the close orbit
            # through the shadow, loses some; the plan that knows the shadow is coming loses fewer (none, where it
            # spends the shadow where no point would be in view anyway).
            (
                "measurements lost to the shadow counted, fewer knowing the shadow",
                result["twin"]["measurements_lost_to_shadow"] > aware["measurements_lost_to_shadow"],
            ),
            # The prediction's update with weight 0 is the filter's propagation: equal to rounding.
            ("the plan expects no measurement in the shadow", abs(seen["in_shadow_prediction_ratio"] - 1) < 1e-9),
            ("the blind plan counts on measurements there", blind["in_shadow_prediction_ratio"] < 0.5),
            (
                "knowing the shadow, the plan spends less in it",
                seen["delta_v_in_shadow_m_s"] < blind["delta_v_in_shadow_m_s"],
            ),
        ]
    return checks


CASES = {
    "j2": ("j2.yaml", hcw_twin, "hcw_truth"),
    "eccentric": ("eccentric.yaml", hcw_twin, "hcw_truth"),
    "eclipse": ("eclipse.yaml", blind_twin, "blind"),
}


def run_case(name: str, output_dir: Path) -> dict:
    file, make_twin, twin_name = CASES[name]
    scenario = load_scenario(SCENARIOS / file)
    result = {"scenario": file, "twin_name": twin_name}
    runs = {}
    for role, chosen in (("truth", scenario), ("twin", make_twin(scenario))):
        print(f"{name}: {role} ({chosen.plant.model}, {chosen.num_steps} steps)...", file=sys.stderr, flush=True)
        run = run_closed_loop(chosen)
        directory = output_dir / (name if role == "truth" else f"{name}_{twin_name}")
        write_run(run, directory)
        write_figures(run, directory)
        result[role] = outcome(run)
        runs[role] = run
    if name == "eclipse":
        result["look_ahead"] = {role: look_ahead(run) for role, run in runs.items()}
    result["targets"] = [{"target": what, "met": bool(met)} for what, met in targets(name, result)]
    return result


def markdown(results: dict) -> str:
    """The tables of docs/orbital_truth.md: every run's outcome, the shadow's look-ahead, the targets."""
    lines = [
        "| run | truth | steps | samples inside r_min | min at samples [m] | min continuous [m] | status 1 "
        "| -2 at the measured state only | points never seen | delta-v [m/s] | max final tr P_j [km^2] "
        "| max tr P_j, second half's mean [km^2] | one-step HCW error max [mm] | its inward part near r_min [mm] "
        "| delta_r [mm] | lost to shadow |",
        "| --- " * 16 + "|",
    ]
    for name, result in results.items():
        for role in ("truth", "twin"):
            o = result[role]
            label = name if role == "truth" else f"{name} ({result['twin_name']})"
            lines.append(
                f"| {label} | {o['plant_model']} | {o['steps']} | {o['samples_inside_r_min']} "
                f"| {o['min_distance_at_samples_m']:.4f} | {o['min_distance_continuous_m']:.4f} "
                f"| {o['converged_share']:.1%} | {o['infeasible_only_at_the_measured_state']} "
                f"| {o['points_never_seen'] or 'none'} | {o['total_delta_v_m_s']:.2f} "
                f"| {o['max_final_point_trace_km2']:.3g} | {o['late_max_point_trace_mean_km2']:.3g} "
                f"| {1e3 * o['hcw_one_step_position_error_max_m']:.1f} "
                f"| {1e3 * o['hcw_one_step_inward_error_near_r_min_max_m']:.1f} | {o['keep_out_margin_m'] * 1e3:g} "
                f"| {o['measurements_lost_to_shadow']} |"
            )
    traced = [name for name in results if name != "eclipse"]
    if traced:
        points = len(results[traced[0]]["truth"]["final_point_traces_km2"])
        lines += ["", "| run | truth | " + " | ".join(f"tr P_{j} final [km^2]" for j in range(points)) + " |"]
        lines.append("| --- " * (2 + points) + "|")
        for name in traced:
            for role in ("truth", "twin"):
                o = results[name][role]
                label = name if role == "truth" else f"{name} ({results[name]['twin_name']})"
                cells = " | ".join(f"{v:.3g}" for v in o["final_point_traces_km2"])
                lines.append(f"| {label} | {o['plant_model']} | {cells} |")
    if "eclipse" in results:
        aware, blind = results["eclipse"]["look_ahead"]["truth"], results["eclipse"]["look_ahead"]["twin"]
        lines += ["", "| eclipse.yaml | predict_shadow: true | blind (predict_shadow: false) |", "| --- | --- | --- |"]
        for key in aware:
            cells = [f"{v:.4g}" if isinstance(v, float) else str(v) for v in (aware[key], blind[key])]
            lines.append(f"| {key} | " + " | ".join(cells) + " |")
    lines += ["", "| case | target | met |", "| --- | --- | --- |"]
    for name, result in results.items():
        lines += [f"| {name} | {t['target']} | {'yes' if t['met'] else 'NO'} |" for t in result["targets"]]
    return "\n".join(lines) + "\n"


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--output-dir", type=Path, required=True)
    parser.add_argument("--cases", nargs="+", choices=list(CASES), default=list(CASES))
    parser.add_argument(
        "--tables-only", action="store_true", help="rewrite orbital_closed_loop.md from the JSON of an earlier run"
    )
    args = parser.parse_args(argv)
    args.output_dir.mkdir(parents=True, exist_ok=True)
    numbers = args.output_dir / "orbital_closed_loop.json"
    if args.tables_only:
        results = json.loads(numbers.read_text())
        (args.output_dir / "orbital_closed_loop.md").write_text(markdown(results))
    else:
        results = {}
        for name in args.cases:
            results[name] = run_case(name, args.output_dir)
            numbers.write_text(json.dumps(results, indent=1))
            (args.output_dir / "orbital_closed_loop.md").write_text(markdown(results))
    for name, result in results.items():
        for role in ("truth", "twin"):
            o = result[role]
            print(
                f"{name:>9} {role:>5} ({o['plant_model']:>8}): inside {o['samples_inside_r_min']}, "
                f"min {o['min_distance_at_samples_m']:.4f} m (continuous {o['min_distance_continuous_m']:.4f} m), "
                f"status 1 {o['converged_share']:.1%}, never seen {o['points_never_seen']}, "
                f"dv {o['total_delta_v_m_s']:.2f} m/s, max final tr P_j {o['max_final_point_trace_km2']:.3g} km^2, "
                f"one-step err max {o['hcw_one_step_position_error_max_m'] * 1e3:.1f} mm "
                f"(inward near r_min {o['hcw_one_step_inward_error_near_r_min_max_m'] * 1e3:.1f} mm), "
                f"-2 at the measured state only {o['infeasible_only_at_the_measured_state']}, "
                f"lost to shadow {o['measurements_lost_to_shadow']}"
            )
        for role, numbers in result.get("look_ahead", {}).items():
            print(f"{name:>9} {role:>5} look-ahead: " + ", ".join(f"{k} {v}" for k, v in numbers.items()))
        for target in result["targets"]:
            print(f"{name:>9} target: {target['target']}: {'met' if target['met'] else 'MISSED'}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
