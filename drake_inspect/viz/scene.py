"""What an animation draws: its parameters, the run's fixed geometry and the run step by step.

Filled from a :class:`~drake_inspect.sim.closed_loop.ClosedLoopRun` or from any diagram's logs; the
drawing is :mod:`drake_inspect.viz.animation`'s.
"""

from __future__ import annotations

import dataclasses

import matplotlib
import numpy as np

from drake_inspect.dynamics.zoh import dense_trajectory
from drake_inspect.validation import require_less, require_non_negative, require_positive

#: A plan is drawn through 10 points per dt (6 s apart at dt = 60 s).
PLAN_SUBSTEPS = 10
COLORMAP = "viridis"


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

    @property
    def nearest_point_distance_km(self) -> float:
        """The distance between the two nearest points of interest, km (the cube's side for a single point)."""
        points = np.asarray(self.points_km, dtype=float)
        if len(points) < 2:
            return self.cube_side_length_km
        distances = np.linalg.norm(points[:, None] - points[None], axis=-1)
        return float(distances[~np.eye(len(points), dtype=bool)].min())

    def trace_rgba(self, traces_km2: np.ndarray, alpha: float = 1.0) -> np.ndarray:
        """(a,) per-point traces, km^2 -> (a, 4) colours on the log scale (clamped at its ends)."""
        low, high = np.log10(self.trace_range_km2)
        where = (np.log10(np.asarray(traces_km2, dtype=float)) - low) / (high - low)
        rgba = matplotlib.colormaps[COLORMAP](np.clip(where, 0.0, 1.0))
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
        """From a :class:`~drake_inspect.sim.closed_loop.ClosedLoopRun` (or anything with its fields)."""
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
    return dense_trajectory(scenario.plant, dt, times, states[:N], thrust, start_s + N * dt, PLAN_SUBSTEPS)[1]
