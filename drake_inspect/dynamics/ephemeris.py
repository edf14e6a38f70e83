"""The target's orbit propagated once and interpolated: what the sun, the shadow and the plots read.

The target's motion does not depend on the agent, so one propagation serves every consumer of the
target's frame besides the truth plant itself (which integrates the target in its own state).
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from drake_inspect.dynamics.orbit import (
    GRAVITY_MODELS,
    gravity_acceleration,
    inertial_sun_direction,
    keplerian_to_inertial,
    lvlh_angular_velocity,
    lvlh_rotation,
)
from drake_inspect.dynamics.params import PlantParams
from drake_inspect.validation import require_positive


def _target_derivatives(state: np.ndarray, mu: float, gravity_model: str) -> np.ndarray:
    return np.concatenate([state[3:], gravity_acceleration(state[:3], mu, gravity_model)])


def _extrapolated_midpoint_step(f, y0: np.ndarray, step: float, substeps: tuple[int, ...]) -> np.ndarray:
    # Gragg-Bulirsch-Stoer: Gragg's modified midpoint rule over `step` with n substeps has an error
    # expansion in even powers of h = step / n; Neville's extrapolation in h^2 over the sequence
    # removes len(substeps) - 1 of them (order 2 len(substeps)).
    f0 = f(y0)
    table: list[list[np.ndarray]] = []
    for n in substeps:
        h = step / n
        z_prev, z = y0, y0 + h * f0
        for _ in range(n - 1):
            z_prev, z = z, z_prev + 2.0 * h * f(z)
        j = len(table)
        row = [0.5 * (z + z_prev + h * f(z))]
        for k in range(1, j + 1):
            ratio = (n / substeps[j - k]) ** 2
            row.append(row[k - 1] + (row[k - 1] - table[j - 1][k - 1]) / (ratio - 1.0))
        table.append(row)
    return table[-1][-1]


class TargetEphemeris:
    """The target's ECI state over [0, duration], propagated once and interpolated.

    The target's motion does not depend on the agent, so the sensor, the sun
    and the shadow read it from here.  Propagation: Gragg-Bulirsch-Stoer
    extrapolation (order 10) over each node interval; interpolation: the quintic
    Hermite polynomial matching R, V and A = g(R) at both ends of an interval,
    V its derivative.  At the default 60 s nodes, over ten orbits of the
    paper's orbit, |R| is within 2e-8 km and |V| within 1e-9 km/s of the
    closed-form circular orbit (tests/test_orbit.py).

    Args:
        orbit: the scenario's ``plant`` section: mu (km^3/s^2), the target's elements at t = 0
            (km, deg) and the gravity model (``model``: two_body or j2).
        duration_s: the last time that will be asked for, s (a run's duration
            plus the MPC's horizon).
        node_spacing_s: spacing of the stored states, s.
    """

    #: Modified-midpoint substeps per node interval: order 10 (Deuflhard's even sequence).
    _SUBSTEPS = (2, 4, 6, 8, 10)

    def __init__(self, orbit: PlantParams, duration_s: float, node_spacing_s: float = 60.0):
        orbit.validate("plant")
        if not orbit.orbital:
            raise ValueError(f"plant.model must be one of {list(GRAVITY_MODELS)} for an ephemeris, got {orbit.model!r}")
        require_positive("duration_s", duration_s)
        require_positive("node_spacing_s", node_spacing_s)
        self._orbit = dataclasses.replace(orbit)
        self._mu = float(orbit.gravitational_parameter_km3_s2)
        self._gravity_model = orbit.model
        self._duration = float(duration_s)
        intervals = max(1, math.ceil(duration_s / node_spacing_s))
        self._h = duration_s / intervals
        states = np.empty((intervals + 1, 6))
        states[0] = keplerian_to_inertial(orbit)

        def f(y):
            return _target_derivatives(y, self._mu, self._gravity_model)

        for k in range(intervals):
            states[k + 1] = _extrapolated_midpoint_step(f, states[k], self._h, self._SUBSTEPS)
        self._states = states
        self._accelerations = gravity_acceleration(states[:, :3], self._mu, self._gravity_model)

    @property
    def orbit(self) -> PlantParams:
        return dataclasses.replace(self._orbit)

    @property
    def duration_s(self) -> float:
        return self._duration

    def inertial_state(self, time_s) -> np.ndarray:
        """[R, V], km and km/s, (..., 6) at times (...) s in [0, duration]."""
        t = np.asarray(time_s, dtype=float)
        if np.any(~np.isfinite(t)) or np.any(t < 0) or np.any(t > self._duration):
            raise ValueError(f"time_s must be in [0, {self._duration}] s, got {t.min()} .. {t.max()}")
        k = np.minimum((t / self._h).astype(int), len(self._states) - 2)
        s = (t - k * self._h) / self._h
        h = self._h
        y0, y1 = self._states[k], self._states[k + 1]
        a0, a1 = self._accelerations[k], self._accelerations[k + 1]
        # Quintic Hermite on s in [0, 1] through (R, h V, h^2 A) at both ends; basis and derivatives.
        s_ = s[..., None]
        s2, s3, s4, s5 = s_**2, s_**3, s_**4, s_**5
        h00 = 1 - 10 * s3 + 15 * s4 - 6 * s5
        h10 = s_ - 6 * s3 + 8 * s4 - 3 * s5
        h20 = 0.5 * (s2 - 3 * s3 + 3 * s4 - s5)
        h01 = 10 * s3 - 15 * s4 + 6 * s5
        h11 = -4 * s3 + 7 * s4 - 3 * s5
        h21 = 0.5 * (s3 - 2 * s4 + s5)
        d00 = -30 * s2 + 60 * s3 - 30 * s4
        d10 = 1 - 18 * s2 + 32 * s3 - 15 * s4
        d20 = 0.5 * (2 * s_ - 9 * s2 + 12 * s3 - 5 * s4)
        d01 = -d00
        d11 = -12 * s2 + 28 * s3 - 15 * s4
        d21 = 0.5 * (3 * s2 - 8 * s3 + 5 * s4)
        R0, V0, R1, V1 = y0[..., :3], y0[..., 3:], y1[..., :3], y1[..., 3:]
        R = h00 * R0 + h10 * h * V0 + h20 * h * h * a0 + h01 * R1 + h11 * h * V1 + h21 * h * h * a1
        V = (d00 * R0 + d10 * h * V0 + d20 * h * h * a0 + d01 * R1 + d11 * h * V1 + d21 * h * h * a1) / h
        return np.concatenate([R, V], axis=-1)

    def acceleration(self, time_s) -> np.ndarray:
        """g(R(t)), km/s^2, (..., 3)."""
        return gravity_acceleration(self.inertial_state(time_s)[..., :3], self._mu, self._gravity_model)

    def radius_km(self, time_s) -> np.ndarray:
        """|R(t)|, km, (...)."""
        return np.linalg.norm(self.inertial_state(time_s)[..., :3], axis=-1)

    def lvlh_rotation(self, time_s) -> np.ndarray:
        """C(t), (..., 3, 3): LVLH axes as ECI columns (:func:`lvlh_rotation`)."""
        return lvlh_rotation(self.inertial_state(time_s))

    def lvlh_angular_velocity(self, time_s) -> np.ndarray:
        """omega(t), rad/s, (..., 3) in LVLH axes (:func:`lvlh_angular_velocity`)."""
        return lvlh_angular_velocity(self.inertial_state(time_s), self.acceleration(time_s))

    def inertial_sun_direction(self, sun_elevation_deg: float, sun_initial_angle_deg: float) -> np.ndarray:
        """The ECI sun (3,) that is today's LVLH sun (beta, theta_0) at t = 0 (:func:`inertial_sun_direction`)."""
        return inertial_sun_direction(self.lvlh_rotation(0.0), sun_elevation_deg, sun_initial_angle_deg)

    def sun_direction_lvlh(self, time_s, sun_inertial: np.ndarray) -> np.ndarray:
        """s(t) = C(t)^T s_ECI, unit LVLH vectors (..., 3), for a sun fixed in ECI (3,)."""
        return np.einsum("...ji,j->...i", self.lvlh_rotation(time_s), np.asarray(sun_inertial, dtype=float))
