"""The paper's figures for a closed-loop run (Figures 3-7 of the paper)."""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from drake_inspect.estimation.kalman import vector_to_blocks  # noqa: E402
from drake_inspect.sensing.model import MeasurementModel  # noqa: E402
from drake_inspect.sensing.target import cube_corner_points  # noqa: E402
from drake_inspect.viz.figure_style import AXES, finish_time_plot, lvlh_axes, save  # noqa: E402
from drake_inspect.viz.geometry_figures import (  # noqa: E402
    plot_geometry,
    plot_point_traces,
    plot_viewing_directions,
    plot_visibility,
    target_rotations,
)
from drake_inspect.viz.orbit_figures import plot_hcw_departure  # noqa: E402


def _sphere(ax, radius_km: float, color: str, label: str) -> None:
    u, v = np.meshgrid(np.linspace(0, 2 * np.pi, 40), np.linspace(0, np.pi, 20))
    ax.plot_surface(
        radius_km * np.cos(u) * np.sin(v),
        radius_km * np.sin(u) * np.sin(v),
        radius_km * np.cos(v),
        color=color,
        alpha=0.12,
        linewidth=0,
    )
    ax.plot([], [], color=color, alpha=0.5, lw=6, label=label)


def plot_trajectory(run, path: Path) -> None:
    positions = run.dense_positions_km
    fig = plt.figure(figsize=(11, 5))
    for index, (limit, title) in enumerate(
        [(run.scenario.mpc.max_terminal_distance_km, "whole run"), (3 * run.scenario.mpc.min_distance_km, "close up")]
    ):
        ax = fig.add_subplot(1, 2, index + 1, projection="3d")
        ax.plot(*positions.T, color="C0", lw=1.2, label="agent")
        ax.scatter(*run.states[0, :3], color="C2", s=25, label="start")
        _sphere(ax, run.scenario.mpc.min_distance_km, "C3", f"r_min = {run.scenario.mpc.min_distance_km:g} km")
        if index == 0:
            _sphere(
                ax,
                run.scenario.mpc.max_terminal_distance_km,
                "C7",
                f"r_max = {run.scenario.mpc.max_terminal_distance_km:g} km",
            )
        lvlh_axes(ax, limit)
        ax.set_title(title)
    fig.suptitle("Agent trajectory in the target's LVLH frame")
    save(fig, path)


def plot_thrust(run, path: Path) -> None:
    u_max = run.scenario.mpc.max_thrust_N
    fig, axes = plt.subplots(3, 1, figsize=(8, 6), sharex=True)
    for axis, ax in enumerate(axes):
        ax.step(run.times_s, run.commanded_thrust_N[:, axis], where="post", color=f"C{axis}")
        for bound in (u_max, -u_max):
            ax.axhline(bound, color="k", ls="--", lw=0.8)
        ax.set_ylabel(f"F_{'xyz'[axis]} [N]")
        ax.set_ylim(-1.15 * u_max, 1.15 * u_max)
        ax.set_title(AXES[axis], fontsize=9, loc="left")
    axes[-1].set_xlabel("time [s]")
    fig.suptitle(f"Control input per LVLH axis (dashed: +-u_max = {u_max:g} N)")
    save(fig, path)


def plot_measurement_variance(run, path: Path) -> float:
    """V(x(t_i)): v itself where the model is isotropic (V = v I, eq. 16); elsewhere the mean eigenvalue
    tr(V_j)/3 over the points, with the band of every point's smallest and largest eigenvalue.  Returns the
    reference line drawn: the mean eigenvalue at |r| = r_min (km^2), the scenario's noise model's."""
    model = MeasurementModel.from_scenario(run.scenario)
    fig, ax = plt.subplots(figsize=(8, 4))
    ax.semilogy(run.times_s, run.measurement_variance_km2, marker=".", ms=3, label="mean eigenvalue tr(V_j)/3")
    at_r_min = np.array([run.scenario.mpc.min_distance_km, 0, 0])
    if model.isotropic:
        floor = float(model.isotropic_variance(at_r_min))
        title = "Measurement covariance V = v I (eq. 16)"
        ylabel = "measurement variance v [km^2]"
    else:
        eigenvalues = np.linalg.eigvalsh(run.noise_covariance_km2.reshape(len(run.times_s), -1, 3, 3))
        ax.fill_between(
            run.times_s, eigenvalues.min(axis=(1, 2)), eigenvalues.max(axis=(1, 2)), color="C0", alpha=0.2,
            label="smallest to largest eigenvalue of any V_j",
        )  # fmt: skip
        floor = float(np.trace(model.noise_covariance(at_r_min, model.target.points_km(0.0)), axis1=1, axis2=2).mean())
        floor /= 3.0
        title = f"Measurement covariance ({run.scenario.sensor.noise_model} noise): eigenvalues of V_j"
        ylabel = "measurement variance [km^2]"
    ax.axhline(floor, color="C3", ls=":", label=f"mean eigenvalue at |r| = r_min: {floor:.3g} km^2")
    finish_time_plot(fig, ax, path, ylabel=ylabel, title=title)
    return floor


def plot_covariance_trace(run, path: Path) -> None:
    blocks = np.array([vector_to_blocks(row) for row in run.covariance_km2])
    per_point = np.trace(blocks, axis1=2, axis2=3)
    fig, ax = plt.subplots(figsize=(8, 4))
    for j in range(per_point.shape[1]):
        ax.semilogy(run.times_s, per_point[:, j], lw=1, label="per point" if j == 0 else None, color="C0", alpha=0.6)
    ax.semilogy(run.times_s, run.covariance_trace_km2, color="k", lw=1.5, label="sum over points")
    ax.axhline(run.scenario.mpc.terminal_covariance_trace_km2, color="C3", ls=":", label="terminal bound Gamma_f")
    finish_time_plot(
        fig,
        ax,
        path,
        ylabel="trace of estimation covariance [km^2]",
        title="Estimation covariance: trace per point and total",
    )


def ellipsoid_panels(run, num_snapshots: int = 4) -> list[dict]:
    """What each panel of covariance_ellipsoids.png draws, at steps spread geometrically over the run.

    Per panel: ``index`` i and ``time_s``; ``centres_km`` (a, 3), the true points at t_i (turned with a
    tumbling target); ``blocks_km2`` (a, 3, 3), P_j(t_i); ``corners_km`` (8, 3), the cube at t_i; ``measured``
    (a,), the points measured at least once by t_i; ``extent_km``, the half-width of the panel, set by the
    measured points' ellipsoids and the cube (every point's where none is measured yet: the prior).
    """
    model = MeasurementModel.from_scenario(run.scenario)
    rotations = target_rotations(run, model)
    points = np.asarray(run.true_points_km).reshape(len(run.times_s), -1, 3)
    indices = np.unique(np.round(np.geomspace(1, len(run.times_s), num_snapshots)).astype(int) - 1)
    measured_by = np.maximum.accumulate(run.visible > 0.5, axis=0)
    corners = cube_corner_points(run.scenario.sensor.cube_side_length_km)
    panels = []
    for i in indices:
        blocks = vector_to_blocks(run.covariance_km2[i])
        measured = measured_by[i]
        scaled = measured if measured.any() else np.ones_like(measured)
        sigma = np.sqrt(np.linalg.eigvalsh(blocks[scaled]).max(axis=1))
        cube = corners @ rotations[i].T
        extent = max(np.abs(cube).max(), float((np.abs(points[i][scaled]).max(axis=1) + sigma).max()))
        panels.append(
            {"index": int(i), "time_s": float(run.times_s[i]), "centres_km": points[i], "blocks_km2": blocks,
             "corners_km": cube, "measured": measured, "extent_km": extent}
        )  # fmt: skip
    return panels


def plot_covariance_ellipsoids(run, path: Path, num_snapshots: int = 4) -> list[dict]:
    """1-sigma ellipsoids at the points' positions at several times; returns :func:`ellipsoid_panels`.

    Points not yet measured keep their prior (1 km at Table 1): they are marked, not drawn, once any point
    is measured, so they do not set the panel's scale.
    """
    panels = ellipsoid_panels(run, num_snapshots)
    u, v = np.meshgrid(np.linspace(0, 2 * np.pi, 24), np.linspace(0, np.pi, 12))
    unit = np.stack([np.cos(u) * np.sin(v), np.sin(u) * np.sin(v), np.cos(v)], axis=-1)
    fig = plt.figure(figsize=(4 * len(panels), 4.5))
    for column, panel in enumerate(panels):
        ax = fig.add_subplot(1, len(panels), column + 1, projection="3d")
        measured = panel["measured"]
        drawn = measured if measured.any() else np.ones_like(measured)
        for point, block in zip(panel["centres_km"][drawn], panel["blocks_km2"][drawn]):
            values, vectors = np.linalg.eigh(block)
            surface = point + (unit * np.sqrt(values)) @ vectors.T
            ax.plot_surface(*np.moveaxis(surface, -1, 0), color="C0", alpha=0.25, linewidth=0)
        ax.scatter(*panel["centres_km"][drawn].T, color="k", s=8)
        if not drawn.all():
            ax.scatter(*panel["centres_km"][~drawn].T, color="C3", marker="x", s=14)
        for a, b in _cube_edges(panel["corners_km"]):
            ax.plot(*np.array([a, b]).T, color="k", lw=0.8)
        extent = panel["extent_km"]
        ax.set(xlim=(-extent, extent), ylim=(-extent, extent), zlim=(-extent, extent))
        ax.set_box_aspect((1, 1, 1))
        unmeasured = int(np.sum(~measured))
        if not measured.any():
            note = "\nno point measured yet: the prior"
        else:
            note = f"\n{unmeasured} not yet measured (x, prior not drawn)" if unmeasured else ""
        ax.set_title(f"t = {panel['time_s']:.0f} s{note}", fontsize=9)
        ax.set_xlabel("x [km]", fontsize=8)
        ax.set_ylabel("y [km]", fontsize=8)
        ax.set_zlabel("z [km]", fontsize=8)
        ax.tick_params(labelsize=6)
    fig.suptitle("1-sigma covariance ellipsoids at the points' positions at t_i, LVLH (note each panel's scale)")
    save(fig, path)
    return panels


def _cube_edges(corners: np.ndarray):
    """The 12 edges of a cube given its 8 corners: the pairs one side apart."""
    side = min(np.linalg.norm(corners[0] - c) for c in corners[1:])
    for i in range(len(corners)):
        for j in range(i + 1, len(corners)):
            if np.isclose(np.linalg.norm(corners[i] - corners[j]), side):
                yield corners[i], corners[j]


def plot_value(run, path: Path) -> None:
    fig, ax = plt.subplots(figsize=(8, 4))
    converged = run.solver_status == 1
    ax.semilogy(run.times_s, run.value, color="C0", lw=1, label="value (J* where solved)")
    ax.semilogy(run.times_s[~converged], run.value[~converged], "rx", label="not converged")
    # The safety policy's other plans: where the value is not the new solve's.
    for source, marker in (("fallback", "o"), ("recovery", "s"), ("last_resort", "^")):
        steps = run.plan_source == source
        if steps.any():
            ax.semilogy(run.times_s[steps], run.value[steps], marker, mfc="none", ms=5, label=f"plan: {source}")
    finish_time_plot(
        fig, ax, path, ylabel="value of the plan followed, eq. 22 [-]", title="Value function of the MPC solution"
    )


FIGURES = {
    "trajectory.png": plot_trajectory,
    "thrust.png": plot_thrust,
    "measurement_variance.png": plot_measurement_variance,
    "covariance_trace.png": plot_covariance_trace,
    "covariance_ellipsoids.png": plot_covariance_ellipsoids,
    "value.png": plot_value,
    "visibility.png": plot_visibility,
    "point_traces.png": plot_point_traces,
    "geometry.png": plot_geometry,
    "viewing_directions.png": plot_viewing_directions,
}


#: The figures of an orbital truth's run only.
ORBITAL_FIGURES = {"hcw_departure.png": plot_hcw_departure}


def write_figures(run, output_dir: Path) -> list[Path]:
    """Writes every figure of a closed-loop run into ``output_dir``; returns their paths."""
    paths = []
    figures = FIGURES | (ORBITAL_FIGURES if run.scenario.plant.orbital else {})
    for name, plot in figures.items():
        path = Path(output_dir) / name
        plot(run, path)
        paths.append(path)
    return paths
