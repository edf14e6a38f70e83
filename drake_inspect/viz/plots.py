"""The paper's figures for a closed-loop run (Figures 3-7 of the paper)."""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from mpl_toolkits.mplot3d.art3d import Poly3DCollection  # noqa: E402

from drake_inspect.estimation.kalman import vector_to_blocks  # noqa: E402
from drake_inspect.sensing.model import MeasurementModel  # noqa: E402

_AXES = ("x (radial)", "y (along-track)", "z (cross-track)")


def _save(fig, path: Path) -> None:
    fig.tight_layout()
    fig.savefig(path, dpi=130)
    plt.close(fig)


def _finish_time_plot(fig, ax, path: Path, **labels) -> None:
    ax.set(xlabel="time [s]", **labels)
    ax.grid(True, which="both", alpha=0.3)
    ax.legend()
    _save(fig, path)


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


def _lvlh_axes(ax, limit_km: float) -> None:
    """A cube of +-limit_km about the target, labelled in LVLH, with the legend."""
    ax.set(xlim=(-limit_km, limit_km), ylim=(-limit_km, limit_km), zlim=(-limit_km, limit_km))
    ax.set_xlabel("r_x radial [km]")
    ax.set_ylabel("r_y along-track [km]")
    ax.set_zlabel("r_z cross-track [km]")
    ax.set_box_aspect((1, 1, 1))
    ax.legend(loc="upper left", fontsize=8)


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
        _lvlh_axes(ax, limit)
        ax.set_title(title)
    fig.suptitle("Agent trajectory in the target's LVLH frame")
    _save(fig, path)


def plot_thrust(run, path: Path) -> None:
    u_max = run.scenario.mpc.max_thrust_N
    fig, axes = plt.subplots(3, 1, figsize=(8, 6), sharex=True)
    for axis, ax in enumerate(axes):
        ax.step(run.times_s, run.commanded_thrust_N[:, axis], where="post", color=f"C{axis}")
        for bound in (u_max, -u_max):
            ax.axhline(bound, color="k", ls="--", lw=0.8)
        ax.set_ylabel(f"F_{'xyz'[axis]} [N]")
        ax.set_ylim(-1.15 * u_max, 1.15 * u_max)
        ax.set_title(_AXES[axis], fontsize=9, loc="left")
    axes[-1].set_xlabel("time [s]")
    fig.suptitle(f"Control input per LVLH axis (dashed: +-u_max = {u_max:g} N)")
    _save(fig, path)


def plot_measurement_variance(run, path: Path) -> None:
    """V(x(t_i)): v itself where the model is isotropic (V = v I, eq. 16); elsewhere the mean eigenvalue
    tr(V_j)/3 over the points, with the band of every point's smallest and largest eigenvalue."""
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
    _finish_time_plot(fig, ax, path, ylabel=ylabel, title=title)


def plot_covariance_trace(run, path: Path) -> None:
    blocks = np.array([vector_to_blocks(row) for row in run.covariance_km2])
    per_point = np.trace(blocks, axis1=2, axis2=3)
    fig, ax = plt.subplots(figsize=(8, 4))
    for j in range(per_point.shape[1]):
        ax.semilogy(run.times_s, per_point[:, j], lw=1, label="per point" if j == 0 else None, color="C0", alpha=0.6)
    ax.semilogy(run.times_s, run.covariance_trace_km2, color="k", lw=1.5, label="sum over points")
    ax.axhline(run.scenario.mpc.terminal_covariance_trace_km2, color="C3", ls=":", label="terminal bound Gamma_f")
    _finish_time_plot(
        fig,
        ax,
        path,
        ylabel="trace of estimation covariance [km^2]",
        title="Estimation covariance: trace per point and total",
    )


def plot_covariance_ellipsoids(run, path: Path, num_snapshots: int = 4) -> None:
    indices = np.unique(np.round(np.geomspace(1, len(run.times_s), num_snapshots)).astype(int) - 1)
    points = run.points_km
    u, v = np.meshgrid(np.linspace(0, 2 * np.pi, 24), np.linspace(0, np.pi, 12))
    unit = np.stack([np.cos(u) * np.sin(v), np.sin(u) * np.sin(v), np.cos(v)], axis=-1)
    fig = plt.figure(figsize=(4 * len(indices), 4.3))
    for column, i in enumerate(indices):
        ax = fig.add_subplot(1, len(indices), column + 1, projection="3d")
        blocks = vector_to_blocks(run.covariance_km2[i])
        extent = 0.5 * run.scenario.sensor.cube_side_length_km
        for point, block in zip(points, blocks):
            values, vectors = np.linalg.eigh(block)
            surface = point + (unit * np.sqrt(values)) @ vectors.T
            ax.plot_surface(*np.moveaxis(surface, -1, 0), color="C0", alpha=0.25, linewidth=0)
            extent = max(extent, np.abs(point).max() + np.sqrt(values.max()))
        ax.scatter(*points.T, color="k", s=8)
        for a, b in _cube_edges(points):
            ax.plot(*np.array([a, b]).T, color="k", lw=0.8)
        ax.set(xlim=(-extent, extent), ylim=(-extent, extent), zlim=(-extent, extent))
        ax.set_box_aspect((1, 1, 1))
        ax.set_title(f"t = {run.times_s[i]:.0f} s", fontsize=10)
        ax.set_xlabel("x [km]", fontsize=8)
        ax.set_ylabel("y [km]", fontsize=8)
        ax.set_zlabel("z [km]", fontsize=8)
        ax.tick_params(labelsize=6)
    fig.suptitle("1-sigma covariance ellipsoids of the points of interest (note each panel's scale)")
    _save(fig, path)


def _cube_edges(points: np.ndarray):
    side = np.ptp(points, axis=0).max()
    for i in range(len(points)):
        for j in range(i + 1, len(points)):
            if np.isclose(np.linalg.norm(points[i] - points[j]), side):
                yield points[i], points[j]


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
    _finish_time_plot(
        fig, ax, path, ylabel="value of the plan followed, eq. 22 [-]", title="Value function of the MPC solution"
    )


def _face_normals_seen(run) -> tuple[np.ndarray, np.ndarray]:
    """The cube's 6 outward normals (body frame) and the share of steps at which a point on each was measured."""
    model = MeasurementModel.from_scenario(run.scenario)
    normals = np.vstack([np.eye(3), -np.eye(3)])
    incident = model.target.body_normals  # (a, F, 3)
    on_face = np.einsum("jfa,na->jn", incident, normals) > 0.5  # (a, 6): point j lies on face n
    seen = (run.visible[1:, :, None] * on_face[None]).max(axis=1)  # (M-1, 6)
    return normals, seen.mean(axis=0)


def plot_visibility(run, path: Path) -> None:
    """Which point the filter absorbed a measurement of at each t_i."""
    fig, ax = plt.subplots(figsize=(9, 0.4 * run.visible.shape[1] + 1.5))
    dt = run.scenario.time_step_s
    extent = (run.times_s[0] - dt / 2, run.times_s[-1] + dt / 2, run.visible.shape[1] - 0.5, -0.5)
    ax.imshow(run.visible.T, aspect="auto", cmap="Greens", vmin=0, vmax=1, extent=extent, interpolation="nearest")
    ax.set(xlabel="time [s]", ylabel="point j", title="Visibility timeline: green = measured at t_i")
    _save(fig, path)


def plot_point_traces(run, path: Path) -> None:
    """tr P_j(t_i) of every point, one line each."""
    per_point = np.trace(run.covariance_km2.reshape(len(run.times_s), -1, 3, 3), axis1=2, axis2=3)
    fig, ax = plt.subplots(figsize=(8, 4))
    for j in range(per_point.shape[1]):
        ax.semilogy(run.times_s, per_point[:, j], lw=1, label=f"point {j}" if per_point.shape[1] <= 12 else None)
    gamma_f = run.scenario.mpc.terminal_covariance_trace_km2
    ax.axhline(gamma_f / per_point.shape[1], color="k", ls=":", label="Gamma_f / a")
    _finish_time_plot(fig, ax, path, ylabel="tr P_j [km^2]", title="Per-point covariance trace")


def plot_geometry(run, path: Path) -> None:
    """Close-up trajectory, the cube's faces shaded by how often each was seen, and the sun's direction."""
    fig = plt.figure(figsize=(7, 6))
    ax = fig.add_subplot(projection="3d")
    limit = 3 * run.scenario.mpc.min_distance_km
    ax.plot(*run.dense_positions_km.T, color="C0", lw=1, label="agent")
    normals, share = _face_normals_seen(run)
    # The cube drawn 20 r_min / d times its size so its faces can be told apart at this scale.
    half = 0.3 * run.scenario.mpc.min_distance_km
    cmap = plt.get_cmap("viridis")
    for normal, fraction in zip(normals, share):
        axis = int(np.flatnonzero(normal)[0])
        others = [i for i in range(3) if i != axis]
        corners = []
        for a, b in ((-1, -1), (1, -1), (1, 1), (-1, 1)):
            corner = np.zeros(3)
            corner[axis] = normal[axis] * half
            corner[others[0]], corner[others[1]] = a * half, b * half
            corners.append(corner)
        ax.add_collection3d(Poly3DCollection([corners], facecolor=cmap(fraction), edgecolor="k", alpha=0.8))
    if run.sun_directions is not None:
        sun = run.sun_directions[0] * limit
        ax.quiver(0, 0, 0, *sun, color="orange", lw=2, label="sun at t_0")
        ax.plot(*(run.sun_directions * 0.9 * limit).T, color="orange", ls=":", lw=1, label="sun direction over the run")
    mappable = plt.cm.ScalarMappable(cmap=cmap, norm=matplotlib.colors.Normalize(0, 1))
    fig.colorbar(mappable, ax=ax, shrink=0.6, label="share of steps a point on the face was measured")
    _lvlh_axes(ax, limit)
    ax.set_title("Trajectory and faces seen (cube not to scale, body frame at t_0)")
    _save(fig, path)


def _target_rotations(run, model: MeasurementModel) -> np.ndarray:
    """R(t_i), LVLH from body, at every step, (M, 3, 3): the run's where it holds them (a tumbling
    target's), else the target model's (the identity for a fixed one)."""
    rotations = getattr(run, "target_rotations", None)
    if rotations is not None:
        return np.asarray(rotations)
    return np.array([model.target.rotation(t) for t in run.times_s])


def plot_viewing_directions(run, path: Path) -> None:
    """Unit directions from each point to the agent at its measurements, in the target's body frame."""
    model = MeasurementModel.from_scenario(run.scenario)
    all_rotations = _target_rotations(run, model)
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
    if points.shape[0] <= 12:
        ax.legend(loc="upper left", fontsize=7)
    ax.set_title("Viewing directions at each measurement (unit sphere, body frame)")
    _save(fig, path)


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


def write_figures(run, output_dir: Path) -> list[Path]:
    """Writes every figure of a closed-loop run into ``output_dir``; returns their paths."""
    paths = []
    for name, plot in FIGURES.items():
        path = Path(output_dir) / name
        plot(run, path)
        paths.append(path)
    return paths
