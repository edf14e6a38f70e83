"""Coverage study (issue 17, item 1): face points on camera.yaml, every point seen, and what it costs.

Each case is the closed loop of one scenario of ``sims/scenarios`` (with the mpc fields the case
names replaced), written into ``<output>/<case>/`` by the sim's writer (trajectory.csv, points.csv,
summary.json).  A case whose summary.json holds the case's scenario is read back, not run again (a
98-point run takes minutes): every number of the rows comes from those files.

Besides the runs: the one-step prediction that explains the plain runs, an out-of-sight +z face
point under the camera's noise by both smooth updates (:func:`phantom_information`); the plain run's
plans solved again from its files (:func:`plan_probe`); and solve times at equal load
(:func:`paired_solve_times`).  :func:`~drake_inspect.studies.coverage_report.coverage_markdown`
renders docs/coverage.md from the study's JSON (docs/coverage.json): no number typed by hand.
"""

from __future__ import annotations

import csv
import dataclasses
import json
import math
from pathlib import Path

import numpy as np

from drake_inspect.dynamics.params import PlantParams
from drake_inspect.estimation.kalman import predict, smooth_update_gain
from drake_inspect.files import staged_outputs
from drake_inspect.scenario import Scenario, load_scenario
from drake_inspect.sensing.model import MeasurementModel
from drake_inspect.sim.closed_loop import run_closed_loop
from drake_inspect.sim.outputs import ORBITAL_RUN_FILES, RUN_FILES, read_states_and_covariances, write_run

#: Issue 17's targets: every point seen within this many orbits ...
SEEN_WITHIN_ORBITS = 2.0
#: ... and the largest final per-point trace within this factor of the corners' run.
TRACE_FACTOR = 10.0


@dataclasses.dataclass(frozen=True)
class CoverageCase:
    """One closed loop of the study."""

    name: str  # the case's directory under the output directory
    scenario_file: str  # a file of sims/scenarios
    # Fields of the file's mpc section replaced, (name, value) pairs; () runs the file as shipped.
    mpc: tuple[tuple[str, object], ...]


#: The reference (the corners), and each face-point scenario without the mechanism, as shipped and without
#: the seek (what the seek adds to the update).
CASES = (
    CoverageCase("corners", "camera.yaml", ()),
    CoverageCase("faces_26_weighted", "camera_faces_26.yaml", (("visibility_update", "weighted"),)),
    CoverageCase("faces_26", "camera_faces_26.yaml", ()),
    CoverageCase("faces_26_no_seek", "camera_faces_26.yaml", (("seek_hidden_points", False),)),
    CoverageCase("faces_98_weighted", "camera_faces_98.yaml", (("visibility_update", "weighted"),)),
    CoverageCase("faces_98", "camera_faces_98.yaml", ()),
    CoverageCase("faces_98_no_seek", "camera_faces_98.yaml", (("seek_hidden_points", False),)),
)


def case_scenario(case: CoverageCase, scenarios_dir: str | Path) -> Scenario:
    """The scenario of ``case``: its file with the case's mpc fields replaced, validated."""
    scenario = load_scenario(Path(scenarios_dir) / case.scenario_file)
    scenario.mpc = dataclasses.replace(scenario.mpc, **dict(case.mpc))
    scenario.validate()
    return scenario


@dataclasses.dataclass
class CoverageRow:
    """What one case's run files say about coverage and its cost."""

    name: str
    scenario_file: str
    visibility_update: str  # the run's mpc.visibility_update
    seek_hidden_points: bool  # the run's mpc.seek_hidden_points
    num_points: int  # a
    steps: int  # MPC steps
    orbits: float  # t_f in orbital periods
    orbital_period_s: float  # T = 2 pi / n, s
    points_never_seen: list[int]  # points no posterior absorbed a measurement of
    all_seen_s: float | None  # s: the first t_i by which every point had been measured once (None: never)
    max_final_point_trace_km2: float  # max_j tr P_j(t_M-1), km^2
    final_covariance_trace_km2: float  # tr P(t_M-1), km^2
    terminal_covariance_trace_km2: float  # Gamma_f, km^2
    total_delta_v_m_s: float  # of |F|_2, m/s
    delta_v_per_orbit_m_s: float  # m/s per orbit
    solve_time_median_s: float  # per step (both solves where the seek starts a second one), s
    solve_time_max_s: float  # s
    solve_time_total_s: float  # s, summed over the steps
    steps_converged: int  # steps of solver status 1
    plans_not_solved: int  # steps that followed a fallback, recovery or last-resort plan
    min_distance_continuous_km: float  # km
    # deg: the agent's elevation above the orbit plane, asin(z / |r|), lowest and highest over the samples.
    min_elevation_deg: float
    max_elevation_deg: float
    safety_failures: list[str]  # the sim's exit code 3 if any
    inspection_failures: list[str]  # the sim's exit code 5 if any (and no safety failure)
    wall_time_s: float  # the run's simulation wall time, s


def read_row(case: CoverageCase, directory: str | Path) -> CoverageRow:
    """The row of ``case`` from its run's summary.json, points.csv and trajectory.csv in ``directory``."""
    directory = Path(directory)
    summary = json.loads((directory / "summary.json").read_text())
    scenario = summary["scenario"]
    with open(directory / "points.csv", newline="") as stream:
        points = [(float(r["t_s"]), int(r["point"]), int(r["visible"])) for r in csv.DictReader(stream)]
    with open(directory / "trajectory.csv", newline="") as stream:
        trajectory = list(csv.DictReader(stream))
    num_points = 1 + max(point for _, point, _ in points)
    first_seen = {}
    for time_s, point, visible in points:
        if visible and point not in first_seen:
            first_seen[point] = time_s
    period_s = PlantParams(**scenario["plant"]).orbital_period_s
    orbits = summary["duration_s"] / period_s
    elevations = [
        math.degrees(math.asin(float(row["r_z_km"]) / math.hypot(*(float(row[f"r_{a}_km"]) for a in "xyz"))))
        for row in trajectory
    ]
    not_solved = sum(count for source, count in summary["plan_source_counts"].items() if source != "solved")
    return CoverageRow(
        name=case.name,
        scenario_file=case.scenario_file,
        visibility_update=scenario["mpc"]["visibility_update"],
        seek_hidden_points=scenario["mpc"]["seek_hidden_points"],
        num_points=num_points,
        steps=summary["steps"],
        orbits=orbits,
        orbital_period_s=period_s,
        points_never_seen=summary["points_never_seen"],
        all_seen_s=max(first_seen.values()) if len(first_seen) == num_points else None,
        max_final_point_trace_km2=summary["max_final_point_trace_km2"],
        final_covariance_trace_km2=summary["final_covariance_trace_km2"],
        terminal_covariance_trace_km2=scenario["mpc"]["terminal_covariance_trace_km2"],
        total_delta_v_m_s=summary["total_delta_v_m_s"],
        delta_v_per_orbit_m_s=summary["total_delta_v_m_s"] / orbits,
        solve_time_median_s=summary["solve_time_median_s"],
        solve_time_max_s=summary["solve_time_max_s"],
        solve_time_total_s=sum(float(row["solve_time_s"]) for row in trajectory),
        steps_converged=summary["solver_status_counts"]["CONVERGED"],
        plans_not_solved=not_solved,
        min_distance_continuous_km=summary["min_distance_continuous_km"],
        min_elevation_deg=min(elevations),
        max_elevation_deg=max(elevations),
        safety_failures=summary["safety_failures"],
        inspection_failures=summary["inspection_failures"],
        wall_time_s=summary["wall_time_s"],
    )


def _same(stored, wanted) -> bool:
    # A stored scenario is the case's where every number agrees to 1e-12 (--orbits 2 gives 2 up to an ulp).
    if isinstance(wanted, dict):
        return (
            isinstance(stored, dict)
            and stored.keys() == wanted.keys()
            and all(_same(stored[k], wanted[k]) for k in wanted)
        )
    if isinstance(wanted, list):
        return isinstance(stored, list) and len(stored) == len(wanted) and all(map(_same, stored, wanted))
    if isinstance(wanted, float) and isinstance(stored, int | float):
        return math.isclose(stored, wanted, rel_tol=1e-12, abs_tol=0.0)
    return stored == wanted


def run_case(case: CoverageCase, scenarios_dir: str | Path, output_dir: str | Path) -> CoverageRow:
    """The row of ``case``: read from ``<output_dir>/<case>/`` where that run is of the case's scenario, else run."""
    scenario = case_scenario(case, scenarios_dir)
    directory = Path(output_dir) / case.name
    summary = directory / "summary.json"
    if not (summary.is_file() and _same(json.loads(summary.read_text())["scenario"], dataclasses.asdict(scenario))):
        # Staged, as sims/inspection_diagram.py writes a run: a killed run leaves no summary.json beside cut
        # CSVs that the next call would take for a finished case, and two processes cannot share the directory.
        with staged_outputs(directory, RUN_FILES + ORBITAL_RUN_FILES) as staging:
            write_run(run_closed_loop(scenario), staging)
    return read_row(case, directory)


def phantom_information(scenario: Scenario) -> dict:
    """One step of the MPC's prediction for the +z face points seen from r_min in the orbit plane.

    The agent at (0, -r_min, 0) km at t = 0 (on the circle about which the plain runs fly), each point at
    its prior P(t_0) + W: the largest smooth weight gamma_j, the smallest eigenvalue of V_j (the
    cross-range variance) and the largest tr P+ by the "weighted" and the "expected" update (km^2).
    """
    model = MeasurementModel.from_scenario(scenario)
    mpc = scenario.mpc
    position = np.array([0.0, -mpc.min_distance_km, 0.0])
    points = model.target.points_km(0.0)
    top = np.flatnonzero(np.isclose(points[:, 2], 0.5 * scenario.sensor.cube_side_length_km))
    gamma = model.visibility_weight(position, 0.0, mpc.smoothing)[top]
    noise = model.noise_covariance(position, points)[top]
    prior = predict(np.asarray(scenario.estimator.initial_covariance_km2, float), scenario.estimator.process_noise_km2)
    priors = np.broadcast_to(prior, noise.shape)
    traces = {
        update: float(np.trace(smooth_update_gain(priors, noise, gamma, update)[0], axis1=1, axis2=2).max())
        for update in ("weighted", "expected")
    }
    return {
        "agent_position_km": position.tolist(),
        "num_top_points": int(top.size),
        "max_weight": float(gamma.max()),
        "cross_range_variance_km2": float(np.linalg.eigvalsh(noise).min()),
        "prior_trace_km2": float(np.trace(prior)),
        "weighted_posterior_trace_km2": traces["weighted"],
        "expected_posterior_trace_km2": traces["expected"],
    }


#: Steps of the weighted runs whose plans :func:`plan_probe` solves again.
PROBE_STEPS = (30, 60, 90, 120, 150, 180)
#: A point still this uncertain (tr P_j, km^2) at a step has not been measured yet: it is "unseen".
UNSEEN_TRACE_KM2 = 1e-3


def plan_probe(scenario: Scenario, directory: str | Path, steps=PROBE_STEPS) -> list[dict]:
    """The plans of a run made again from its files: what they predict for the unseen points, and when they
    bring one into sight.

    At each step i, the program's first solve from the run's x(t_i) and P(t_i) (zero-thrust guess); for the
    points not measured yet (tr P_j > :data:`UNSEEN_TRACE_KM2`): their largest predicted tr Gamma_1,j at the
    first stage (km^2), the first stage at which the hard gates pass one of them (None: no stage), and
    whether the seek would start a second solve.
    """
    # The solver stack is imported only where a probe runs (reading rows needs none of it).
    from drake_inspect.mpc.guesses import PlanGuesses
    from drake_inspect.mpc.program import InspectionMpcProgram

    # The first solve alone (the seek off), and the seek's test on its plan.
    program = InspectionMpcProgram.from_scenario(
        dataclasses.replace(scenario, mpc=dataclasses.replace(scenario.mpc, seek_hidden_points=False))
    )
    horizon = program.prediction.horizon
    seeking = dataclasses.replace(program.params, seek_hidden_points=True)
    seek = PlanGuesses(program.dynamics_matrices, program.model, seeking, scenario.time_step_s, horizon).seek
    times, states, covariances = read_states_and_covariances(directory)
    probes = []
    for step in steps:
        time_s, state, blocks = float(times[step]), states[step], covariances[step]
        plan = program.solve(state, blocks, None, time_s).plan
        unseen = np.flatnonzero(np.trace(blocks, axis1=1, axis2=2) > UNSEEN_TRACE_KM2)
        horizon.set_start(time_s, blocks)
        predicted = np.trace(horizon.evaluate(plan.states[1:, :3]).blocks[1, unseen], axis1=1, axis2=2)
        in_sight = [
            k
            for k in range(1, len(plan.states))
            if program.model.visible(plan.states[k, :3], time_s + k * scenario.time_step_s)[unseen].any()
        ]
        probes.append(
            {
                "step": step,
                "unseen_points": int(unseen.size),
                "unseen_prior_trace_min_km2": float(np.trace(blocks[unseen], axis1=1, axis2=2).min()),
                "first_stage_predicted_trace_max_km2": float(predicted.max()),
                "first_stage_in_sight": in_sight[0] if in_sight else None,
                "seek_due": seek(state, blocks, plan) is not None,
            }
        )
    return probes


#: Steps per case that :func:`paired_solve_times` solves again.
TIMED_SAMPLES = 8


def paired_solve_times(
    scenarios_dir: str | Path,
    output_dir: str | Path,
    samples: int = TIMED_SAMPLES,
    cases: tuple[CoverageCase, ...] = CASES,
) -> dict:
    """Solve times at equal load: each case's program solves again at ``samples`` steps spread over its run.

    The runs' own solve times depend on what else the machine ran meanwhile; here the cases take turns,
    one solve each per round, from the run's x(t_i) and P(t_i) (zero-thrust guess, the seek as in the
    run).  Per case: the steps, the median solve time (s, both solves where the seek starts a second) and
    the median iterations.
    """
    from drake_inspect.mpc.program import InspectionMpcProgram  # the solver stack only where timing runs

    programs, steps, inputs = {}, {}, {}
    for case in cases:
        programs[case.name] = InspectionMpcProgram.from_scenario(case_scenario(case, scenarios_dir))
        inputs[case.name] = read_states_and_covariances(Path(output_dir) / case.name)
        count = len(inputs[case.name][0])
        steps[case.name] = [int(round(i)) for i in np.linspace(1, count - 1, samples)]
    times = {name: [] for name in programs}
    iterations = {name: [] for name in programs}
    for sample in range(samples):
        for name, program in programs.items():
            step = steps[name][sample]
            run_times, states, covariances = inputs[name]
            time_s, state, blocks = float(run_times[step]), states[step], covariances[step]
            solution = program.solve(state, blocks, None, time_s)
            times[name].append(solution.solve_time_s)
            iterations[name].append(solution.iterations)
    return {
        name: {
            "steps": steps[name],
            "solve_time_median_s": float(np.median(times[name])),
            "iterations_median": float(np.median(iterations[name])),
        }
        for name in programs
    }


def coverage_study(scenarios_dir: str | Path, output_dir: str | Path, command: str = "", on_case=None) -> dict:
    """Every case of :data:`CASES` (run or read back), the phantom step, the probe and the paired solve
    times: the study's JSON."""
    rows = []
    for case in CASES:
        rows.append(dataclasses.asdict(run_case(case, scenarios_dir, output_dir)))
        if on_case is not None:
            on_case(rows[-1])
    probe = {}
    for case in CASES:
        if dict(case.mpc).get("visibility_update") == "weighted":
            probe[case.name] = plan_probe(case_scenario(case, scenarios_dir), Path(output_dir) / case.name)
    plain = next(case for case in CASES if case.name == "faces_26_weighted")
    scenario = case_scenario(plain, scenarios_dir)
    timing = paired_solve_times(scenarios_dir, output_dir)
    return {
        "command": command,
        "cases": rows,
        "phantom_scenario_file": plain.scenario_file,
        "phantom": phantom_information(scenario),
        "probe": probe,
        "paired_solve_times": timing,
    }
