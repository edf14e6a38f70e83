"""The target: its points of interest, their incident-face normals and its attitude over time.

The one owner of the target's geometry: the sensor's truth, the estimator's
A_theta, the measurement model's gates and the MPC's predicted point
positions all come from :class:`Target`.  The body frame coincides with LVLH
at t = 0; a tumbling target spins about a fixed LVLH axis k at omega, so
R(t) = Rot(k, omega t) maps body to LVLH and the exact rotation over dt is
A_theta = Rot(k, omega dt) (eq. 12).
"""

import dataclasses
import itertools

import numpy as np

from drake_inspect.validation import (
    require_choice,
    require_finite,
    require_positive,
    require_positive_int,
    require_vector,
)

POINT_SETS = ("corners", "face_points")


def _z_axis() -> list[float]:
    return [0.0, 0.0, 1.0]


@dataclasses.dataclass
class TargetParams:
    """Which points of the cube are inspected and how the target tumbles."""

    # "corners": the cube's 8 corners (3 incident faces each, the paper); "face_points":
    # num_face_points points on the faces (cube_face_points, 1 incident face each).
    points: str = "corners"
    # Points on the faces for points = "face_points" (26 and 98 in the benchmark).
    num_face_points: int = 26
    # k, LVLH (normalized here): the fixed axis the body spins about.
    spin_axis: list[float] = dataclasses.field(default_factory=_z_axis)
    # omega, deg/s: spin rate about k (0 = the paper's fixed target).
    spin_rate_deg_s: float = 0.0

    def validate(self, prefix: str = "target") -> None:
        require_choice(f"{prefix}.points", self.points, POINT_SETS)
        require_positive_int(f"{prefix}.num_face_points", self.num_face_points)
        axis = require_vector(f"{prefix}.spin_axis", self.spin_axis, 3)
        if not np.linalg.norm(axis) > 0:
            raise ValueError(f"{prefix}.spin_axis must be a non-zero vector, got {list(self.spin_axis)}")
        require_finite(f"{prefix}.spin_rate_deg_s", self.spin_rate_deg_s)


def cube_corner_points(side_length_km: float) -> np.ndarray:
    """The 8 corners of a cube centred on the target, (8, 3) in km, body frame (LVLH at t = 0)."""
    half = 0.5 * side_length_km
    return np.array(list(itertools.product((-half, half), repeat=3)))


def cube_face_points(side_length_km: float, count: int) -> np.ndarray:
    """``count`` points spread over the faces of the cube centred on the target, (count, 3) in km.

    Directions of a Fibonacci lattice on the unit sphere (near-uniform for any
    count), each pushed out radially onto the cube's surface.  Deterministic.
    """
    require_positive("side_length_km", side_length_km)
    require_positive_int("count", count)
    index = np.arange(count) + 0.5
    z = 1.0 - 2.0 * index / count
    azimuth = np.pi * (3.0 - np.sqrt(5.0)) * index
    ring = np.sqrt(1.0 - z**2)
    directions = np.column_stack([ring * np.cos(azimuth), ring * np.sin(azimuth), z])
    return 0.5 * side_length_km * directions / np.abs(directions).max(axis=1, keepdims=True)


def rotation_about(axis: np.ndarray, angle_rad) -> np.ndarray:
    """Rot(k, angle), (..., 3, 3) (Rodrigues), for a unit ``axis`` and angles (...) in rad."""
    k = np.asarray(axis, dtype=float)
    angle = np.asarray(angle_rad, dtype=float)[..., None, None]
    cross = np.array([[0.0, -k[2], k[1]], [k[2], 0.0, -k[0]], [-k[1], k[0], 0.0]])
    return np.eye(3) + np.sin(angle) * cross + (1.0 - np.cos(angle)) * (cross @ cross)


class Target:
    """The cube's points of interest, their incident faces' outward normals and the attitude R(t).

    Args:
        side_length_km: d, km.
        params: point set and spin (deg/s about a unit LVLH axis).
        points_km: explicit body-frame points (a, 3), km, instead of params.points;
            each gets the normals of the cube faces it lies on (within 1e-9 d),
            or, off the surface, of the face its largest coordinate points to.
    """

    def __init__(self, side_length_km: float = 1e-3, params: TargetParams | None = None, points_km=None):
        require_positive("cube_side_length_km", side_length_km)
        self.params = dataclasses.replace(params) if params is not None else TargetParams()
        self.params.validate()
        self.side_length_km = float(side_length_km)
        if points_km is not None:
            points = np.array(points_km, dtype=float)
            if points.ndim != 2 or points.shape[1] != 3:
                raise ValueError(f"points_km must have shape (a, 3), got {points.shape}")
        elif self.params.points == "corners":
            points = cube_corner_points(side_length_km)
        else:
            points = cube_face_points(side_length_km, self.params.num_face_points)
        self._points = points
        self._normals, self._face_mask = self._incident_normals(points)
        axis = np.asarray(self.params.spin_axis, dtype=float)
        self.spin_axis = axis / np.linalg.norm(axis)
        self.spin_rate_rad_s = np.deg2rad(self.params.spin_rate_deg_s)

    def _incident_normals(self, points: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        # (a, F, 3) and (a, F): every point gets as many faces as the point with the most; a point on
        # fewer faces repeats its first one, masked out (the smooth OR over faces must count it once).
        half = 0.5 * self.side_length_km
        faces = []
        for point in points:
            on = [axis for axis in range(3) if abs(abs(point[axis]) - half) <= 1e-9 * self.side_length_km]
            if not on:
                on = [int(np.argmax(np.abs(point)))]
            faces.append([np.sign(point[axis]) * np.eye(3)[axis] for axis in on])
        count = max(len(f) for f in faces)
        normals = np.array([f + [f[0]] * (count - len(f)) for f in faces])
        mask = np.array([[k < len(f) for k in range(count)] for f in faces])
        return normals, mask

    @property
    def num_points(self) -> int:
        return len(self._points)

    @property
    def tumbling(self) -> bool:
        return self.spin_rate_rad_s != 0.0

    @property
    def body_points_km(self) -> np.ndarray:
        """(a, 3) km, body frame (= LVLH at t = 0)."""
        return self._points.copy()

    @property
    def face_mask(self) -> np.ndarray:
        """(a, F) booleans: which of :attr:`body_normals` are the point's own faces (the rest repeat one)."""
        return self._face_mask.copy()

    @property
    def body_normals(self) -> np.ndarray:
        """(a, F, 3): outward unit normals of each point's incident faces, body frame."""
        return self._normals.copy()

    def rotation(self, time_s) -> np.ndarray:
        """R(t), LVLH from body, (..., 3, 3) for times (...) in s: I for a fixed target."""
        if self.tumbling:
            return rotation_about(self.spin_axis, self.spin_rate_rad_s * np.asarray(time_s, dtype=float))
        return np.tile(np.eye(3), np.shape(time_s) + (1, 1))

    def step_rotation(self, time_step_s: float) -> np.ndarray:
        """A_theta = Rot(k, omega dt): R(t + dt) = A_theta R(t), exact (eq. 12)."""
        return self.rotation(time_step_s)

    def points_km(self, time_s=0.0) -> np.ndarray:
        """p_j(t) = R(t) p_j, (..., a, 3) km, LVLH, for times (...) in s."""
        return self._points @ np.swapaxes(self.rotation(time_s), -1, -2)

    def normals(self, time_s=0.0) -> np.ndarray:
        """n_f(t) = R(t) n_f, (..., a, F, 3), LVLH, for times (...) in s."""
        rotation = np.swapaxes(self.rotation(time_s), -1, -2)
        return self._normals @ rotation[..., None, :, :]
