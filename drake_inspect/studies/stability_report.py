"""docs/stability.md's evidence sections, rendered from the JSON of their runs (docs/stability_evidence.json).

The sections' text is a function of the numbers, so the doc never holds a number typed by hand; a
test compares the doc with :func:`render_sections` of the JSON kept beside it.
"""

from __future__ import annotations

import re
from pathlib import Path

from drake_inspect.files import replace_text
from drake_inspect.formatting import percent

#: The doc's evidence sections, by the JSON key that holds their numbers.
SECTIONS = {
    "recursive_feasibility": "## Recursive feasibility over the mesh",
    "practical_stability": "## Practical stability",
    "average_performance": "## Average performance",
}


def recursive_feasibility_markdown(study: dict) -> str:
    s = study["summary"]
    uncertified = ", ".join(f"(b = {b:g} km, phi = {phi:g} deg)" for b, phi in s["uncertified_starts"]) or "none"
    return (
        "The per-step certificate (drake_inspect/mpc/certificate.py, in trajectory.csv and summary.json): a step "
        "t_{i-1} -> t_i is certified where the plan followed at t_{i-1}, shifted one step with one zero-thrust step "
        "appended, passes the independent check at t_i (shifted_feasible), and value_decrease = J(i) - J(i-1) + "
        "l_{i-1} <= tail_bound, with l the applied stage cost (eq. 22's k = 0 terms, beta_0' R beta_0 + S tr P) and "
        "tail_bound = S tr Gamma_{N+1|i-1} (+ the soft bound's penalty change): the shifted plan's eq. 22 is, term "
        "by term, J(i-1) - l_{i-1} + tail_bound where the prediction is the filter, and the controller follows "
        "nothing dearer than a passing shifted plan. No terminal cost makes the tail <= 0 (S tr Gamma > 0 at every "
        "stage), so the cost result is practical: the mean stage cost is bounded by the tail's mean (Average "
        "performance below). A step fails the certificate with its shifted plan feasible where the filter's P "
        "exceeds the prediction (hard gates against smooth ones): the theorem's assumption, not the solver, broke "
        "there.\n\n"
        f"Command: `{study['command']}` ({study['grid_note']}). A start is feasible where the first horizon's "
        "plan passes the independent check (mesh.csv's plan_passes: at status 1, or at an iteration-limit stop).\n\n"
        f"Of the {s['mesh_points']} mesh points ({study['scenario']}), {s['feasible_starts']} have a feasible first "
        "horizon; from each, "
        "the closed loop with "
        f"`mpc.terminal_set: {study['terminal_set']}` flew {study['orbits']:g} orbits. "
        f"{s['starts_certified_at_every_step']} of them ({percent(s['starts_certified_at_every_step_share'])}) "
        f"are certified at every step; over all {s['certificate_steps']} steps with a certificate, "
        f"{percent(s['certified_step_share'])} are certified and the shifted plan is feasible at "
        f"{percent(s['shifted_feasible_step_share'])}; status 1 at {percent(s['converged_step_share'])} of the "
        f"solves. The largest value_decrease - tail_bound is {s['max_value_excess']:.3g}; the closest approach "
        f"{1e3 * s['min_distance_samples_km']:.3f} m at the samples and {1e3 * s['min_distance_continuous_km']:.3f} m "
        f"between them (r_min {1e3 * s['min_distance_km']:g} m; between the samples keep-out is a constraint only "
        "with mpc.keep_out_between_samples > 0, which paper.yaml leaves at 0); the largest recovery share "
        f"{percent(s['max_recovery_share'])}. Starts not certified at every step: {uncertified}.\n\n"
        "![recursive feasibility](stability_recursive_feasibility.png)\n"
    )


def practical_stability_markdown(study: dict) -> str:
    r = study["result"]
    lines = [
        f"Command: `{study['command']}`.\n",
        f"The optimal steady regime is the circular NMT of radius rho* = {1e3 * r['regime_radius_km']:g} m with "
        f"tr P* = {r['regime_covariance_trace_km2']:.4g} km^2 (drake_inspect/studies/practical_stability.py derives "
        "it: every motion with |r| >= rho* has v >= v(rho*) at every instant, so, the Kalman map being "
        "order-preserving, its covariance is no smaller than the one this orbit's constant v converges to, "
        "and the orbit needs no thrust; its mean stage cost S tr P* is the least of any admissible motion); "
        "d is the distance of (x, log tr P) to it (positions per rho*, velocities per n rho*), with "
        f"`mpc.terminal_set: {study['terminal_set']}` on {study['scenario']}.\n",
        "| N | orbits | max d, last orbit | final d | final range [m] | certified | recovery | median solve [ms] |",
        "| --- | --- | --- | --- | --- | --- | --- | --- |",
    ]
    for N, h in r["horizons"].items():
        lines.append(
            f"| {N} | {h['orbits']:g} | {h['last_orbit_max_distance']:.3g} | {h['final_distance']:.3g} | "
            f"{1e3 * h['final_range_km']:.2f} | {percent(h['certified_share'])} | {percent(h['recovery_share'])} | "
            f"{1e3 * h['solve_time_median_s']:.1f} |"
        )
    shorter = any(h["orbits"] < 1 for h in r["horizons"].values())
    lines.append(
        "\n"
        + ("The last orbit's d is over the whole run where it is shorter than an orbit. " if shorter else "")
        + "A step not certified "
        "follows a recovery step (no fallback passes): from the start at 1 km a short horizon cannot reach the "
        "set at once, and where the first solve fails the next step's shifted plan is recovery's, which the set "
        "does not bind.\n\n![practical stability](stability_practical.png)\n"
    )
    return "\n".join(lines)


def average_performance_markdown(study: dict) -> str:
    r = study["result"]
    # None where the run is no longer than an orbit (practical_stability.average_performance).
    after = r["mean_stage_cost_after_first_orbit"]
    after = "n/a" if after is None else f"{after:.6g}"
    return (
        f"Command: `{study['command']}` ({r['orbits']:g} orbits, {r['steps']} steps, "
        f"`mpc.terminal_set: {study['terminal_set']}` on {study['scenario']}).\n\n"
        "| mean stage cost | value |\n| --- | --- |\n"
        f"| closed loop, every step | {r['mean_stage_cost']:.6g} |\n"
        f"| closed loop, after the first orbit | {after} |\n"
        f"| closed loop, last orbit | {r['last_orbit_mean_stage_cost']:.6g} |\n"
        f"| terminal orbit (periodic) | {r['terminal_orbit_mean_stage_cost']:.6g} |\n"
        f"| optimal steady regime S tr P* | {r['regime_stage_cost']:.6g} |\n"
        f"| the certificate's bound, (J(0) + sum tail_bound) / M | {r['certificate_bound_on_mean']:.6g} |\n\n"
        f"Certified at {percent(r['certified_share'])} of the steps.\n\n"
        "![average performance](stability_average.png)\n"
    )


RENDERERS = {
    "recursive_feasibility": recursive_feasibility_markdown,
    "practical_stability": practical_stability_markdown,
    "average_performance": average_performance_markdown,
}


def render_sections(evidence: dict) -> dict[str, str]:
    """Each section's body (after its heading, stripped) for the studies ``evidence`` holds."""
    return {key: RENDERERS[key](evidence[key]).strip() for key in SECTIONS if key in evidence}


def section_bodies(text: str) -> dict[str, str]:
    """The body of each evidence section in the doc's ``text`` (after its heading, up to the next), stripped."""
    bodies = {}
    for key, heading in SECTIONS.items():
        match = re.search(rf"^{re.escape(heading)}\n\n(.*?)(?=^## |\Z)", text, flags=re.S | re.M)
        if match is not None:
            bodies[key] = match.group(1).strip()
    return bodies


def update_doc(path: Path, evidence: dict) -> None:
    """Replaces each evidence section's body in the doc at ``path`` with its rendering (a heading must exist)."""
    text = Path(path).read_text()
    for key, body in render_sections(evidence).items():
        heading = SECTIONS[key]
        pattern = rf"^{re.escape(heading)}\n(.*?)(?=^## |\Z)"
        if not re.search(pattern, text, flags=re.S | re.M):
            raise ValueError(f"{path}: no heading {heading!r}")
        replacement = f"{heading}\n\n{body}\n\n"
        text = re.sub(pattern, lambda _, new=replacement: new, text, count=1, flags=re.S | re.M)
    replace_text(path, text)
