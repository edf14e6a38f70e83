"""The terminal set of natural motion (``mpc.terminal_set: nmt``): its program rows and the check's view of them.

With ``mpc.terminal_set: paper`` the terminal rows are eq. 26 (|r_N| <= r_max) and eq. 33, which admit
drifting states that leave them under zero thrust.  With ``nmt`` alpha_N must also lie on a closed
natural motion trajectory whose zero-thrust coast stays in [r_in, r_max] for all time, r_in = r_min +
keep_out_margin_km (the planning radius):

* **drift-free**, a linear row: ydot_N + 2 n x_N = 0 (x radial, y along-track).  ydot + 2 n x is a
  constant of the HCW free motion, and zero is the condition for a period-T orbit; the program carries
  it in m/s (its velocity unit), so the row holds to the solver's constraint tolerance in m/s
  (1e-6 m/s: an along-track drift of 3 * 1e-9 km/s * T = 17 mm per orbit).
* **the coast in the shell**, sampled rows on an ABSOLUTE time grid t_s = s h, h = T / M, M =
  :data:`COAST_SAMPLES` (87 s at the paper's orbit): r_j = r(t_N + tau_0 + j h), j = 0..M, tau_0 in
  [0, h) the time from t_N to the next grid time, so the rows' coefficients (exp(A_c tau_0) folded into
  them) are updated every solve.  Because the orbit is T-periodic and the grid absolute, the shifted
  plan (one coast step appended) meets the very same rows: the set is invariant for the program too,
  not only for the continuous check.

**Between-sample margin (proved, not the speed bound).**  A drift-free orbit is
r(t) = c + a cos(nt) + b sin(nt) with c = (0, y_c, 0) (x and z are harmonic at n, y - y_c too).

1. *Size.* With p = r(t) - c, the points c + p and c - p both lie on the orbit (half a period apart),
   so by the parallelogram law 2 |p|^2 + 2 |c|^2 = |c + p|^2 + |c - p|^2 <= 2 R^2, R = max_t |r(t)|:
   every |r(t) - c| <= R, and |c| <= R.  (The same identity bounds the speed: v(t) = n (r(t + T/4)
   - c), so |v| <= n R, half the "2 n r_max" one would guess from the ellipse's semi-axes (A, 2A, B):
   2 A <= R and B <= R give only n sqrt(4 A^2 + B^2) <= sqrt(2) n R.)
2. *Arc against chord.* Between two grid times t_j, t_{j+1} (angle Delta = 2 pi / M about the
   midpoint angle), with a' = r(mid) - c and the chord point chosen at lambda = sin(phi) / sin(Delta/2),
   arc - chord = a' (cos(phi) - cos(Delta/2)), so |arc - chord| <= R epsilon, epsilon = 1 - cos(pi / M)
   (1.2e-3 at M = 64).
3. *Outer.* |.| is convex, so on the chord |r| <= max(|r_j|, |r_{j+1}|) <= r_max (1 - epsilon) (the
   rows); then R <= r_max (1 - epsilon) + R epsilon, i.e. R <= r_max.
4. *Vertices.* The grid points are exact orbit points Delta apart, so r_{j-1} + r_{j+1} =
   2 cos(Delta) r_j + 2 (1 - cos Delta) c, hence r_j . (r_{j-1} + r_{j+1}) = 2 cos(Delta) |r_j|^2 +
   2 (1 - cos Delta) r_j . c.  With both products >= rho_c^2 (the chord rows) and |c| <= R <= r_max:
   cos(Delta) u^2 + (1 - cos Delta) r_max u >= rho_c^2 for u = |r_j|.  Choosing
   rho_c^2 = cos(Delta) u_0^2 + (1 - cos Delta) r_max u_0 makes every vertex |r_j| >= u_0.
5. *Inner.* On the chord r_j + lambda (r_{j+1} - r_j) the least |x|^2 is either at an end (>= u_0^2,
   item 4) or interior, where it is >= |m|^2 - |d|^2 = r_j . r_{j+1} >= rho_c^2 > u_0^2 (m, d the
   chord's midpoint and half-difference; |m . d| <= |d|^2 there).  So the arc stays outside
   u_0 - R epsilon >= r_in with u_0 = r_in + r_max epsilon (at the paper's r_min = 50 m, r_max = 1.5 km,
   M = 64: u_0 = 51.8 m, rho_c = 55.2 m; the speed bound n r_max h / 2 would need 74 m).

So the rows are, per grid time j = 0..M-1: |r_j| <= r_max (1 - epsilon) and r_j . r_{j+1} >= rho_c^2:
2 M quadratic rows on alpha_N, each divided by its bound squared like eq. 25 (the products' Hessians are
indefinite).  No sample row |r_j| >= rho is needed (item 4), and r_M (= r_0 on a drift-free orbit) enters
only through the last product.

The independent check (:meth:`NaturalMotionTerminalSet.violations`) does not trust these rows: it takes
alpha_N of the plan, its drift residual (m/s), and the coast over one period on a dense grid of
:data:`CHECK_SAMPLES` by the ZOH propagator (:func:`~drake_inspect.dynamics.zoh.sub_step_position_maps`),
bounding the continuous distance with the same chord argument at that grid's epsilon (sub-millimetre).
"""

from __future__ import annotations

import math

import numpy as np
from pydrake.solvers import MathematicalProgram, QuadraticConstraint

from drake_inspect.dynamics.hcw import HcwPlantParams, discretize_hcw
from drake_inspect.dynamics.zoh import sub_step_position_maps
from drake_inspect.mpc.params import VELOCITY_UNIT_KM_S, ProblemParams

#: M, the program's coast samples per orbit on the absolute grid (87 s at the paper's orbit).
COAST_SAMPLES = 64
#: The check's dense coast samples per orbit (1.4 s at the paper's orbit; epsilon = 2.9e-7).
CHECK_SAMPLES = 4096
#: The check's violation groups of the set (km/s and km); the recovery program leaves both out.
TERMINAL_SET_GROUPS = ("terminal_drift", "terminal_coast_distance")


def chord_epsilon(samples: int) -> float:
    """epsilon = 1 - cos(pi / M): the largest arc-to-chord distance per unit R on a grid of M per orbit."""
    return 1.0 - math.cos(math.pi / samples)


def drift_residual_km_s(states: np.ndarray, mean_motion_rad_s: float) -> np.ndarray:
    """ydot + 2 n x (km/s) of states (..., 6) km, km/s: zero on a drift-free HCW orbit, constant under coast."""
    states = np.asarray(states, dtype=float)
    return states[..., 4] + 2.0 * mean_motion_rad_s * states[..., 0]


def coast_distance_bounds(positions_km: np.ndarray, state: np.ndarray, mean_motion_rad_s: float, samples: int):
    """(lower, upper) km on |r(t)| over the orbit from M + 1 equispaced coast positions (M + 1, 3) of ``state``.

    The chord argument of the module docstring at this grid: lower = min_j min(|r_j|, sqrt(r_j . r_{j+1}))
    - R_c epsilon, upper = max_j |r_j| + R_c epsilon, with R_c the orbit's largest |r - c| (c = (0, y - 2
    xdot / n, 0), the ellipse's centre), itself bounded from the samples by max |r_j - c| / (1 - epsilon).
    Exact for a drift-free orbit; for a drift residual within the solver's tolerance the error is of the
    drift over one orbit (mm).
    """
    r = np.asarray(positions_km, dtype=float)
    epsilon = chord_epsilon(samples)
    centre = np.array([0.0, state[1] - 2.0 * state[3] / mean_motion_rad_s, 0.0])
    radius = float(np.linalg.norm(r - centre, axis=1).max()) / (1.0 - epsilon)
    distance = np.linalg.norm(r, axis=1)
    products = np.einsum("ja,ja->j", r[:-1], r[1:])
    closest = min(float(distance.min()), float(np.sqrt(max(products.min(), 0.0))))
    return closest - radius * epsilon, float(distance.max()) + radius * epsilon


class NaturalMotionTerminalSet:
    """alpha_N on a drift-free orbit whose coast stays in [r_in, r_max]: the rows and the check (module docstring).

    Args:
        plant: orbit (n, T).
        params: the planning bounds (r_in = min_distance_km with the margin already applied, r_max).
        samples: M, coast samples per orbit on the absolute grid.
    """

    def __init__(self, plant: HcwPlantParams, params: ProblemParams, samples: int = COAST_SAMPLES):
        self._plant = plant
        self.mean_motion_rad_s = plant.mean_motion_rad_s
        self.period_s = plant.orbital_period_s
        self.samples = int(samples)
        self.sample_step_s = self.period_s / self.samples
        self.inner_km = float(params.min_distance_km)
        self.outer_km = float(params.max_terminal_distance_km)
        epsilon = chord_epsilon(self.samples)
        cosine = math.cos(2.0 * math.pi / self.samples)
        # The rows' bounds (module docstring, items 3 and 4): every sample inside r_out, every vertex
        # outside u = r_in + r_max epsilon, which the chord rows at rho_c imply.
        self.sampled_outer_km = self.outer_km * (1.0 - epsilon)
        self.vertex_inner_km = self.inner_km + self.outer_km * epsilon
        u = self.vertex_inner_km
        self.chord_km = math.sqrt(u * u * cosine + (1.0 - cosine) * self.outer_km * u)
        if self.chord_km >= self.sampled_outer_km:
            raise ValueError(
                f"mpc.terminal_set nmt: the sampled shell [{self.chord_km:g}, {self.sampled_outer_km:g}] km is "
                f"empty (r_min + margin too close to r_max for {self.samples} samples per orbit)"
            )
        # r_j = maps[j] @ x, j = 0..M: the coast from a state x at a grid time.
        drift = sub_step_position_maps(plant, self.sample_step_s, self.samples)[:, :, :6]
        self._maps = np.concatenate([np.hstack([np.eye(3), np.zeros((3, 3))])[None], drift])
        check = sub_step_position_maps(plant, self.period_s / CHECK_SAMPLES, CHECK_SAMPLES)[:, :, :6]
        self._check_maps = np.concatenate([self._maps[:1], check])

    # ------------------------------------------------------------- the program
    def add_rows(self, prog: MathematicalProgram, terminal: np.ndarray, state_unit: np.ndarray) -> None:
        """Adds the drift row and the coast rows on xi_N (program units); :meth:`start` places them per solve.

        ``state_unit``: plant state / program state, entry by entry (km; km/s per m/s).
        """
        unit = np.asarray(state_unit, dtype=float)
        self._unit = unit
        n = self.mean_motion_rad_s
        # ydot + 2 n x = 0 in m/s: (unit_v / 1 m/s) xi_4 + 2 n (unit_x / 1 m/s) xi_0 = 0.
        row = np.zeros(6)
        row[0] = 2.0 * n * unit[0] / VELOCITY_UNIT_KM_S
        row[4] = unit[4] / VELOCITY_UNIT_KM_S
        prog.AddLinearEqualityConstraint(row[None], np.zeros(1), terminal)
        psd = QuadraticConstraint.HessianType.kPositiveSemidefinite
        indefinite = QuadraticConstraint.HessianType.kIndefinite
        self._rows = []
        for outer, chord in zip(*self._row_hessians(0.0)):
            self._rows.append(prog.AddQuadraticConstraint(outer, np.zeros(6), -np.inf, 1.0, terminal, psd))
            self._rows.append(prog.AddQuadraticConstraint(chord, np.zeros(6), 1.0, np.inf, terminal, indefinite))

    def _row_hessians(self, terminal_time_s: float) -> tuple[np.ndarray, np.ndarray]:
        """Q of the outer rows 0.5 xi' Q xi = |r_j|^2 / r_out^2 and the chord rows r_j . r_{j+1} / rho_c^2, j < M."""
        # r_j = maps[j] exp(A_c tau_0) D xi_N.
        maps = self._maps @ (self.phase_transition(terminal_time_s) * self._unit[None, :])
        first, second = maps[:-1], maps[1:]
        outer = 2.0 * first.swapaxes(1, 2) @ first / self.sampled_outer_km**2
        products = first.swapaxes(1, 2) @ second
        chord = (products + products.swapaxes(1, 2)) / self.chord_km**2
        return outer, chord

    def start(self, terminal_time_s: float) -> None:
        """Moves the coast rows to the absolute grid after t_N = ``terminal_time_s`` (s)."""
        outer, chord = self._row_hessians(terminal_time_s)
        types = (QuadraticConstraint.HessianType.kPositiveSemidefinite, QuadraticConstraint.HessianType.kIndefinite)
        for index, (row, Q) in enumerate(zip(self._rows, np.stack([outer, chord], axis=1).reshape(-1, 6, 6))):
            row.evaluator().UpdateCoefficients(Q, np.zeros(6), types[index % 2])

    def phase_offset_s(self, terminal_time_s: float) -> float:
        """tau_0 in [0, h), s: from t_N to the first grid time s h at or after it."""
        steps = math.ceil(terminal_time_s / self.sample_step_s - 1e-9)
        return max(0.0, steps * self.sample_step_s - terminal_time_s)

    def phase_transition(self, terminal_time_s: float) -> np.ndarray:
        """exp(A_c tau_0), (6, 6): the coast from t_N to the first grid time (the ZOH step's A_d at tau_0)."""
        tau = self.phase_offset_s(terminal_time_s)
        return discretize_hcw(self._plant, tau)[0] if tau > 1e-9 else np.eye(6)

    # --------------------------------------------------------------- the check
    def violations(self, terminal_state: np.ndarray) -> dict[str, float]:
        """The check's view of alpha_N (km, km/s), independent of the rows: keys of :data:`TERMINAL_SET_GROUPS`.

        terminal_drift: |ydot + 2 n x|, km/s; terminal_coast_distance: how far the continuous zero-thrust
        coast over one orbit leaves [r_in, r_max], km (:func:`coast_distance_bounds` on the dense grid).
        """
        state = np.asarray(terminal_state, dtype=float).reshape(6)
        lower, upper = self.coast_bounds(state)
        return {
            "terminal_drift": abs(float(drift_residual_km_s(state, self.mean_motion_rad_s))),
            "terminal_coast_distance": max(0.0, self.inner_km - lower, upper - self.outer_km),
        }

    def coast_bounds(self, state: np.ndarray) -> tuple[float, float]:
        """(lower, upper) km on the continuous |r(t)| of the one-orbit coast from ``state`` (dense grid)."""
        positions = self._check_maps @ np.asarray(state, dtype=float).reshape(6)
        return coast_distance_bounds(positions, state, self.mean_motion_rad_s, CHECK_SAMPLES)

    def sampled_positions(self, state: np.ndarray, terminal_time_s: float) -> np.ndarray:
        """(M + 1, 3) km: the program's coast samples r_j of ``state`` at t_N on the absolute grid."""
        return self._maps @ (self.phase_transition(terminal_time_s) @ np.asarray(state, dtype=float).reshape(6))

    def row_margins(self, state: np.ndarray, terminal_time_s: float) -> np.ndarray:
        """The program's rows at ``state`` (km, km/s) at t_N, each as bound-scaled slack (>= 0: met), (2 M + 1,).

        [drift residual in m/s, negated absolute; 1 - |r_j|^2 / r_out^2; r_j . r_{j+1} / rho_c^2 - 1], the
        same rows :meth:`add_rows` poses, evaluated in numpy (the set's membership test, e.g. to sample it).
        """
        r = self.sampled_positions(state, terminal_time_s)
        drift = -abs(float(drift_residual_km_s(state, self.mean_motion_rad_s))) / VELOCITY_UNIT_KM_S
        outer = 1.0 - np.einsum("ja,ja->j", r[:-1], r[:-1]) / self.sampled_outer_km**2
        chord = np.einsum("ja,ja->j", r[:-1], r[1:]) / self.chord_km**2 - 1.0
        return np.concatenate([[drift], outer, chord])


def terminal_set(plant: HcwPlantParams, params) -> NaturalMotionTerminalSet | None:
    """The scenario's set of natural motion (``params.terminal_set == "nmt"``, planning bounds), else None."""
    return NaturalMotionTerminalSet(plant, params) if params.terminal_set == "nmt" else None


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
