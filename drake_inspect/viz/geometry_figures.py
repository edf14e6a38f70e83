"""The figures of a run's measurement geometry: visibility, per-point traces, the faces inspected, viewing directions.

Each plot returns the data it drew (tests check it against the gates and the run).
"""

from __future__ import annotations

from pathlib import Path

import matplotlib
import matplotlib.pyplot as plt
import numpy as np
from mpl_toolkits.mplot3d.art3d import Poly3DCollection

from drake_inspect.estimation.kalman import block_traces
from drake_inspect.sensing.model import MeasurementModel
from drake_inspect.viz.figure_style import lvlh_axes, save
from drake_inspect.viz.orbit_figures import shade_shadow

#: The cube's 6 outward normals, body frame: +x, +y, +z, -x, -y, -z.
CUBE_NORMALS = np.vstack([np.eye(3), -np.eye(3)])
FACE_NAMES = ("+x", "+y", "+z", "-x", "-y", "-z")
#: visibility.png is at most this tall, inches (at 98 points one row per point is 1 mm).
MAX_VISIBILITY_HEIGHT_IN = 7.0
#: point_traces.png draws one line per point up to this many points; beyond, bands and the worst points named.
MAX_POINT_LINES = 8
#: How many of the worst points point_traces.png names beyond MAX_POINT_LINES.
NAMED_WORST_POINTS = 5


def face_inspection_shares(run) -> np.ndarray:
    """Per face of the cube (:data:`CUBE_NORMALS`), the share of the steps t_1.. at which the filter absorbed a
    measurement of a point on that face taken through that face: (6,), in [0, 1].

    A point is credited to the face it passed its gates on (self-occlusion, illumination, with the field of
    view and sun exclusion), not to every face it lies on: a corner seen through +x does not inspect +z.
    """
    model = MeasurementModel.from_scenario(run.scenario)
    normals = model.target.body_normals  # (a, F, 3)
    on_face = np.einsum("jfa,na->jfn", normals, CUBE_NORMALS) > 0.5  # (a, F, 6): point j's face f is cube face n
    steps = range(1, len(run.times_s))
    inspected = np.zeros((len(steps), 6), dtype=bool)
    for row, i in enumerate(steps):
        through = model.visible_through_faces(run.states[i, :3], run.times_s[i]) & (run.visible[i][:, None] > 0.5)
        inspected[row] = np.einsum("jf,jfn->n", through.astype(int), on_face.astype(int)) > 0
    return inspected.mean(axis=0) if len(steps) else np.zeros(6)


def plot_visibility(run, path: Path) -> np.ndarray:
    """Which point the filter absorbed a measurement of at each t_i; returns the (M, a) flags drawn."""
    points = run.visible.shape[1]
    height = min(0.4 * points + 1.5, MAX_VISIBILITY_HEIGHT_IN)
    fig, ax = plt.subplots(figsize=(9, height))
    dt = run.scenario.time_step_s
    extent = (run.times_s[0] - dt / 2, run.times_s[-1] + dt / 2, points - 0.5, -0.5)
    ax.imshow(run.visible.T, aspect="auto", cmap="Greens", vmin=0, vmax=1, extent=extent, interpolation="nearest")
    never = int(np.sum(run.visible.max(axis=0) == 0))
    ax.set(xlabel="time [s]", ylabel="point j")
    ax.set_title(f"Visibility timeline: green = measured at t_i; {never} of {points} points never measured")
    if shade_shadow(ax, run):
        ax.legend(loc="upper right", fontsize=8)
    save(fig, path)
    return run.visible


def point_trace_summary(run) -> dict:
    """What point_traces.png draws: tr P_j(t_i) (M, a); the points never measured; beyond MAX_POINT_LINES points,
    the 0/10/50/90/100th percentiles over the points measured at least once and the NAMED_WORST_POINTS of them
    with the largest final trace."""
    per_point = block_traces(run.covariance_km2)
    never = np.flatnonzero(run.visible.max(axis=0) == 0)
    seen = np.setdiff1d(np.arange(per_point.shape[1]), never)
    summary = {"traces_km2": per_point, "never_seen": never.tolist(), "lines": None}
    if per_point.shape[1] <= MAX_POINT_LINES:
        summary["lines"] = list(range(per_point.shape[1]))
        return summary
    if seen.size:
        summary["percentiles"] = {q: np.percentile(per_point[:, seen], q, axis=1) for q in (0, 10, 50, 90, 100)}
        worst = seen[np.argsort(per_point[-1, seen])[::-1][:NAMED_WORST_POINTS]]
        summary["worst"] = worst.tolist()
    return summary


def plot_point_traces(run, path: Path) -> dict:
    """tr P_j(t_i): one line per point up to MAX_POINT_LINES, else bands over the points seen, the worst points
    named and the points never measured as one line; returns :func:`point_trace_summary`."""
    summary = point_trace_summary(run)
    traces, never, times = summary["traces_km2"], summary["never_seen"], run.times_s
    fig, ax = plt.subplots(figsize=(8, 4.5))
    if summary["lines"] is not None:
        for j in summary["lines"]:
            ax.semilogy(times, traces[:, j], lw=1, label=f"point {j}" + (" (never measured)" if j in never else ""))
    else:
        if "percentiles" in summary:
            bands = summary["percentiles"]
            seen = traces.shape[1] - len(never)
            ax.fill_between(times, bands[0], bands[100], color="C0", alpha=0.15, label=f"min to max of {seen} seen")
            ax.fill_between(times, bands[10], bands[90], color="C0", alpha=0.35, label="10th to 90th percentile")
            ax.semilogy(times, bands[50], color="C0", lw=1.5, label="median of the points seen")
            for rank, j in enumerate(summary["worst"]):
                label = f"point {j}: final {traces[-1, j]:.2g}"
                ax.semilogy(times, traces[:, j], lw=1, color=f"C{rank + 1}", label=label)
        if never:
            ax.semilogy(
                times, traces[:, never].max(axis=1), color="C3", lw=2, ls="--",
                label=f"{len(never)} never measured (largest)",
            )  # fmt: skip
        ax.set_yscale("log")
    gamma_f = run.scenario.mpc.terminal_covariance_trace_km2
    ax.axhline(gamma_f / traces.shape[1], color="k", ls=":", label="Gamma_f / a")
    ax.set(xlabel="time [s]", ylabel="tr P_j [km^2]", title=f"Per-point covariance trace ({traces.shape[1]} points)")
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(fontsize=7, loc="best")
    save(fig, path)
    return summary


def plot_geometry(run, path: Path) -> np.ndarray:
    """Close-up trajectory, the cube's faces shaded by :func:`face_inspection_shares`, the sun; returns the shares."""
    fig = plt.figure(figsize=(7, 6))
    ax = fig.add_subplot(projection="3d")
    limit = 3 * run.scenario.mpc.min_distance_km
    ax.plot(*run.dense_positions_km.T, color="C0", lw=1, label="agent")
    share = face_inspection_shares(run)
    # The cube drawn 20 r_min / d times its size so its faces can be told apart at this scale.
    half = 0.3 * run.scenario.mpc.min_distance_km
    cmap = plt.get_cmap("viridis")
    for normal, fraction, name in zip(CUBE_NORMALS, share, FACE_NAMES):
        axis = int(np.flatnonzero(normal)[0])
        others = [i for i in range(3) if i != axis]
        corners = []
        for a, b in ((-1, -1), (1, -1), (1, 1), (-1, 1)):
            corner = np.zeros(3)
            corner[axis] = normal[axis] * half
            corner[others[0]], corner[others[1]] = a * half, b * half
            corners.append(corner)
        ax.add_collection3d(Poly3DCollection([corners], facecolor=cmap(fraction), edgecolor="k", alpha=0.8))
        ax.text(*(2.2 * normal * half), f"{name} {fraction:.2f}", fontsize=7, ha="center")
    if run.sun_directions is not None:
        sun = run.sun_directions[0] * limit
        ax.quiver(0, 0, 0, *sun, color="orange", lw=2, label="sun at t_0")
        ax.plot(*(run.sun_directions * 0.9 * limit).T, color="orange", ls=":", lw=1, label="sun direction over the run")
    mappable = plt.cm.ScalarMappable(cmap=cmap, norm=matplotlib.colors.Normalize(0, 1))
    fig.colorbar(mappable, ax=ax, shrink=0.6, label="share of steps a point was measured through the face")
    lvlh_axes(ax, limit)
    ax.set_title("Trajectory and faces inspected (cube not to scale, body frame)")
    save(fig, path)
    return share


def target_rotations(run, model: MeasurementModel) -> np.ndarray:
    """R(t_i), LVLH from body, at every step, (M, 3, 3): the run's where it holds them (a tumbling
    target's), else the target model's (the identity for a fixed one)."""
    rotations = getattr(run, "target_rotations", None)
    if rotations is not None:
        return np.asarray(rotations)
    return model.target.rotation(np.asarray(run.times_s, dtype=float))


def plot_viewing_directions(run, path: Path) -> None:
    """Unit directions from each point to the agent at its measurements, in the target's body frame."""
    model = MeasurementModel.from_scenario(run.scenario)
    all_rotations = target_rotations(run, model)
    fig = plt.figure(figsize=(7, 6))
    ax = fig.add_subplot(projection="3d")
    u, v = np.meshgrid(np.linspace(0, 2 * np.pi, 30), np.linspace(0, np.pi, 15))
    ax.plot_wireframe(np.cos(u) * np.sin(v), np.sin(u) * np.sin(v), np.cos(v), color="0.8", lw=0.4)
    points = model.target.body_points_km
    for j in range(points.shape[0]):
        steps = np.flatnonzero(run.visible[:, j] > 0)
        if steps.size == 0:
            continue
        rotations = all_rotations[steps]
        # Agent relative to the point, turned back into the body frame: R^T (r - R p).
        relative = np.einsum("kba,kb->ka", rotations, run.states[steps, :3]) - points[j]
        directions = relative / np.linalg.norm(relative, axis=1, keepdims=True)
        ax.scatter(*directions.T, s=8, label=f"point {j}" if points.shape[0] <= 12 else None)
    ax.set(xlim=(-1, 1), ylim=(-1, 1), zlim=(-1, 1), xlabel="x (body)", ylabel="y (body)", zlabel="z (body)")
    ax.set_box_aspect((1, 1, 1))
    if points.shape[0] <= 12 and run.visible.any():
        ax.legend(loc="upper left", fontsize=7)
    ax.set_title("Viewing directions at each measurement (unit sphere, body frame)")
    save(fig, path)
