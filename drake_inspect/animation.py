"""A 3-D Meshcat animation of an inspection run, and its self-contained offline page.

The scene is drawn in Meshcat's world, whose length unit is the metre (its grid,
camera and lights assume metres): every position in km is multiplied by 1000.
The world axes are the target's LVLH axes (x radial, y along-track, z
cross-track, so Meshcat's "up" is the orbit normal).  Animation time is
simulation time divided by ``AnimationParams.time_scale``.

What is drawn, over time: the target cube (true size unless
``target_scale`` says otherwise; its attitude where the data has one), the
points of interest coloured by the trace of their covariance block on a log
colour scale, their 1-sigma ellipsoids magnified by ``ellipsoid_scale``, the
agent, its past path, the planned horizon of each step, the translucent
keep-out (r_min) and terminal-distance (r_max) spheres, and, where the data has
them, the sun's direction as an arrow and the lines of sight to the points seen
at each step.
"""

from __future__ import annotations

import dataclasses
import html
import logging
import re
from collections.abc import Iterator
from pathlib import Path

import matplotlib
import numpy as np
from pydrake.geometry import Box, Cylinder, Meshcat, MeshcatAnimation, MeshcatCone, MeshcatParams, Rgba, Sphere
from pydrake.math import RigidTransform, RotationMatrix

from drake_inspect.closed_loop import dense_trajectory
from drake_inspect.kalman import vector_to_blocks
from drake_inspect.validation import require_less, require_non_negative, require_positive

#: Meshcat's world is in metres.
M_PER_KM = 1000.0

TARGET_RGBA = Rgba(1.0, 0.55, 0.1, 1.0)  # orange
KEEP_OUT_RGBA = Rgba(0.9, 0.1, 0.1, 0.22)  # translucent red
TERMINAL_RGBA = Rgba(0.35, 0.55, 1.0, 0.08)  # translucent blue
AGENT_RGBA = Rgba(0.95, 0.95, 0.95, 1.0)
PATH_RGBA = Rgba(0.3, 0.85, 1.0, 1.0)
HORIZON_RGBA = Rgba(1.0, 0.3, 0.9, 1.0)
SIGHT_RGBA = Rgba(1.0, 1.0, 0.6, 0.6)
SUN_RGBA = Rgba(1.0, 0.85, 0.0, 1.0)
_ELLIPSOID_OPACITY = 0.4
#: A plan is drawn through 10 points per dt (6 s apart at dt = 60 s).
_PLAN_SUBSTEPS = 10
_COLORMAP = "viridis"


@dataclasses.dataclass
class AnimationParams:
    """How the run is drawn; every length in km, every time in s."""

    # Simulation seconds per animation second (180: a 93-minute orbit plays in 31 s).
    time_scale: float = 180.0
    # Animation frames per second of animation time (the agent's position is sampled at this rate).
    frames_per_second: float = 30.0
    # Dimensionless: the 1-sigma ellipsoids' semi-axes are drawn this many times their length.
    ellipsoid_scale: float = 10.0
    # Dimensionless: the cube and its points are drawn this many times their size about the
    # target's centre (1: true size).
    target_scale: float = 1.0
    # km: radius of the sphere marking the agent (a marker, not the agent's size).
    agent_radius_km: float = 0.0015
    # km: the camera's distance from the target; 0 picks 3 r_min.
    camera_distance_km: float = 0.0

    def validate(self, prefix: str = "animation") -> None:
        require_positive(f"{prefix}.time_scale", self.time_scale)
        require_positive(f"{prefix}.frames_per_second", self.frames_per_second)
        require_positive(f"{prefix}.ellipsoid_scale", self.ellipsoid_scale)
        require_positive(f"{prefix}.target_scale", self.target_scale)
        require_positive(f"{prefix}.agent_radius_km", self.agent_radius_km)
        require_non_negative(f"{prefix}.camera_distance_km", self.camera_distance_km)


@dataclasses.dataclass
class SceneGeometry:
    """What does not change over a run: the target, the limits and the colour scale."""

    points_km: np.ndarray  # (a, 3) points of interest in the target's body frame, km
    cube_side_length_km: float  # d, km
    min_distance_km: float  # r_min, km (keep-out sphere)
    max_terminal_distance_km: float  # r_max, km (terminal-distance sphere)
    # km^2: the log colour scale of the per-point trace tr P_j, (low, high); values outside are clamped.
    trace_range_km2: tuple[float, float]

    @classmethod
    def from_scenario(cls, scenario, points_km: np.ndarray) -> SceneGeometry:
        """The colour scale runs from a tenth of the terminal limit's share per point,
        Gamma_f / (10 a), to the largest initial per-point trace, so it is known before
        the run (live view) and alike for runs of one scenario."""
        points = np.asarray(points_km, dtype=float)
        initial = np.asarray(scenario.estimator.initial_covariance_km2, dtype=float)
        high = float(np.trace(initial))
        low = scenario.mpc.terminal_covariance_trace_km2 / (10.0 * len(points))
        return cls(
            points_km=points,
            cube_side_length_km=scenario.sensor.cube_side_length_km,
            min_distance_km=scenario.mpc.min_distance_km,
            max_terminal_distance_km=scenario.mpc.max_terminal_distance_km,
            trace_range_km2=(low, max(high, 10.0 * low)),
        )

    def validate(self) -> None:
        points = np.asarray(self.points_km)
        if points.ndim != 2 or points.shape[1] != 3 or len(points) == 0:
            raise ValueError(f"points_km must have shape (a, 3) with a >= 1, got {points.shape}")
        require_positive("cube_side_length_km", self.cube_side_length_km)
        require_positive("min_distance_km", self.min_distance_km)
        require_less("min_distance_km", self.min_distance_km, "max_terminal_distance_km", self.max_terminal_distance_km)
        low, high = self.trace_range_km2
        require_positive("trace_range_km2[0]", low)
        require_less("trace_range_km2[0]", low, "trace_range_km2[1]", high)

    def trace_rgba(self, traces_km2: np.ndarray, alpha: float = 1.0) -> np.ndarray:
        """(a,) per-point traces, km^2 -> (a, 4) colours on the log scale (clamped at its ends)."""
        low, high = np.log10(self.trace_range_km2)
        where = (np.log10(np.asarray(traces_km2, dtype=float)) - low) / (high - low)
        rgba = matplotlib.colormaps[_COLORMAP](np.clip(where, 0.0, 1.0))
        rgba[:, 3] = alpha
        return rgba


@dataclasses.dataclass
class InspectionScene:
    """The run, step by step, as the animation needs it; any diagram's logs can fill it.

    The optional fields are hooks: a scenario with a tumbling target, a sun or a
    visibility model fills them and the animation draws them.
    """

    geometry: SceneGeometry
    times_s: np.ndarray  # (M,) t_i, s
    end_time_s: float  # t_f, s
    agent_positions_km: np.ndarray  # (M, 3) r(t_i), km, LVLH
    covariance_km2: np.ndarray  # (M, 9a) P(t_i) blocks, row-major, km^2, LVLH
    path_times_s: np.ndarray | None = None  # (K,) s, the continuous trajectory (default: the samples)
    path_positions_km: np.ndarray | None = None  # (K, 3) km
    # (M, K, 3) km: the positions the plan made at t_i flies through, drawn as a polyline (from_run
    # gives its continuous ZOH trajectory; its N+1 samples alone would be joined by chords).
    planned_positions_km: np.ndarray | None = None
    target_rotations: np.ndarray | None = None  # (M, 3, 3) R_LVLH_body(t_i) of the cube (default: identity)
    # (M, a, 3) km: the true points theta(t_i), LVLH (default: geometry.points_km turned by target_rotations).
    point_positions_km: np.ndarray | None = None
    # (M, a, 3) km: the filter's estimates at t_i, the ellipsoids' centres (default: the true points).
    estimates_km: np.ndarray | None = None
    sun_directions: np.ndarray | None = None  # (M, 3) unit vector from the target to the sun, LVLH
    # (M, a) bool: the posterior at t_i absorbed a measurement of point j, taken from r(t_i).
    points_seen: np.ndarray | None = None

    @classmethod
    def from_run(cls, run) -> InspectionScene:
        """From a :class:`~drake_inspect.closed_loop.ClosedLoopRun` (or anything with its fields)."""
        planned = getattr(run, "planned_states", None)
        planned_thrust = getattr(run, "planned_thrust_N", None)
        M, a = len(run.times_s), len(run.points_km)
        if planned is not None and planned_thrust is not None:
            planned = np.array(
                [plan_positions_km(run.scenario, t, x, u) for t, x, u in zip(run.times_s, planned, planned_thrust)]
            )
        elif planned is not None:
            planned = np.asarray(planned)[:, :, :3]

        def per_point(name):
            value = getattr(run, name, None)
            return None if value is None else np.asarray(value, dtype=float).reshape(M, a, 3)

        seen = getattr(run, "visible", None)
        return cls(
            geometry=SceneGeometry.from_scenario(run.scenario, run.points_km),
            times_s=np.asarray(run.times_s, dtype=float),
            end_time_s=float(run.end_time_s),
            agent_positions_km=np.asarray(run.states)[:, :3],
            covariance_km2=np.asarray(run.covariance_km2),
            path_times_s=getattr(run, "dense_times_s", None),
            path_positions_km=getattr(run, "dense_positions_km", None),
            planned_positions_km=planned,
            target_rotations=getattr(run, "target_rotations", None),
            point_positions_km=per_point("true_points_km"),
            estimates_km=per_point("estimates_km"),
            sun_directions=getattr(run, "sun_directions", None),
            points_seen=None if seen is None else np.asarray(seen) > 0.5,
        )

    @property
    def num_steps(self) -> int:
        return len(self.times_s)

    def validate(self) -> None:
        self.geometry.validate()
        M, a = self.num_steps, len(self.geometry.points_km)
        if M == 0 or not np.all(np.diff(self.times_s) > 0):
            raise ValueError("times_s must be non-empty and increasing")
        if not self.end_time_s > self.times_s[-1]:
            raise ValueError(f"end_time_s must be > the last t_i = {self.times_s[-1]!r}, got {self.end_time_s!r}")
        expected = {
            "agent_positions_km": (M, 3),
            "covariance_km2": (M, 9 * a),
            "target_rotations": (M, 3, 3),
            "point_positions_km": (M, a, 3),
            "estimates_km": (M, a, 3),
            "sun_directions": (M, 3),
            "points_seen": (M, a),
        }
        for name, shape in expected.items():
            value = getattr(self, name)
            if value is not None and np.shape(value) != shape:
                raise ValueError(f"{name} must have shape {shape}, got {np.shape(value)}")
        planned = self.planned_positions_km
        if planned is not None and (np.ndim(planned) != 3 or np.shape(planned)[0] != M or np.shape(planned)[2] != 3):
            raise ValueError(f"planned_positions_km must have shape ({M}, K, 3), got {np.shape(planned)}")
        if (self.path_times_s is None) != (self.path_positions_km is None):
            raise ValueError("path_times_s and path_positions_km come together")
        if self.path_times_s is not None and np.shape(self.path_positions_km) != (len(self.path_times_s), 3):
            raise ValueError(f"path_positions_km must have shape (K, 3), got {np.shape(self.path_positions_km)}")

    def rotation(self, i: int) -> np.ndarray:
        return np.eye(3) if self.target_rotations is None else np.asarray(self.target_rotations[i])

    def points_km(self, i: int) -> np.ndarray:
        """(a, 3) the true points at t_i, km, LVLH."""
        if self.point_positions_km is not None:
            return np.asarray(self.point_positions_km[i])
        return np.asarray(self.geometry.points_km) @ self.rotation(i).T

    def estimate_km(self, i: int) -> np.ndarray:
        """(a, 3) the ellipsoids' centres at t_i, km, LVLH."""
        return self.points_km(i) if self.estimates_km is None else np.asarray(self.estimates_km[i])

    def arc_km(self, i: int) -> np.ndarray:
        """(k, 3) the agent's positions from t_i to t_{i+1} (or t_f), km."""
        end = self.times_s[i + 1] if i + 1 < self.num_steps else self.end_time_s
        if self.path_times_s is None:
            stop = self.agent_positions_km[i + 1] if i + 1 < self.num_steps else self.agent_positions_km[i]
            return np.array([self.agent_positions_km[i], stop])
        inside = (self.path_times_s >= self.times_s[i] - 1e-9) & (self.path_times_s <= end + 1e-9)
        return np.asarray(self.path_positions_km)[inside]

    def agent_position_km(self, time_s: np.ndarray) -> np.ndarray:
        """(T, 3) the agent's position at the given times, linear between path samples, km."""
        times = self.times_s if self.path_times_s is None else np.asarray(self.path_times_s)
        positions = self.agent_positions_km if self.path_positions_km is None else np.asarray(self.path_positions_km)
        return np.column_stack([np.interp(time_s, times, positions[:, axis]) for axis in range(3)])


def plan_positions_km(scenario, start_s: float, planned_states: np.ndarray, planned_thrust_N: np.ndarray) -> np.ndarray:
    """(K, 3) km: where a plan made at ``start_s`` flies, its samples alpha_k and the exact ZOH arcs
    between them under beta_k (a chord between samples could cut the keep-out sphere where the
    plan does not)."""
    states = np.asarray(planned_states, dtype=float).reshape(-1, 6)
    thrust = np.asarray(planned_thrust_N, dtype=float).reshape(-1, 3)
    dt = scenario.time_step_s
    N = len(thrust)
    times = start_s + dt * np.arange(N)
    return dense_trajectory(scenario, times, states[:N], thrust, start_s + N * dt, _PLAN_SUBSTEPS)[1]


@dataclasses.dataclass(frozen=True)
class Update:
    """One change to the scene: a transform, or a property ("scale", "color" rgba, "visible")."""

    path: str
    property: str
    value: object


def _km_to_m(positions_km: np.ndarray) -> np.ndarray:
    return M_PER_KM * np.asarray(positions_km, dtype=float)


def _rotation_from_z(direction: np.ndarray) -> RotationMatrix:
    """A rotation taking +z onto ``direction`` (cylinders and cones are built along z)."""
    z = np.asarray(direction, dtype=float) / np.linalg.norm(direction)
    helper = np.array([1.0, 0.0, 0.0]) if abs(z[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
    x = np.cross(helper, z)
    x /= np.linalg.norm(x)
    return RotationMatrix(np.column_stack([x, np.cross(z, x), z]))


def _ellipsoid(block_km2: np.ndarray, scale: float) -> tuple[RotationMatrix, list[float]]:
    """The 1-sigma ellipsoid of a 3x3 covariance block: its axes and semi-axes (m), magnified."""
    eigenvalues, eigenvectors = np.linalg.eigh(0.5 * (block_km2 + block_km2.T))
    if np.linalg.det(eigenvectors) < 0:
        eigenvectors[:, 0] = -eigenvectors[:, 0]
    semi_axes = scale * M_PER_KM * np.sqrt(np.maximum(eigenvalues, 0.0))
    return RotationMatrix(eigenvectors), [float(s) for s in semi_axes]


def point_path(j: int) -> str:
    return f"/drake/points/{j}"


def ellipsoid_path(j: int) -> str:
    return f"/drake/ellipsoids/{j}"


def drawn_km(params: AnimationParams, positions_km: np.ndarray) -> np.ndarray:
    """Where target-fixed positions are drawn: target_scale times farther from the target's centre, km."""
    return params.target_scale * np.asarray(positions_km, dtype=float)


def step_updates(
    geometry: SceneGeometry,
    params: AnimationParams,
    covariance_km2: np.ndarray,
    rotation: np.ndarray,
    points_km: np.ndarray,
    estimates_km: np.ndarray,
    sun_direction: np.ndarray | None,
) -> list[Update]:
    """The scene's state at one step: the cube's attitude, the true points (markers), the 1-sigma
    ellipsoids about the estimates, both coloured by tr P_j, and the sun.

    Shared by the recording (keyframes at t_i, held to t_{i+1}) and the live view.
    """
    blocks = vector_to_blocks(covariance_km2)
    traces = np.trace(blocks, axis1=1, axis2=2)
    colors = geometry.trace_rgba(traces)
    points_m = _km_to_m(drawn_km(params, points_km))
    centres_m = _km_to_m(drawn_km(params, estimates_km))
    updates = [Update("/drake/target", "transform", RigidTransform(RotationMatrix(np.asarray(rotation)), [0, 0, 0]))]
    for j, block in enumerate(blocks):
        axes, semi_axes = _ellipsoid(block, params.ellipsoid_scale)
        updates += [
            Update(point_path(j), "transform", RigidTransform(points_m[j])),
            Update(f"{point_path(j)}/<object>", "color", colors[j].tolist()),
            Update(ellipsoid_path(j), "transform", RigidTransform(axes, centres_m[j])),
            Update(f"{ellipsoid_path(j)}/axes", "scale", semi_axes),
            Update(f"{ellipsoid_path(j)}/axes/<object>", "color", [*colors[j, :3], _ELLIPSOID_OPACITY]),
        ]
    if sun_direction is not None:
        updates.append(Update("/drake/sun", "transform", RigidTransform(_rotation_from_z(sun_direction), [0, 0, 0])))
    return updates


def apply_updates(meshcat: Meshcat, updates: list[Update]) -> None:
    """Shows updates now (live view, and the page's state before the animation plays)."""
    for update in updates:
        if update.property == "transform":
            meshcat.SetTransform(update.path, update.value)
        else:
            meshcat.SetProperty(update.path, update.property, update.value)


def record_updates(animation: MeshcatAnimation, frame: int, updates: list[Update]) -> None:
    """Writes updates into an animation at one frame."""
    for update in updates:
        if update.property == "transform":
            animation.SetTransform(frame, update.path, update.value)
        elif update.property == "color":
            # An animation track binds to a three.js property: the material's colour (rgb), not
            # Meshcat's "color" command; the opacity stays the object's.
            animation.SetProperty(frame, update.path, "material.color", list(update.value[:3]))
        else:
            animation.SetProperty(frame, update.path, update.property, update.value)


def set_line(meshcat: Meshcat, path: str, positions_km: np.ndarray, rgba: Rgba, width: float = 2.0) -> None:
    meshcat.SetLine(path, np.asfortranarray(_km_to_m(positions_km).T), width, rgba)


def set_sight_lines(meshcat: Meshcat, path: str, agent_km: np.ndarray, points_km: np.ndarray) -> None:
    """Lines of sight from the agent to each of ``points_km`` (drawn points, km)."""
    start = np.repeat(_km_to_m(agent_km)[:, None], len(points_km), axis=1)
    meshcat.SetLineSegments(path, np.asfortranarray(start), np.asfortranarray(_km_to_m(points_km).T), 1.0, SIGHT_RGBA)


def draw_static_scene(meshcat: Meshcat, geometry: SceneGeometry, params: AnimationParams, has_sun: bool) -> None:
    """The objects that every step moves or recolours, the camera and the background."""
    geometry.validate()
    params.validate()
    meshcat.Delete()
    meshcat.SetProperty("/Grid", "visible", False)
    meshcat.SetProperty("/Axes", "visible", False)
    meshcat.SetProperty("/Background/<object>", "top_color", [0.02, 0.03, 0.08])
    meshcat.SetProperty("/Background/<object>", "bottom_color", [0.0, 0.0, 0.0])
    r_min_m = M_PER_KM * geometry.min_distance_km
    r_max_m = M_PER_KM * geometry.max_terminal_distance_km
    side_m = M_PER_KM * geometry.cube_side_length_km * params.target_scale
    meshcat.SetObject("/drake/target/cube", Box(side_m, side_m, side_m), TARGET_RGBA)
    meshcat.SetObject("/drake/keep_out", Sphere(r_min_m), KEEP_OUT_RGBA)
    meshcat.SetObject("/drake/terminal_distance", Sphere(r_max_m), TERMINAL_RGBA)
    for axis, rgba in enumerate((Rgba(1, 0.2, 0.2, 1), Rgba(0.2, 1, 0.2, 1), Rgba(0.3, 0.5, 1, 1))):
        tip = np.zeros((3, 2))
        tip[axis, 1] = 0.5 * r_min_m
        meshcat.SetLine(f"/drake/lvlh/{'xyz'[axis]}", np.asfortranarray(tip), 2.0, rgba)
    for j in range(len(geometry.points_km)):
        meshcat.SetObject(point_path(j), Sphere(0.08 * side_m), Rgba(1, 1, 1, 1))
        meshcat.SetObject(f"{ellipsoid_path(j)}/axes", Sphere(1.0), Rgba(1, 1, 1, _ELLIPSOID_OPACITY))
    meshcat.SetObject("/drake/agent", Sphere(M_PER_KM * params.agent_radius_km), AGENT_RGBA)
    if has_sun:
        length = 0.8 * r_min_m
        meshcat.SetObject("/drake/sun/shaft", Cylinder(0.01 * length, 0.8 * length), SUN_RGBA)
        meshcat.SetTransform("/drake/sun/shaft", RigidTransform([0, 0, 0.4 * length]))
        meshcat.SetObject("/drake/sun/head", MeshcatCone(0.2 * length, 0.05 * length, 0.05 * length), SUN_RGBA)
        # MeshcatCone's apex is at its origin and it opens along +z: flip it so the tip points out.
        meshcat.SetTransform("/drake/sun/head", RigidTransform(RotationMatrix.MakeXRotation(np.pi), [0, 0, length]))
    distance_m = M_PER_KM * (params.camera_distance_km or 3.0 * geometry.min_distance_km)
    camera = Meshcat.PerspectiveCamera(fov=45.0, near=0.01 * distance_m, far=max(40.0 * distance_m, 4.0 * r_max_m))
    meshcat.SetCamera(camera)
    direction = np.array([1.0, -1.3, 1.4])
    meshcat.SetCameraPose(distance_m * direction / np.linalg.norm(direction), np.zeros(3))


def legend_lines(
    geometry: SceneGeometry, params: AnimationParams, duration_s: float, has_sun: bool = False, has_sight: bool = False
) -> list[str]:
    """What the page says about its units, scales and colours."""
    low, high = geometry.trace_range_km2
    target = "true size" if params.target_scale == 1 else f"drawn x{params.target_scale:g} about its centre"
    return [
        "Meshcat world in metres; axes = target LVLH: x radial (red), y along-track (green), z cross-track (blue).",
        f"Time: simulation time / {params.time_scale:g} ({duration_s:.0f} s of simulation in "
        f"{duration_s / params.time_scale:.1f} s).",
        f"Target: {M_PER_KM * geometry.cube_side_length_km:g} m cube, orange, {target}.",
        f"Points of interest (markers at the true points): colour = tr P_j on a log scale (viridis), {low:.2g} km^2 "
        f"(purple) to {high:.2g} km^2 (yellow), clamped outside; 1-sigma ellipsoids about the estimates, "
        f"magnified x{params.ellipsoid_scale:g}.",
        f"Agent: white sphere (marker, radius {M_PER_KM * params.agent_radius_km:g} m); past path cyan; "
        "planned horizon made at the current step magenta.",
        f"Keep-out sphere r_min = {M_PER_KM * geometry.min_distance_km:g} m (red); terminal-distance sphere "
        f"r_max = {M_PER_KM * geometry.max_terminal_distance_km:g} m (blue).",
        f"Sun direction (yellow arrow): {'shown' if has_sun else 'none in this scenario'}; lines of sight "
        "from r(t_i) to the points whose measurement the filter absorbed at t_i (pale yellow): "
        f"{'shown' if has_sight else 'none in this data'}.",
    ]


def scene_legend_lines(scene: InspectionScene, params: AnimationParams) -> list[str]:
    return legend_lines(
        scene.geometry,
        params,
        scene.end_time_s - scene.times_s[0],
        has_sun=scene.sun_directions is not None,
        has_sight=scene.points_seen is not None,
    )


def _frame(time_s: float, params: AnimationParams) -> int:
    """The animation frame of a simulation time (rounded: t_i / time_scale is often a whole frame)."""
    return int(round(time_s / params.time_scale * params.frames_per_second))


def _step_windows(scene: InspectionScene, params: AnimationParams) -> Iterator[tuple[int, int, int]]:
    """(i, frame of t_i, frame of t_{i+1}, or of t_f for the last step)."""
    starts = [_frame(t, params) for t in scene.times_s]
    for i, (start, stop) in enumerate(zip(starts, starts[1:] + [_frame(scene.end_time_s, params)])):
        yield i, start, stop


def record_animation(
    meshcat: Meshcat, scene: InspectionScene, params: AnimationParams | None = None
) -> MeshcatAnimation:
    """Draws ``scene`` into ``meshcat`` and sets it as the animation (which plays on load).

    Per-step objects (path arcs, horizons, lines of sight) are created hidden
    and shown by "visible" keyframes: Meshcat animations carry transforms and
    properties only.  Step values (ellipsoids, colours, attitude, sun) are held
    from t_i to t_{i+1}, as the filter holds them; the agent moves along the
    continuous trajectory, sampled at the frame rate.
    """
    params = params or AnimationParams()
    scene.validate()
    geometry = scene.geometry
    has_sun = scene.sun_directions is not None
    draw_static_scene(meshcat, geometry, params, has_sun)
    animation = MeshcatAnimation(params.frames_per_second)
    animation.set_autoplay(True)
    animation.set_clamp_when_finished(True)

    def updates_at(i):
        sun = None if scene.sun_directions is None else scene.sun_directions[i]
        return step_updates(
            geometry, params, scene.covariance_km2[i], scene.rotation(i), scene.points_km(i), scene.estimate_km(i), sun
        )

    apply_updates(meshcat, updates_at(0))
    last = scene.num_steps - 1
    for i, start, stop in _step_windows(scene, params):
        updates = updates_at(i)
        record_updates(animation, start, updates)
        if stop - 1 > start:
            record_updates(animation, stop - 1, updates)
        arc = f"/drake/path/{i}"
        set_line(meshcat, arc, scene.arc_km(i), PATH_RGBA)
        meshcat.SetProperty(arc, "visible", False)
        animation.SetProperty(0, arc, "visible", False)
        animation.SetProperty(stop, arc, "visible", True)
        shown = []
        if scene.planned_positions_km is not None:
            horizon = f"/drake/horizon/{i}"
            set_line(meshcat, horizon, scene.planned_positions_km[i], HORIZON_RGBA, width=3.0)
            shown.append(horizon)
        if scene.points_seen is not None and np.any(scene.points_seen[i]):
            sight = f"/drake/sight/{i}"
            seen = drawn_km(params, scene.points_km(i))[np.asarray(scene.points_seen[i], dtype=bool)]
            set_sight_lines(meshcat, sight, scene.agent_positions_km[i], seen)
            shown.append(sight)
        for path in shown:
            meshcat.SetProperty(path, "visible", i == 0)
            animation.SetProperty(0, path, "visible", False)
            animation.SetProperty(start, path, "visible", True)
            if i < last:
                animation.SetProperty(stop, path, "visible", False)
    frame_times_s = np.arange(_frame(scene.end_time_s, params) + 1) / params.frames_per_second * params.time_scale
    for frame, position in enumerate(_km_to_m(scene.agent_position_km(np.minimum(frame_times_s, scene.end_time_s)))):
        animation.SetTransform(frame, "/drake/agent", RigidTransform(position))
    meshcat.SetTransform("/drake/agent", RigidTransform(_km_to_m(scene.agent_positions_km[0])))
    meshcat.SetAnimation(animation)
    return animation


def offline_meshcat() -> Meshcat:
    """A Meshcat on an ephemeral localhost port, for building a page (its server goes unused)."""
    params = MeshcatParams()
    params.host = "localhost"
    params.port = 0
    drake_logger = logging.getLogger("drake")
    level = drake_logger.level
    drake_logger.setLevel(logging.WARNING)  # not "listening at": nobody is meant to connect
    try:
        return Meshcat(params)
    finally:
        drake_logger.setLevel(level)


_LEGEND_STYLE = (
    "position:fixed;left:8px;top:8px;max-width:52em;padding:6px 9px;background:rgba(0,0,0,0.6);"
    "color:#ddd;font:11px/1.3 sans-serif;border-radius:4px;pointer-events:none"
)


def legend_html(scene: InspectionScene, params: AnimationParams) -> str:
    geometry = scene.geometry
    stops = ",".join(
        f"rgb({int(255 * r)},{int(255 * g)},{int(255 * b)})"
        for r, g, b, _ in matplotlib.colormaps[_COLORMAP](np.linspace(0, 1, 9))
    )
    low, high = geometry.trace_range_km2
    bar = (
        f'<div>{low:.2g} km^2 <span style="display:inline-block;width:14em;height:0.8em;'
        f'background:linear-gradient(to right,{stops})"></span> {high:.2g} km^2 (tr P_j, log)</div>'
    )
    lines = "".join(f"<div>{html.escape(line)}</div>" for line in scene_legend_lines(scene, params))
    return f'<div id="drake-inspect-legend" style="{_LEGEND_STYLE}">{lines}{bar}</div>\n'


def animation_html(
    scene: InspectionScene, params: AnimationParams | None = None, meshcat: Meshcat | None = None
) -> str:
    """The whole page: Meshcat's StaticHtml (meshcat.js and the scene inlined) plus a legend.

    The scene is recorded into ``meshcat`` (e.g. the live view, which then replays the run: one
    recording serves both) or, if None, into an offline Meshcat.
    """
    params = params or AnimationParams()
    meshcat = meshcat if meshcat is not None else offline_meshcat()
    record_animation(meshcat, scene, params)
    page = meshcat.StaticHtml()
    legend = legend_html(scene, params)
    body_end = [m.start() for m in re.finditer("</body>", page)]
    if not body_end:
        raise RuntimeError("Meshcat's StaticHtml has no </body>: cannot add the legend")
    return page[: body_end[-1]] + legend + page[body_end[-1] :]


def write_animation_html(
    run_or_scene, path: str | Path, params: AnimationParams | None = None, meshcat: Meshcat | None = None
) -> Path:
    """Writes the self-contained page of a run (a ClosedLoopRun or an InspectionScene); returns its path.

    The page opens from disk in a browser with no server and no network.  With a ``meshcat`` the
    recording is made in it (see :func:`animation_html`).
    """
    scene = run_or_scene if isinstance(run_or_scene, InspectionScene) else InspectionScene.from_run(run_or_scene)
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(animation_html(scene, params, meshcat), encoding="utf-8")
    return path
