"""The sun seen from the target, in its LVLH frame, and Earth's shadow on it: written once.

:class:`~drake_inspect.sensing.model.MeasurementModel` owns one :class:`Sunlight`, through which the sensor,
the MPC's prediction and guesses, the constraint check and the plots see the sun.  The target's frame comes
from one of two orbits:

* the HCW truth's circular orbit (:class:`~drake_inspect.dynamics.hcw.HcwPlantParams`): the closed form
  s(t) = [cos(beta) cos(theta), -cos(beta) sin(theta), sin(beta)], theta = theta_0 + n t, at |R| = a;
* an orbital truth's ephemeris (:class:`~drake_inspect.dynamics.ephemeris.TargetEphemeris`): the sun fixed
  in ECI, s_ECI = C(0) s(0) (the same beta and theta_0 at t = 0), seen as s(t) = C(t)^T s_ECI, at |R(t)|.
  About a circular two-body orbit the two agree (tests/test_orbit.py); J2 turns the orbit plane under the
  fixed sun (beta drifts), an eccentric orbit turns its LVLH frame at a varying rate.

Earth's shadow (``sensor.shadow_model``, :mod:`drake_inspect.sensing.shadow`): ``none`` (the sun never
sets), ``cylindrical`` or ``conical`` (its umbra; a penumbra counts as lit).  While the target is in shadow
the illumination gate is off for every point.  The shadow is a function of time alone, known in advance,
so the MPC's prediction sees it as it will be (it plans to look before and after).
"""

from __future__ import annotations

import dataclasses

import numpy as np

from drake_inspect.dynamics.ephemeris import TargetEphemeris
from drake_inspect.dynamics.hcw import HcwPlantParams
from drake_inspect.dynamics.params import PlantParams
from drake_inspect.sensing.params import SensorParams
from drake_inspect.sensing.shadow import in_shadow
from drake_inspect.validation import require_positive


class Sunlight:
    """The sun's unit direction in the target's LVLH frame and whether the target sees it, at any time.

    Args:
        sensor: the sun's angles beta and theta_0 at t = 0 (deg) and the shadow model.
        orbit: the HCW truth's plant parameters (a circular orbit, n and a), or an orbital truth's
            :class:`~drake_inspect.dynamics.ephemeris.TargetEphemeris`, whose span bounds the times asked.
    """

    def __init__(self, sensor: SensorParams, orbit: HcwPlantParams | TargetEphemeris):
        sensor.validate("sensor")
        self._sensor = dataclasses.replace(sensor)
        if isinstance(orbit, TargetEphemeris):
            self._ephemeris = orbit
            self._inertial_sun = orbit.inertial_sun_direction(sensor.sun_elevation_deg, sensor.sun_initial_angle_deg)
        elif isinstance(orbit, HcwPlantParams):
            orbit.validate("plant")
            if isinstance(orbit, PlantParams) and orbit.orbital:
                raise ValueError(f"plant.model = {orbit.model!r}: an orbital truth's sun needs its TargetEphemeris")
            self._ephemeris = None
            self._mean_motion = orbit.mean_motion_rad_s
            self._radius_km = float(orbit.semi_major_axis_km)
        else:
            raise ValueError(f"orbit must be HcwPlantParams or a TargetEphemeris, got {orbit!r}")
        self._orbit = orbit

    @property
    def orbit(self) -> HcwPlantParams | TargetEphemeris:
        return self._orbit

    @property
    def shadow_model(self) -> str:
        return self._sensor.shadow_model

    def without_shadow(self) -> Sunlight:
        """The same sun under a sun that never sets (``self`` if it never does): the ablation of mpc.predict_shadow."""
        if self.shadow_model == "none":
            return self
        return Sunlight(dataclasses.replace(self._sensor, shadow_model="none"), self._orbit)

    def direction(self, time_s) -> np.ndarray:
        """s(t), unit LVLH vector(s), (..., 3) for times (...) in s."""
        if self._ephemeris is not None:
            return self._ephemeris.sun_direction_lvlh(time_s, self._inertial_sun)
        p = self._sensor
        theta = np.deg2rad(p.sun_initial_angle_deg) + self._mean_motion * np.asarray(time_s, dtype=float)
        beta = np.deg2rad(p.sun_elevation_deg)
        return np.stack(
            [np.cos(beta) * np.cos(theta), -np.cos(beta) * np.sin(theta), np.full_like(theta, np.sin(beta))], -1
        )

    def radius_km(self, time_s) -> np.ndarray:
        """|R(t)|, km, (...): the target's distance from Earth's centre."""
        if self._ephemeris is not None:
            return self._ephemeris.radius_km(time_s)
        return np.full(np.shape(time_s), self._radius_km)

    def sunlit(self, time_s) -> np.ndarray:
        """True where the target sees the sun (bool, (...)): always under ``none``; else out of Earth's shadow."""
        if self.shadow_model == "none":
            return np.ones(np.shape(time_s), dtype=bool)
        return ~in_shadow(self.direction(time_s), self.radius_km(time_s), self.shadow_model)

    def shadow_intervals(self, end_time_s: float, resolution_s: float = 1.0) -> np.ndarray:
        """(K, 2) s: [entry, exit) of each shadow in [0, end_time_s], on a grid of ``resolution_s`` (s).

        Each edge is the first grid time on its far side (within ``resolution_s`` of the true edge); a
        shadow shorter than the grid step can be missed (only within ~0.1 deg of the critical beta).  A
        shadow under way at 0 or at ``end_time_s`` is cut there.
        """
        require_positive("end_time_s", end_time_s)
        require_positive("resolution_s", resolution_s)
        if self.shadow_model == "none":
            return np.zeros((0, 2))
        times = np.append(np.arange(0.0, end_time_s, resolution_s), end_time_s)
        dark = np.concatenate([[False], ~self.sunlit(times), [False]]).astype(int)
        edges = np.diff(dark)
        entries, exits = np.flatnonzero(edges == 1), np.flatnonzero(edges == -1)
        return np.column_stack([times[entries], times[np.minimum(exits, len(times) - 1)]])
