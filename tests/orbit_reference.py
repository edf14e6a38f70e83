"""An independent propagation of the orbital truth's force model, for the tests.

Written apart from drake_inspect.dynamics.orbit on purpose (its own gravity,
LVLH frame and integrator, textbook forms): classical fixed-step RK4 on the
target's and the agent's plain ECI states (no Encke offset), the agent's
thrust constant along the target's LVLH axes over each segment.  Plain Python
floats: on one state they run several times faster than small numpy arrays.
"""

import math

import numpy as np

MU_KM3_S2 = 398600.4418
R_E_KM = 6378.137
J2 = 1.08262668e-3


def gravity(x: float, y: float, z: float, j2: bool) -> tuple[float, float, float]:
    """-mu r / |r|^3, plus -(3/2) J2 mu R_E^2 / |r|^5 [x (1 - 5 z^2/r^2), y (1 - 5 z^2/r^2), z (3 - 5 z^2/r^2)]."""
    r2 = x * x + y * y + z * z
    r = math.sqrt(r2)
    k = -MU_KM3_S2 / (r2 * r)
    ax, ay, az = k * x, k * y, k * z
    if j2:
        c = -1.5 * J2 * MU_KM3_S2 * R_E_KM**2 / (r2 * r2 * r)
        s = 5.0 * z * z / r2
        ax, ay, az = ax + c * x * (1.0 - s), ay + c * y * (1.0 - s), az + c * z * (3.0 - s)
    return ax, ay, az


def _cross(a, b):
    return (a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0])


def _unit(a):
    n = math.sqrt(a[0] * a[0] + a[1] * a[1] + a[2] * a[2])
    return (a[0] / n, a[1] / n, a[2] / n)


def lvlh_axes(target) -> tuple:
    """The target's LVLH unit vectors (x, y, z) in ECI: x = R / |R|, z = R x V / |R x V|, y = z x x."""
    r, v = target[:3], target[3:]
    ex = _unit(r)
    ez = _unit(_cross(r, v))
    return ex, _cross(ez, ex), ez


def _derivatives(y, j2, thrust):
    # y: target (6) then agent (6); thrust: km/s^2 along the target's LVLH axes.
    ex, ey, ez = lvlh_axes(y[:6])
    gt = gravity(y[0], y[1], y[2], j2)
    ga = gravity(y[6], y[7], y[8], j2)
    fa = [ga[i] + thrust[0] * ex[i] + thrust[1] * ey[i] + thrust[2] * ez[i] for i in range(3)]
    return [y[3], y[4], y[5], *gt, y[9], y[10], y[11], *fa]


def propagate(target, agent, j2: bool, thrust_km_s2: np.ndarray, segment_s: float, steps_per_segment: int):
    """RK4 of both ECI states [km, km/s] over len(thrust) segments of ``segment_s``; returns (target, agent).

    ``thrust_km_s2`` (segments, 3): the agent's thrust acceleration along the target's LVLH axes.
    """
    h = segment_s / steps_per_segment
    y = [float(v) for v in (*target, *agent)]
    # Kahan-compensated update: adding ~1e-3 km increments to 6778 km states rounds at 1e-12 km per step,
    # which over 1e5 steps would swamp the relative motion's digits; the compensation carries them.
    carry = [0.0] * len(y)
    for thrust in np.asarray(thrust_km_s2, dtype=float).tolist():
        for _ in range(steps_per_segment):
            k1 = _derivatives(y, j2, thrust)
            k2 = _derivatives([a + 0.5 * h * b for a, b in zip(y, k1)], j2, thrust)
            k3 = _derivatives([a + 0.5 * h * b for a, b in zip(y, k2)], j2, thrust)
            k4 = _derivatives([a + h * b for a, b in zip(y, k3)], j2, thrust)
            increments = [h / 6.0 * (b + 2.0 * c + 2.0 * d + e) - k for b, c, d, e, k in zip(k1, k2, k3, k4, carry)]
            updated = [a + b for a, b in zip(y, increments)]
            carry = [(u - a) - b for u, a, b in zip(updated, y, increments)]
            y = updated
    return np.array(y[:6]), np.array(y[6:])


def relative_lvlh_state(target, agent, j2: bool) -> np.ndarray:
    """The agent's LVLH position and rotating-frame velocity [km, km/s] from the two ECI states.

    r = E (r_a - r_t), v = E (v_a - v_t) - omega x r with E the LVLH rows and
    omega = [|R| a_n / |h|, 0, |h| / |R|^2], a_n the target's gravity along the orbit normal.
    """
    target, agent = np.asarray(target, dtype=float), np.asarray(agent, dtype=float)
    E = np.array(lvlh_axes(target.tolist()))
    r = E @ (agent[:3] - target[:3])
    R = np.linalg.norm(target[:3])
    h = np.linalg.norm(np.cross(target[:3], target[3:]))
    a_n = float(np.dot(gravity(*target[:3], j2), E[2]))
    omega = np.array([R * a_n / h, 0.0, h / R**2])
    return np.concatenate([r, E @ (agent[3:] - target[3:]) - np.cross(omega, r)])


def kepler_propagate(state, time_s: float) -> np.ndarray:
    """The two-body ECI state [km, km/s] after ``time_s`` from ``state``: Lagrange's f and g, elliptic orbit.

    Kepler's equation in the change of eccentric anomaly dE (Battin 4.4):
    n t = dE + sigma_0 / sqrt(a) (1 - cos dE) - (1 - r_0 / a) sin dE, sigma_0 = r_0 . v_0 / sqrt(mu).
    """
    r0, v0 = np.asarray(state[:3], dtype=float), np.asarray(state[3:], dtype=float)
    r0_norm = float(np.linalg.norm(r0))
    a = 1.0 / (2.0 / r0_norm - float(v0 @ v0) / MU_KM3_S2)
    n = math.sqrt(MU_KM3_S2 / a**3)
    sigma0 = float(r0 @ v0) / math.sqrt(MU_KM3_S2)
    mean = n * time_s
    dE = mean
    for _ in range(50):
        residual = dE + sigma0 / math.sqrt(a) * (1 - math.cos(dE)) - (1 - r0_norm / a) * math.sin(dE) - mean
        slope = 1 + sigma0 / math.sqrt(a) * math.sin(dE) - (1 - r0_norm / a) * math.cos(dE)
        dE -= residual / slope
        if abs(residual) < 1e-15 * max(1.0, abs(mean)):
            break
    r_norm = a + (r0_norm - a) * math.cos(dE) + sigma0 * math.sqrt(a) * math.sin(dE)
    f = 1 - a / r0_norm * (1 - math.cos(dE))
    g = time_s + math.sqrt(a**3 / MU_KM3_S2) * (math.sin(dE) - dE)
    f_dot = -math.sqrt(MU_KM3_S2 * a) / (r_norm * r0_norm) * math.sin(dE)
    g_dot = 1 - a / r_norm * (1 - math.cos(dE))
    return np.concatenate([f * r0 + g * v0, f_dot * r0 + g_dot * v0])


def energy(state, j2: bool) -> float:
    """v^2 / 2 - U(r), km^2/s^2, U = mu / r (1 - J2 (R_E / r)^2 (3 z^2 / r^2 - 1) / 2): conserved in a static field."""
    r = float(np.linalg.norm(state[:3]))
    potential = MU_KM3_S2 / r
    if j2:
        potential *= 1.0 - J2 * (R_E_KM / r) ** 2 * (3.0 * (state[2] / r) ** 2 - 1.0) / 2.0
    return 0.5 * float(np.dot(state[3:], state[3:])) - potential
