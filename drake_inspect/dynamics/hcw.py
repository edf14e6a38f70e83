"""Hill-Clohessy-Wiltshire relative motion: the orbit's parameters, the continuous and zero-order-hold
matrices (eqs. 8-11), the closed-form Clohessy-Wiltshire transition and natural-motion circumnavigations."""

import dataclasses
import math

import numpy as np
from pydrake.systems.analysis import DiscreteTimeApproximation
from pydrake.systems.primitives import LinearSystem

from drake_inspect.validation import require_positive

#: Thrust is in N and mass in kg, so F/m is in m/s^2; this turns it into km/s^2.
KM_PER_M = 1e-3


@dataclasses.dataclass
class HcwPlantParams:
    """Orbit of the target and mass of the agent (Table 1): what the HCW model needs."""

    # mu, km^3/s^2: Earth's gravitational parameter.
    gravitational_parameter_km3_s2: float = 398600.4418
    # a, km: the target orbit's semi-major axis, the radius of the circular orbit HCW linearizes about;
    # sets n = sqrt(mu / a^3) (the MPC's and the HCW plant's mean motion under every truth plant).
    semi_major_axis_km: float = 6778.0
    # m, kg: agent mass, B_c = [0; I_3] / m (thrust F in N).
    agent_mass_kg: float = 50.0

    def validate(self, prefix: str = "plant") -> None:
        require_positive(f"{prefix}.gravitational_parameter_km3_s2", self.gravitational_parameter_km3_s2)
        require_positive(f"{prefix}.semi_major_axis_km", self.semi_major_axis_km)
        require_positive(f"{prefix}.agent_mass_kg", self.agent_mass_kg)

    @property
    def mean_motion_rad_s(self) -> float:
        """n, rad/s: mean motion of the target, sqrt(mu / a^3)."""
        return math.sqrt(self.gravitational_parameter_km3_s2 / self.semi_major_axis_km**3)

    @property
    def orbital_period_s(self) -> float:
        """T, s: orbital period of the target, 2 pi / n."""
        return 2.0 * math.pi / self.mean_motion_rad_s


def hcw_continuous_matrices(params: HcwPlantParams) -> tuple[np.ndarray, np.ndarray]:
    """Returns (A_c, B_c) of the HCW equations, state in km and km/s, thrust in N."""
    n = params.mean_motion_rad_s
    A = np.zeros((6, 6))
    A[0:3, 3:6] = np.eye(3)
    A[3, 0] = 3.0 * n * n
    A[3, 4] = 2.0 * n
    A[4, 3] = -2.0 * n
    A[5, 2] = -n * n
    B = np.zeros((6, 3))
    B[3:6, :] = np.eye(3) * KM_PER_M / params.agent_mass_kg
    return A, B


def discretize_hcw(params: HcwPlantParams, time_step_s: float) -> tuple[np.ndarray, np.ndarray]:
    """Exact zero-order-hold discretization (A_d, B_d) of eqs. 10-11.

    A_d = exp(A_c dt), B_d = int_0^dt exp(A_c (dt - tau)) B_c dtau, computed by
    Drake's DiscreteTimeApproximation of the continuous LinearSystem.
    """
    require_positive("time_step_s", time_step_s)
    A, B = hcw_continuous_matrices(params)
    continuous = LinearSystem(A, B, np.eye(6), np.zeros((6, 3)))
    discrete = DiscreteTimeApproximation(continuous, time_step_s)
    return np.array(discrete.A()), np.array(discrete.B())


def clohessy_wiltshire_stm(mean_motion_rad_s: float, time_s: float) -> np.ndarray:
    """Closed-form Clohessy-Wiltshire state-transition matrix Phi(t) = exp(A_c t).

    Axes as in the paper: x radial, y along-track, z cross-track.
    """
    n = mean_motion_rad_s
    s, c = math.sin(n * time_s), math.cos(n * time_s)
    t = time_s
    return np.array(
        [
            [4 - 3 * c, 0, 0, s / n, 2 * (1 - c) / n, 0],
            [6 * (s - n * t), 1, 0, -2 * (1 - c) / n, (4 * s - 3 * n * t) / n, 0],
            [0, 0, c, 0, 0, s / n],
            [3 * n * s, 0, 0, c, 2 * s, 0],
            [-6 * n * (1 - c), 0, 0, -2 * s, 4 * c - 3, 0],
            [0, 0, -n * s, 0, 0, c],
        ]
    )


def natural_motion_circumnavigation(
    semi_minor_axis_km: float, phase_rad: float, mean_motion_rad_s: float
) -> np.ndarray:
    """Initial state [km, km/s] on the closed natural-motion circumnavigation (NMC).

    x(t) = b sin(nt + phi), y(t) = 2b cos(nt + phi), z(t) = 0.2 b sin(nt + phi),
    evaluated at t = 0 with velocities from the same expressions. b = 0.5 km,
    phi = 0 gives Table 1's x(t_0); phi = 90 deg is nearest the target (|r| = b
    in-plane), phi = 0 or 180 deg farthest (2b).
    """
    b = semi_minor_axis_km
    return natural_motion_state(b, 0.2 * b, 0.0, 0.0, phase_rad, mean_motion_rad_s)


def natural_motion_state(
    radial_amplitude_km: float,
    cross_track_amplitude_km: float,
    cross_track_phase_rad: float,
    along_track_centre_km: float,
    phase_rad: float,
    mean_motion_rad_s: float,
) -> np.ndarray:
    """A drift-free HCW state (km, km/s): x = A sin(theta), y = y_c + 2 A cos(theta), z = B sin(theta + psi).

    ``radial_amplitude_km`` A, ``cross_track_amplitude_km`` B, ``cross_track_phase_rad`` psi,
    ``along_track_centre_km`` y_c, ``phase_rad`` theta = n t: every closed natural motion trajectory.
    """
    A, B, psi, n = radial_amplitude_km, cross_track_amplitude_km, cross_track_phase_rad, mean_motion_rad_s
    s, c = math.sin(phase_rad), math.cos(phase_rad)
    sz, cz = math.sin(phase_rad + psi), math.cos(phase_rad + psi)
    return np.array([A * s, along_track_centre_km + 2 * A * c, B * sz, n * A * c, -2 * n * A * s, n * B * cz])
