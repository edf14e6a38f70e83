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

from drake_inspect.estimation.kalman import vector_to_blocks
from drake_inspect.viz.scene import COLORMAP, AnimationParams, InspectionScene, SceneGeometry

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


def _ellipsoid(block_km2: np.ndarray, scale: float, cap_km: float) -> tuple[RotationMatrix, list[float]]:
    """The 1-sigma ellipsoid of a 3x3 covariance block: its axes and semi-axes (m), magnified, each at most cap_km."""
    eigenvalues, eigenvectors = np.linalg.eigh(0.5 * (block_km2 + block_km2.T))
    if np.linalg.det(eigenvectors) < 0:
        eigenvectors[:, 0] = -eigenvectors[:, 0]
    semi_axes = M_PER_KM * np.minimum(scale * np.sqrt(np.maximum(eigenvalues, 0.0)), cap_km)
    return RotationMatrix(eigenvectors), [float(s) for s in semi_axes]


def ellipsoid_cap_km(geometry: SceneGeometry, params: AnimationParams) -> float:
    """The longest semi-axis an ellipsoid is drawn with, km: half the distance between the two nearest points
    as drawn (target_scale times their true distance), so that no two drawn ellipsoids overlap and the cube
    shows between them.  (Table 1's prior, 1 km, drawn x10 would hide the whole scene at the start.)"""
    return 0.5 * params.target_scale * geometry.nearest_point_distance_km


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
    cap = ellipsoid_cap_km(geometry, params)
    for j, block in enumerate(blocks):
        axes, semi_axes = _ellipsoid(block, params.ellipsoid_scale, cap)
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
    cap_m = M_PER_KM * ellipsoid_cap_km(geometry, params)
    target = "true size" if params.target_scale == 1 else f"drawn x{params.target_scale:g} about its centre"
    return [
        "Meshcat world in metres; axes = target LVLH: x radial (red), y along-track (green), z cross-track (blue).",
        f"Time: simulation time / {params.time_scale:g} ({duration_s:.0f} s of simulation in "
        f"{duration_s / params.time_scale:.1f} s).",
        f"Target: {M_PER_KM * geometry.cube_side_length_km:g} m cube, orange, {target}.",
        f"Points of interest (markers at the true points): colour = tr P_j on a log scale (viridis), {low:.2g} km^2 "
        f"(purple) to {high:.2g} km^2 (yellow), clamped outside; 1-sigma ellipsoids about the estimates, "
        f"magnified x{params.ellipsoid_scale:g}, each semi-axis at most {cap_m:.3g} m "
        "(half the distance between the nearest points: larger ones are drawn at that size, so the cube shows).",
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


#: The page's simulation-time readout: animation time (s) x time_scale (frame k is at k / fps x time_scale s of
#: simulation, see _frame), read from Meshcat's animator at every browser frame.  ``animation.html#t=120`` opens
#: paused at t = 120 s of simulation (a moment to link to, and a frame that a test can ask for: how fast the
#: animation plays depends on how fast the browser draws, since Meshcat's animator advances by frames drawn).
_TIME_READOUT = """<div id="drake-inspect-time" style="{style}">simulation time t = {start:.0f} s of {end:.0f} s</div>
<script>
(function () {{
  var readout = document.getElementById("drake-inspect-time");
  var asked = /[#&]t=([0-9.]+)/.exec(window.location.hash);
  var seek_s = asked ? Math.min(Math.max(parseFloat(asked[1]), {start!r}), {end!r}) : null;
  function show() {{
    var animator = (typeof viewer !== "undefined") ? viewer.animator : null;
    if (animator && seek_s !== null && animator.duration > 0) {{
      animator.pause();
      animator.seek(seek_s / {scale!r});
      animator.display_progress(seek_s / {scale!r});
      seek_s = null;
    }}
    if (animator) {{
      var t = Math.min({scale!r} * animator.time, {end!r});
      readout.textContent = "simulation time t = " + t.toFixed(0) + " s of {end:.0f} s";
    }}
    window.requestAnimationFrame(show);
  }}
  window.requestAnimationFrame(show);
}})();
</script>
"""
_TIME_STYLE = (
    "position:fixed;left:8px;bottom:8px;padding:6px 9px;background:rgba(0,0,0,0.6);color:#fff;"
    "font:bold 14px/1.3 monospace;border-radius:4px;pointer-events:none"
)


def legend_html(scene: InspectionScene, params: AnimationParams) -> str:
    geometry = scene.geometry
    stops = ",".join(
        f"rgb({int(255 * r)},{int(255 * g)},{int(255 * b)})"
        for r, g, b, _ in matplotlib.colormaps[COLORMAP](np.linspace(0, 1, 9))
    )
    low, high = geometry.trace_range_km2
    bar = (
        f'<div>{low:.2g} km^2 <span style="display:inline-block;width:14em;height:0.8em;'
        f'background:linear-gradient(to right,{stops})"></span> {high:.2g} km^2 (tr P_j, log)</div>'
    )
    lines = "".join(f"<div>{html.escape(line)}</div>" for line in scene_legend_lines(scene, params))
    start, end = float(scene.times_s[0]), float(scene.end_time_s)
    clock = _TIME_READOUT.format(style=_TIME_STYLE, start=start, end=end, scale=float(params.time_scale))
    return f'<div id="drake-inspect-legend" style="{_LEGEND_STYLE}">{lines}{bar}</div>\n{clock}'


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
