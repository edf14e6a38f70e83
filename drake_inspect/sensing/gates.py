"""The visibility gates, written once: their margins, the hard test and the MPC's smooth weights.

For point j at p_j and the agent at r (LVLH, km): l_j = r - p_j, rho_j = |l_j|, u_j = l_j / rho_j; the
camera's boresight b = -r / |r|; the sun s.  Each gate is a margin m that passes iff m > 0:
self-occlusion per incident face f, m = n_f . u_j - cos(theta_view); illumination per face,
m = n_f . s - cos(theta_sun); field of view, m = b . (-u_j) - cos(theta_fov); sun exclusion,
m = cos(theta_excl) - b . s.  Point j is visible iff one of its faces passes all its face gates that are
on, and the field-of-view and exclusion gates pass.

The smooth weight replaces each gate by w(m / delta_g) with a width per gate,
delta_g = delta (1 - |cos theta_g|) / (1 - cos theta_ref), theta_ref = 60 deg (:class:`Smoothing`, delta =
``mpc.visibility_smoothing``): a share f = 2 delta of the gate's own cosine range 1 - |cos theta_g|, the range
from its edge to the nearer end of [-1, 1] (the passing cone's axis for the emission, sun-incidence and
field-of-view gates, whose angles are below 90 deg; the excluded cone's axis for a sun exclusion below 90 deg).
So one delta fits margins of very different scales (a 5 deg field of view spans 0.0038 of cosine, a 60 deg
emission gate 0.5).  w is the logistic sig ("centred": 1/2 at the edge) or the smoothstep 3x^2 - 2x^3 on [0, 1],
0 below and 1 above ("one_sided": 0 wherever the hard gate fails, so the smooth weight never exceeds it).  A
face's weight is the product of its gates', gamma_j = (1 - prod_f (1 - face_f)) w_fov w_excl.  In Earth's shadow
(the geometry's ``sunlit`` = 0) the illumination gate is off for every face, hard and smooth alike: the shadow is
a function of time alone, with no gradient in r to smooth.  docs/gates.md says what the widths do.
"""

from typing import NamedTuple

import numpy as np

from drake_inspect.sensing.geometry import Geometry, squared_norm
from drake_inspect.sensing.params import SensorParams


def logistic(z):
    """sig(z) = 1 / (1 + e^-z), without overflow for large |z|."""
    z = np.asarray(z, dtype=float)
    e = np.exp(-np.abs(z))
    return np.where(z >= 0, 1.0 / (1.0 + e), e / (1.0 + e))


def smoothstep(z):
    """s(z) = 3 z^2 - 2 z^3 on [0, 1], 0 below and 1 above: C1, slope 6 z (1 - z) at most 3/2."""
    z = np.clip(np.asarray(z, dtype=float), 0.0, 1.0)
    return z * z * (3.0 - 2.0 * z)


#: mpc.visibility_smoothing_side: where the smooth weight's transition lies about a gate's edge m = 0.
#: "centred": sig(m / delta_g), 1/2 at the edge (a gradient on both sides); "one_sided": smoothstep(m / delta_g),
#: 0 where the gate fails and 1 from m = delta_g in, so gamma_j <= the hard indicator pointwise and the
#: predicted covariance bounds the filter's from above (docs/gates.md).
SMOOTHING_SIDES = ("centred", "one_sided")
#: The gates whose margins the smooth weight scales, in the order of :meth:`Gates.margins`.
GATE_NAMES = ("self_occlusion", "illumination", "field_of_view", "sun_exclusion")
#: theta_ref, deg: the gate angle whose width is delta itself, the default emission and sun-incidence angle, at
#: which one absolute delta was calibrated before widths were per gate (a 60 deg gate's results are unchanged).
REFERENCE_GATE_ANGLE_DEG = 60.0


def cosine_range(angle_deg: float) -> float:
    """1 - |cos theta|: the cosine range from a gate's edge at theta to the nearer end of [-1, 1]."""
    return 1.0 - abs(float(np.cos(np.deg2rad(angle_deg))))


class Smoothing(NamedTuple):
    """How the MPC smooths the gates: gate g's width delta_g = delta (1 - |cos theta_g|) / (1 - cos theta_ref),
    a share f = delta / (1 - cos theta_ref) = 2 delta of its own cosine range, and the side of its edge."""

    width: float  # delta, dimensionless: the width of a gate at theta_ref = 60 deg (mpc.visibility_smoothing)
    side: str = "centred"  # a member of SMOOTHING_SIDES

    @classmethod
    def of(cls, smoothing: "Smoothing | float") -> "Smoothing":
        """``smoothing`` itself, or a bare delta taken as centred."""
        return smoothing if isinstance(smoothing, Smoothing) else cls(float(smoothing))

    @property
    def fraction(self) -> float:
        """f: the share of every gate's cosine range its width spans."""
        return self.width / cosine_range(REFERENCE_GATE_ANGLE_DEG)

    @property
    def _centred(self) -> bool:
        if self.side not in SMOOTHING_SIDES:
            raise ValueError(f"smoothing side must be one of {SMOOTHING_SIDES}, got {self.side!r}")
        return self.side == "centred"

    def weight(self, margin, width: float) -> np.ndarray:
        """w(m / delta_g) of a margin and its gate's width delta_g."""
        z = np.asarray(margin, dtype=float) / width
        return logistic(z) if self._centred else smoothstep(z)

    def weight_and_slope(self, margin, width: float) -> tuple[np.ndarray, np.ndarray]:
        """(w, dw / dm): the slope is finite everywhere, at most 1 / (4 delta_g) or 3 / (2 delta_g)."""
        z = np.asarray(margin, dtype=float) / width
        if self._centred:
            weight = logistic(z)
            return weight, weight * (1 - weight) / width
        inside = np.clip(z, 0.0, 1.0)
        return smoothstep(z), 6.0 * inside * (1.0 - inside) / width


def _per_face(sunlit) -> np.ndarray:
    # A per-instant flag (...) broadcast against per-face arrays (..., a, F).
    return np.asarray(sunlit, dtype=float)[..., None, None]


class Gates:
    """The gates of one sensor on one target's faces.

    Args:
        sensor: which gates are on and their angles (deg).
        face_mask: (a, F) booleans, which of each point's padded incident faces are its own
            (:attr:`~drake_inspect.sensing.target.Target.face_mask`): padding never passes.
    """

    def __init__(self, sensor: SensorParams, face_mask: np.ndarray):
        self.enabled = sensor.gates
        self._cos_view = np.cos(np.deg2rad(sensor.max_emission_angle_deg))
        self._cos_sun = np.cos(np.deg2rad(sensor.max_sun_incidence_deg))
        self._cos_fov = np.cos(np.deg2rad(sensor.field_of_view_half_angle_deg))
        self._cos_exclusion = np.cos(np.deg2rad(sensor.sun_exclusion_angle_deg))
        self._face_mask = np.asarray(face_mask, dtype=bool)
        angles = (
            sensor.max_emission_angle_deg,
            sensor.max_sun_incidence_deg,
            sensor.field_of_view_half_angle_deg,
            sensor.sun_exclusion_angle_deg,
        )
        # (1 - |cos theta_g|) / (1 - cos theta_ref): each gate's width in units of delta (positive: the sensor's
        # validation keeps every angle off 0 and 180 deg; exactly 1 at theta_ref, so a 60 deg gate keeps delta).
        reference = cosine_range(REFERENCE_GATE_ANGLE_DEG)
        self.relative_widths = {name: cosine_range(angle) / reference for name, angle in zip(GATE_NAMES, angles)}

    @property
    def any(self) -> bool:
        return any(self.enabled.values())

    def margins(self, position_km, geometry: Geometry) -> tuple[dict[str, np.ndarray], dict[str, np.ndarray]]:
        """Every gate's margin and its gradient with respect to r (1/km), on or off.

        Batched: r (..., 3) with a geometry of leading shape (...) (points (..., a, 3)).  Keys:
        self_occlusion and illumination (..., a, F) per incident face, field_of_view (..., a),
        sun_exclusion (...).  Raises ValueError at r = 0, where the boresight is undefined.
        """
        r = np.asarray(position_km, dtype=float)
        distance = np.sqrt(squared_norm(r))
        # NaN positions (a failed solve) pass through as NaN margins, which no check accepts.
        if np.any(distance == 0):
            raise ValueError("the measurement model's gates are undefined at the target's centre (r = 0)")
        relative = r[..., None, :] - geometry.points
        rho = np.sqrt(squared_norm(relative))
        u = relative / rho[..., None]
        boresight = -r / distance[..., None]
        # du_j/dr = (I - u_j u_j^T) / rho_j, db/dr = -(I - b b^T) / |r|.
        du = (np.eye(3) - u[..., :, None] * u[..., None, :]) / rho[..., None, None]
        db = -(np.eye(3) - boresight[..., :, None] * boresight[..., None, :]) / distance[..., None, None]
        normals, sun = geometry.normals, geometry.sun
        margins = {
            "self_occlusion": np.einsum("...jfa,...ja->...jf", normals, u) - self._cos_view,
            "illumination": np.einsum("...jfa,...a->...jf", normals, sun) - self._cos_sun,
            "field_of_view": -np.einsum("...ja,...a->...j", u, boresight) - self._cos_fov,
            "sun_exclusion": self._cos_exclusion - np.einsum("...a,...a->...", boresight, sun),
        }
        gradients = {
            "self_occlusion": np.einsum("...jfa,...jab->...jfb", normals, du),
            "illumination": np.zeros(normals.shape),
            "field_of_view": -np.einsum("...ja,...ab->...jb", u, db) - np.einsum("...a,...jab->...jb", boresight, du),
            "sun_exclusion": -np.einsum("...a,...ab->...b", sun, db),
        }
        return margins, gradients

    def widths(self, smoothing: "Smoothing | float") -> dict[str, float]:
        """delta_g per gate, by name: delta (1 - |cos theta_g|) / (1 - cos theta_ref)."""
        width = Smoothing.of(smoothing).width
        return {name: width * relative for name, relative in self.relative_widths.items()}

    def combine(self, margins: dict[str, np.ndarray], weight, sunlit=1.0) -> np.ndarray:
        """Hard (``weight(m, name)`` a step) or smooth gates of :meth:`margins`, combined per point (..., a).

        ``sunlit`` (the geometry's: 1 lit, 0 in Earth's shadow; (...) or a float) multiplies the
        illumination gate.
        """
        gates = self.enabled
        # Padding faces never pass: the OR over a point's faces counts each once.
        face = np.broadcast_to(self._face_mask, margins["self_occlusion"].shape).astype(float)
        for name in ("self_occlusion", "illumination"):
            if gates[name]:
                face = face * weight(margins[name], name)
        if gates["illumination"]:
            face = face * _per_face(sunlit)
        seen = 1.0 - np.prod(1.0 - face, axis=-1)
        if gates["field_of_view"]:
            seen = seen * weight(margins["field_of_view"], "field_of_view")
        if gates["sun_exclusion"]:
            seen = seen * weight(np.asarray(margins["sun_exclusion"])[..., None], "sun_exclusion")
        return np.asarray(seen, dtype=float)

    def weights(self, position_km, geometry: Geometry, smoothing: "Smoothing | float") -> np.ndarray:
        """gamma_j, the smooth weights (..., a) alone (:meth:`weights_and_gradients` without the gradients)."""
        smoothing, widths = Smoothing.of(smoothing), self.widths(smoothing)
        margins = self.margins(position_km, geometry)[0]
        return self.combine(margins, lambda m, name: smoothing.weight(m, widths[name]), geometry.sunlit)

    def weights_and_gradients(
        self, position_km, geometry: Geometry, smoothing: "Smoothing | float"
    ) -> tuple[np.ndarray, np.ndarray]:
        """(gamma_j, d gamma_j / dr): the smooth weights (..., a) and their gradients (..., a, 3) in 1/km."""
        shape = np.broadcast_shapes(np.shape(position_km)[:-1] + (1,), np.shape(geometry.points)[:-1])
        if not self.any:
            return np.ones(shape), np.zeros(shape + (3,))
        smoothing, widths = Smoothing.of(smoothing), self.widths(smoothing)
        margins, gradients = self.margins(position_km, geometry)
        gates = self.enabled
        # Each factor's value and gradient; products by the product rule.  Padding faces weigh 0.
        face = np.broadcast_to(self._face_mask, margins["self_occlusion"].shape).astype(float)
        face_gradient = np.zeros(face.shape + (3,))
        for name in ("self_occlusion", "illumination"):
            if gates[name]:
                weight, slope = smoothing.weight_and_slope(margins[name], widths[name])
                slope = slope[..., None] * gradients[name]
                face_gradient = face_gradient * weight[..., None] + face[..., None] * slope
                face = face * weight
        if gates["illumination"]:
            # The shadow's factor is constant in r: it scales the face weight and its gradient alike.
            lit = _per_face(geometry.sunlit)
            face, face_gradient = face * lit, face_gradient * lit[..., None]
        missed = 1.0 - face
        missed_all = np.prod(missed, axis=-1)
        # d prod_f (1 - w_f) = - sum_f prod_{g != f} (1 - w_g) dw_f; written without dividing by (1 - w_f).
        ones = np.ones(missed.shape[:-1] + (1,))
        before = np.cumprod(np.concatenate([ones, missed[..., :-1]], axis=-1), axis=-1)
        after = np.cumprod(np.concatenate([ones, missed[..., :0:-1]], axis=-1), axis=-1)[..., ::-1]
        others = before * after
        seen = 1.0 - missed_all
        seen_gradient = np.einsum("...jf,...jfb->...jb", others, face_gradient)
        for name, per_camera in (("field_of_view", False), ("sun_exclusion", True)):
            if gates[name]:
                margin, gradient = margins[name], gradients[name]
                if per_camera:
                    margin, gradient = margin[..., None], gradient[..., None, :]
                weight, slope = smoothing.weight_and_slope(margin, widths[name])
                slope = slope[..., None] * gradient
                seen_gradient = seen_gradient * weight[..., None] + seen[..., None] * slope
                seen = seen * weight
        return seen, seen_gradient
