"""Earth's shadow on the target: how much of the sun it sees, from the sun's LVLH direction and its orbit radius.

The target sits at +|R| along its LVLH x axis (x = R / |R|), so the nadir is
-x, and Earth's disc seen from it has angular radius alpha_E = arcsin(R_E / |R|).
With theta the angle between the sun direction s and the nadir,
theta = atan2(sqrt(s_y^2 + s_z^2), -s_x):

* ``cylindrical`` (the sun a point at infinity, parallel rays; the shadow a
  cylinder of radius R_E behind Earth): in shadow iff theta < alpha_E, i.e.
  |R| sqrt(1 - s_x^2) < R_E on the night side (a graze, theta = alpha_E, is lit).  Shadow fraction of a circular
  orbit at beta = 0: alpha_E / pi = arccos(sqrt(1 - (R_E/r)^2)) / pi (39% at 6778 km);
  none for |beta| >= alpha_E.
* ``conical`` (the sun a disc of angular radius alpha_S = arcsin(R_S / 1 AU)):
  umbra for theta <= alpha_E - alpha_S, penumbra up to alpha_E + alpha_S, where
  the lit fraction is one minus the overlap of the two discs (planar
  small-disc formula, Montenbruck & Gill, Satellite Orbits, sec. 3.4.2).
  The sun's distance is held at 1 AU (it varies by 1.7% over a year, which
  moves the penumbra's edges by 8e-5 rad, 1.7% of alpha_S).

Both take the sun direction in LVLH, so the circular-orbit sun model
(sensing.model.MeasurementModel.sun_direction with the orbit radius) and the orbital
ephemeris (dynamics.orbit.TargetEphemeris.sun_direction_lvlh and radius_km)
call them alike.
"""

import numpy as np

from drake_inspect.dynamics.orbit import EARTH_RADIUS_KM
from drake_inspect.validation import require_choice

#: R_S, km: the sun's radius (IAU 2015 nominal).
SUN_RADIUS_KM = 695700.0
#: 1 AU, km: the sun's distance used for its angular radius.
ASTRONOMICAL_UNIT_KM = 149597870.7
#: Earth-shadow models: none (the sun never sets), cylindrical, conical.
SHADOW_MODELS = ("none", "cylindrical", "conical")


def earth_angular_radius_rad(target_radius_km) -> np.ndarray:
    """alpha_E = arcsin(R_E / |R|), rad, (...): Earth's apparent radius from the target at |R| km."""
    radius = np.asarray(target_radius_km, dtype=float)
    if np.any(~(radius > EARTH_RADIUS_KM)):
        raise ValueError(f"target_radius_km must exceed Earth's radius {EARTH_RADIUS_KM} km, got {radius.min()!r}")
    return np.arcsin(EARTH_RADIUS_KM / radius)


def sun_nadir_angle_rad(sun_lvlh) -> np.ndarray:
    """theta, rad, (...): the angle between the unit sun direction (..., 3) LVLH and the nadir -x.

    atan2 of the off-nadir and nadir components: accurate also near 0 and pi.
    """
    s = np.asarray(sun_lvlh, dtype=float)
    return np.arctan2(np.hypot(s[..., 1], s[..., 2]), -s[..., 0])


def shadow_margin_rad(sun_lvlh, target_radius_km) -> np.ndarray:
    """theta - alpha_E, rad, (...): >= 0 lit, < 0 in the cylindrical shadow (a graze is lit); continuous."""
    return sun_nadir_angle_rad(sun_lvlh) - earth_angular_radius_rad(target_radius_km)


def _disc_overlap_fraction(separation: np.ndarray, sun_radius: float, earth_radius: np.ndarray) -> np.ndarray:
    # Fraction of the sun's disc (radius a) covered by Earth's (radius b > a) at centre separation c,
    # for b - a < c < b + a: A = a^2 acos(x / a) + b^2 acos((c - x) / b) - c y, x = (c^2 + a^2 - b^2) / (2c),
    # y = sqrt(a^2 - x^2).
    a, b, c = sun_radius, earth_radius, separation
    x = (c * c + a * a - b * b) / (2.0 * c)
    y = np.sqrt(np.maximum(a * a - x * x, 0.0))
    area = a * a * np.arccos(np.clip(x / a, -1.0, 1.0)) + b * b * np.arccos(np.clip((c - x) / b, -1.0, 1.0)) - c * y
    return area / (np.pi * a * a)


def illuminated_fraction(sun_lvlh, target_radius_km, model: str) -> np.ndarray:
    """nu in [0, 1], (...): the fraction of the sun's disc the target sees under Earth's shadow ``model``.

    ``none``: 1; ``cylindrical``: 1 if lit (:func:`shadow_margin_rad` >= 0), else 0;
    ``conical``: 0 in the umbra, 1 outside the penumbra, the uncovered disc fraction between.
    """
    require_choice("model", model, SHADOW_MODELS)
    theta = sun_nadir_angle_rad(sun_lvlh)
    alpha_e = earth_angular_radius_rad(target_radius_km)
    if model == "none":
        return np.ones_like(theta)
    if model == "cylindrical":
        return np.where(theta >= alpha_e, 1.0, 0.0)
    alpha_s = np.arcsin(SUN_RADIUS_KM / ASTRONOMICAL_UNIT_KM)
    # The overlap formula holds inside the penumbra only; elsewhere it is evaluated at a clipped separation
    # and discarded.
    penumbra = np.clip(theta, alpha_e - alpha_s, alpha_e + alpha_s)
    partial = 1.0 - _disc_overlap_fraction(penumbra, alpha_s, alpha_e)
    return np.where(theta <= alpha_e - alpha_s, 0.0, np.where(theta >= alpha_e + alpha_s, 1.0, partial))


def in_shadow(sun_lvlh, target_radius_km, model: str) -> np.ndarray:
    """True where the target sees none of the sun under ``model`` (bool, (...)): the illumination gate's off-switch.

    Cylindrical: the shadow; conical: the umbra (a penumbra is partly lit).
    """
    return illuminated_fraction(sun_lvlh, target_radius_km, model) <= 0.0
