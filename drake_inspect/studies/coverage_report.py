"""docs/coverage.md from the coverage study's JSON (:mod:`~drake_inspect.studies.coverage`): every number from it."""

from __future__ import annotations

import json
from pathlib import Path

from drake_inspect.files import replace_text, write_json
from drake_inspect.sim.closed_loop import MAX_TERMINAL_COVARIANCE_MISS
from drake_inspect.studies.coverage import SEEN_WITHIN_ORBITS, TRACE_FACTOR


def _outcome(row: dict) -> str:
    if row["safety_failures"]:
        return "unsafe (3)"
    return "inspection missed (5)" if row["inspection_failures"] else "done (0)"


def _seen(row: dict, period_s: float) -> str:
    if row["all_seen_s"] is None:
        return f"never ({len(row['points_never_seen'])} unseen)"
    return f"{row['all_seen_s']:.0f} s ({row['all_seen_s'] / period_s:.2f} T)"


def _percent(value: float, reference: float) -> str:
    return f"{100 * (value / reference - 1):+.0f}%"


def _verdict(count: int, shipped: dict, plain: dict, corners: dict, period_s: float) -> str:
    ratio = shipped["max_final_point_trace_km2"] / corners["max_final_point_trace_km2"]
    seen = shipped["all_seen_s"] is not None and shipped["all_seen_s"] <= SEEN_WITHIN_ORBITS * period_s
    outcome = _outcome(shipped)
    why = "; ".join(shipped["safety_failures"] + shipped["inspection_failures"])
    return (
        f"* {count} points: every point seen within {SEEN_WITHIN_ORBITS:g} orbits: {'met' if seen else 'missed'} "
        f"({_seen(shipped, period_s)}; the weighted run: {_seen(plain, period_s)}).  Largest final per-point trace "
        f"{shipped['max_final_point_trace_km2']:.3g} km^2, {ratio:.3g} times the corners' "
        f"{corners['max_final_point_trace_km2']:.3g}: {'met' if ratio <= TRACE_FACTOR else 'missed'} (target "
        f"{TRACE_FACTOR:g}).  Outcome {outcome}" + (f": {why}." if why else ".")
    )


def _cost(count: int, study: dict) -> str:
    rows = {row["name"]: row for row in study["cases"]}
    timing = study["paired_solve_times"]
    names = (f"faces_{count}", "corners", f"faces_{count}_weighted")
    dv, dv_corners, dv_plain = (rows[name]["delta_v_per_orbit_m_s"] for name in names)
    median, median_corners, median_plain = (1e3 * timing[name]["solve_time_median_s"] for name in names)
    its, its_corners, its_plain = (timing[name]["iterations_median"] for name in names)
    return (
        f"* {count} points: delta-v {dv:.1f} m/s per orbit against {dv_corners:.1f} for the corners "
        f"({_percent(dv, dv_corners)}) and {dv_plain:.1f} weighted ({_percent(dv, dv_plain)}).  Paired solves: "
        f"median {median:.0f} ms against {median_corners:.0f} for the corners ({median / median_corners:.2g} times) "
        f"and {median_plain:.0f} weighted ({median / median_plain:.2g} times); median iterations {its:g} against "
        f"{its_corners:g} and {its_plain:g}."
    )


def _seek_cost(count: int, study: dict, period_s: float) -> str:
    rows = {row["name"]: row for row in study["cases"]}
    timing = study["paired_solve_times"]
    names = (f"faces_{count}", f"faces_{count}_no_seek")
    on, off = (rows[name] for name in names)
    ms_on, ms_off = (1e3 * timing[name]["solve_time_median_s"] for name in names)
    return (
        f"* The seek, at {count} points: without it every point is seen by {_seen(off, period_s)} (with it "
        f"{_seen(on, period_s)}), the largest final per-point trace is {off['max_final_point_trace_km2']:.3g} km^2 "
        f"({on['max_final_point_trace_km2']:.3g}), the delta-v {off['delta_v_per_orbit_m_s']:.1f} m/s per orbit "
        f"({on['delta_v_per_orbit_m_s']:.1f}) and the paired median solve {ms_off:.0f} ms ({ms_on:.0f}); outcome "
        f"{_outcome(off)} ({_outcome(on)})."
    )


def _span(values: list) -> str:
    return f"{min(values)}" if min(values) == max(values) else f"{min(values)} to {max(values)}"


def _probe_lines(study: dict) -> list[str]:
    lines = [
        "| run | steps re-solved | unseen points | their tr P (least) [km^2] | predicted tr Gamma_1,j (largest) "
        "[km^2] | first stage with one in sight | seek due |",
        "| --- | --- | --- | --- | --- | --- | --- |",
    ]
    for name, probe in study["probe"].items():
        stages = [p["first_stage_in_sight"] for p in probe if p["first_stage_in_sight"] is not None]
        never = len(probe) - len(stages)
        sight = f"{min(stages)} to {max(stages)}" if stages else "none"
        lines.append(
            f"| {name} | {', '.join(str(p['step']) for p in probe)} | "
            f"{_span([p['unseen_points'] for p in probe])} | "
            f"{min(p['unseen_prior_trace_min_km2'] for p in probe):.3g} | "
            f"{max(p['first_stage_predicted_trace_max_km2'] for p in probe):.3g} | "
            f"{sight}{f' ({never} plans none)' if never and stages else ''} | "
            f"{sum(p['seek_due'] for p in probe)} of {len(probe)} |"
        )
    return lines


def coverage_markdown(study: dict) -> str:
    """The page: why the plain face-point runs miss faces, the setting that fixes it, the runs and the cost."""
    rows = {row["name"]: row for row in study["cases"]}
    corners = rows["corners"]
    period_s = corners["orbital_period_s"]
    phantom = study["phantom"]
    seek_due = sum(p["seek_due"] for probe in study["probe"].values() for p in probe)
    probes = sum(len(probe) for probe in study["probe"].values())
    sights = [p["first_stage_in_sight"] for probe in study["probe"].values() for p in probe]
    first_sight = min((stage for stage in sights if stage is not None), default=0)
    lines = [
        "# Coverage: every face point inspected",
        "",
        "<!-- Generated by sims/coverage_study.py from docs/coverage.json (kept beside this file);",
        "     tests/test_coverage.py checks the page against it. -->",
        "",
        "`camera.yaml` with `target: {points: face_points}`: each point has one face, and a point on the +z or",
        "-z face passes the 60 deg emission gate only from more than 30 deg above or below the orbit plane.",
        "With camera.yaml's update (`weighted`) the face-point runs leave points never measured: "
        + "; ".join(
            f"{len(row['points_never_seen'])} of {row['num_points']} (the agent between "
            f"{row['min_elevation_deg']:.0f} and {row['max_elevation_deg']:.0f} deg of elevation)"
            for row in (rows["faces_26_weighted"], rows["faces_98_weighted"])
        )
        + ".",
        f"Issue 17 asks for every point seen within {SEEN_WITHIN_ORBITS:g} orbits and a final largest per-point",
        f"trace within {TRACE_FACTOR:g} times the corners'.",
        "",
        f"Command: `{study['command']}`" if study["command"] else "Command: `python sims/coverage_study.py`",
        "",
        "## Why the weighted runs leave points unseen",
        "",
        "The plans re-solved from the weighted runs' own state and covariance (first solve, zero-thrust guess)",
        *(
            [
                "predict the unseen points nearly measured at their first stage, where none of them is in sight",
                "(hard gates), and bring one into sight only some stages later.  The loop flies the first stage, and",
                "the next plan again puts the view a few stages ahead, so the agent never gets there.",
            ]
            if first_sight > 1
            else ["predict the unseen points nearly measured at their first stage (the table)."]
        ),
        "",
        *_probe_lines(study),
        "",
        "The first stage's credit is the smooth update's.  From r_min in the orbit plane, the "
        f"{phantom['num_top_points']} +z points",
        f"of `{study['phantom_scenario_file']}` have smooth weights gamma <= {phantom['max_weight']:.2g} (the hard "
        "gate hides them), and the",
        f"camera's cross-range variance there is {phantom['cross_range_variance_km2']:.3g} km^2.  One step of the "
        "prediction from the prior",
        f"(tr P- = {phantom['prior_trace_km2']:.4g} km^2):",
        "",
        "| `mpc.visibility_update` | tr P+ of a +z point [km^2] | share of the prior left |",
        "| --- | --- | --- |",
    ]
    for update in ("weighted", "expected"):
        trace = phantom[f"{update}_posterior_trace_km2"]
        lines.append(f"| {update} | {trace:.3g} | {trace / phantom['prior_trace_km2']:.3g} |")
    lines += [
        "",
        '"weighted" is the Kalman update with V / gamma: its information gamma / V has no bound as V shrinks, so a',
        "point out of sight is predicted nearly measured wherever the camera is close.  Seeing it now rather",
        "than a few stages on is then worth little to the plan.  `mpc.seek_hidden_points` starts a second solve",
        "only for a point no stage of the plan sees (gamma < 1e-2 throughout); these plans do see one later, so",
        f'it is not due ({seek_due} of {probes} plans above).  "expected" (the expected posterior of a',
        "measurement taken with probability gamma) removes at most the share gamma of P-: an unseen point stays",
        "uncertain in the prediction until the plan really brings it into sight, so each stage spent elsewhere",
        "costs its whole trace.",
        "",
        "## The mechanism",
        "",
        "`sims/scenarios/camera_faces_26.yaml` and `camera_faces_98.yaml`: camera.yaml's sensor and MPC with the",
        "face points, `mpc.visibility_update: expected`, and Gamma_f = camera.yaml's 5e-6 km^2 times a / 8, the",
        "same per-point share of the bound on the summed trace (eq. 33).  Two orbits each.  No new program term:",
        "the prediction's update is an existing option, and with it the inspection cost itself pulls the plan",
        'out of the plane (the seek stays on).  The "_weighted" cases are the same files with camera.yaml\'s',
        'update: the mechanism off; the "_no_seek" cases are the same files without the seek.',
        "",
        "| case | points | update | seek | Gamma_f [km^2] | all seen by | max final tr P_j [km^2] | x corners | "
        "final tr P / Gamma_f | elevation [deg] | delta-v [m/s per orbit] | solve median / max [ms] | status 1 | "
        "outcome |",
        "| --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- |",
    ]
    for row in study["cases"]:
        ratio = row["max_final_point_trace_km2"] / corners["max_final_point_trace_km2"]
        lines.append(
            f"| {row['name']} | {row['num_points']} | {row['visibility_update']} | "
            f"{'on' if row['seek_hidden_points'] else 'off'} | "
            f"{row['terminal_covariance_trace_km2']:.4g} | {_seen(row, period_s)} | "
            f"{row['max_final_point_trace_km2']:.3g} | {ratio:.3g} | "
            f"{row['final_covariance_trace_km2'] / row['terminal_covariance_trace_km2']:.3g} | "
            f"{row['min_elevation_deg']:.0f} to {row['max_elevation_deg']:.0f} | "
            f"{row['delta_v_per_orbit_m_s']:.1f} | {1e3 * row['solve_time_median_s']:.0f} / "
            f"{1e3 * row['solve_time_max_s']:.0f} | {row['steps_converged']}/{row['steps']} | {_outcome(row)} |"
        )
    lines += ["", "## Against the targets", ""]
    for count in (26, 98):
        lines.append(_verdict(count, rows[f"faces_{count}"], rows[f"faces_{count}_weighted"], corners, period_s))
    ends = [
        row["final_covariance_trace_km2"] / row["terminal_covariance_trace_km2"]
        for row in study["cases"]
        if row["visibility_update"] == "expected"
    ]
    misses = ", ".join(
        f"{row['final_covariance_trace_km2'] / row['terminal_covariance_trace_km2']:.3g} ({row['name']})"
        for row in study["cases"]
        if row["visibility_update"] == "expected" or row["name"] == "corners"
    )
    lines += [
        "",
        "The sim's own inspection test (exit code 5) also bounds the summed final trace, tr P <= "
        f"{MAX_TERMINAL_COVARIANCE_MISS:g} Gamma_f.  No",
        f"run meets Gamma_f itself: the final tr P / Gamma_f is {misses}.  A face point is",
        "measured only while its one face looks at the agent (a corner through any of its three), so at any step",
        "most face points go unmeasured and each grows by 3 w (W = w I): the per-point share of Gamma_f that",
        "camera_faces_*.yaml keep is the corners' requirement, and what one camera can hold on a face point is",
        "further from it.  The expected-update face-point runs end at "
        f"{min(ends):.3g} to {max(ends):.3g} times Gamma_f,",
        f"{sum(end <= MAX_TERMINAL_COVARIANCE_MISS for end in ends)} of {len(ends)} within the test's factor of "
        f"{MAX_TERMINAL_COVARIANCE_MISS:g}.",
    ]
    samples = len(next(iter(study["paired_solve_times"].values()))["steps"])
    lines += [
        "",
        "## What it costs",
        "",
        "The runs' own solve times (the table) depend on what else the shared 2-core machine ran meanwhile.",
        f"The paired solves are fairer: each case's program solves again at {samples} steps spread over its run,",
        "from the run's state and covariance, the cases taking turns one solve each (the seek as in the run).",
        "",
    ]
    for count in (26, 98):
        lines.append(_cost(count, study))
    for count in (26, 98):
        lines.append(_seek_cost(count, study, period_s))
    lines += [
        "",
        "Solve times include the seek's second solve where it starts one.  The delta-v is of |F|_2 over the",
        "run (the 26- and 98-point runs fly two orbits, the corners' one), per orbit.",
        "",
    ]
    return "\n".join(lines)


def write_study(study: dict, docs_dir: str | Path) -> list[Path]:
    """coverage.json (strict JSON) and coverage.md, its rendering, in ``docs_dir``."""
    docs_dir = Path(docs_dir)
    docs_dir.mkdir(parents=True, exist_ok=True)
    write_json(docs_dir / "coverage.json", study)
    page = coverage_markdown(json.loads((docs_dir / "coverage.json").read_text()))
    replace_text(docs_dir / "coverage.md", page)
    return [docs_dir / "coverage.json", docs_dir / "coverage.md"]
