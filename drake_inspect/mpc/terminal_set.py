"""The terminal set of natural motion (``mpc.terminal_set: nmt``): its program rows and the check's view of them.

With ``mpc.terminal_set: paper`` the terminal rows are eq. 26 (|r_N| <= r_max) and eq. 33, which admit
drifting states that leave them under zero thrust.  With ``nmt`` alpha_N must also lie on a closed
natural motion trajectory whose zero-thrust coast stays in [r_in, r_outer] for all time, r_in = r_min +
keep_out_margin_km (the planning radius), r_outer = r_max (or less, see ``covariance_reach_km``):

* **drift-free**, a linear row: ydot_N + 2 n x_N = 0 (x radial, y along-track).  ydot + 2 n x is a
  constant of the HCW free motion, and zero is the condition for a period-T orbit; the program carries
  it in m/s (its velocity unit), so the row holds to the solver's constraint tolerance in m/s
  (1e-6 m/s: an along-track drift of 3 * 1e-9 km/s * T = 17 mm per orbit).
* **centred on the target**, a linear row: y_N - 2 xdot_N / n = 0, the along-track centre y_c of the
  drift-free ellipse (also a constant of the free motion).  A subset of the closed natural motion
  trajectories (the offset ones, which need not circle the target, are left out), and the one that
  makes the next condition closed-form.
* **the coast in the shell, in closed form** (no sampling, so no between-sample margin): on a
  drift-free centred orbit the coast from alpha_N is exactly

      r(t_N + tau) = a cos(n tau) + b sin(n tau),   a = r_N,  b = v_N / n

  (the CW solution with ydot_0 = -2 n x_0 and y_0 = 2 xdot_0 / n), so |r|^2 = q' G q with
  q = (cos, sin) and the Gram matrix G = [[a.a, a.b], [a.b, b.b]]: over a period |r|^2 sweeps exactly
  [lambda_min(G), lambda_max(G)].  The coast stays in [r_in, r_outer] for all time iff
  r_in^2 I <= G <= r_outer^2 I (r_outer = r_max, or less: ``covariance_reach_km``).  The eigenvalues of
  G / rho^2 - I are (s + t -+ sqrt((s - t)^2 + 4 w^2)) / 2 with s = |a|^2 / rho^2 - 1, t = |b|^2 / rho^2 -
  1, w = a.b / rho^2, so two rows (:func:`shell_rows`), each scaled by its bound squared like eq. 25:
  s + t - h >= 0 at rho = r_in and -(s + t) - h >= 0 at rho = r_outer, h = sqrt((s - t)^2 + 4 w^2 +
  sigma^2).  sigma = :data:`SHELL_SMOOTHING` keeps them smooth on a circle at the bound (where the
  exact eigenvalue has no gradient) and only tightens them (h grows): a circle must then be (1 + sigma/4)
  rho, 12.5 cm more at 50 m.  Along the coast (a, b) turn by the rotation of angle n tau and G by a
  congruence with it, so its eigenvalues, and the rows, are constant: the set is invariant exactly, for
  the program and for the continuous check, and the shifted plan (one coast step appended) meets the
  same rows.

Why not sampled rows: sampling the coast at M = 64 times per orbit on an absolute grid (so the shifted
plan meets the same samples), with a proven between-sample margin, is what this module first did (at
55cbc55: outer samples at r_max (1 - eps), chord products r_j . r_{j+1} >= rho_c^2, eps = 1 - cos(pi/M)).
Its 128 quadratic rows cost SNOPT several times the iterations of the closed form on safe.yaml (median
106 against 21 to 30 per warm-started solve over 25 steps of the same sitting; 446 against 115 ms median
over 20 closed-loop steps), and its margin (rho_c = 55.2 m at r_min = 50 m) kept the orbit off the
sphere.

The independent check (:meth:`NaturalMotionTerminalSet.violations`) does not trust these rows: it takes
alpha_N of the plan, its drift residual (m/s), and the coast over one period on a dense grid of
:data:`CHECK_SAMPLES` by the ZOH propagator (:func:`~drake_inspect.dynamics.zoh.sub_step_position_maps`),
bounding the continuous distance between grid points by the chord argument of
:func:`coast_distance_bounds` (to 0.1 mm).  It does not assume the centring: any drift-free orbit
whose coast stays in the shell passes.
"""

from __future__ import annotations

import math

import numpy as np
from pydrake.solvers import MathematicalProgram

from drake_inspect.dynamics.hcw import HcwPlantParams
from drake_inspect.mpc.horizon import with_analytic_jacobian
from drake_inspect.mpc.keep_out import coast_position_maps
from drake_inspect.mpc.params import VELOCITY_UNIT_KM_S, ProblemParams

#: The check's dense coast samples per orbit (0.68 s at the paper's orbit; epsilon = 7.4e-8, so the
#: continuous bound is within 0.11 mm at r_max = 1.5 km, below the distance's tolerance, 0.5 mm at 50 m).
CHECK_SAMPLES = 8192
#: sigma of the shell rows' square root (scaled by the bound squared): smooth where G = rho^2 I (a
#: circular orbit on the bound, where the exact rows have no gradient), at the price of a radius
#: (1 + sigma / 4) rho, a relative 2.5e-3 (12.5 cm at r_min = 50 m, 0.39 m inside the 155.48 m reach), on
#: the safe side.  The rows' curvature at a circle is 1 / sigma: the closed loop ends riding the keep-out
#: sphere onto such a circle, and at sigma = 1e-3 SNOPT's quasi-Newton Hessian could not follow it
#: (paper.yaml with nmt, 3 orbits: 66% of the solves at Table 1's 200-iteration limit, median 200 major
#: iterations; at 1e-2: 0.7%, median 21; between 5e-3 and 2e-2 alike).  docs/stability.md, "The shell
#: rows' smoothing", has the table and its command.
SHELL_SMOOTHING = 1e-2
#: The check's violation groups of the set (km/s and km); the recovery program leaves both out.
TERMINAL_SET_GROUPS = ("terminal_drift", "terminal_coast_distance")


def chord_epsilon(samples: int) -> float:
    """epsilon = 1 - cos(pi / M): the largest arc-to-chord distance per unit R on a grid of M per orbit."""
    return 1.0 - math.cos(math.pi / samples)


def drift_residual_km_s(states: np.ndarray, mean_motion_rad_s: float) -> np.ndarray:
    """ydot + 2 n x (km/s) of states (..., 6) km, km/s: zero on a drift-free HCW orbit, constant under coast."""
    states = np.asarray(states, dtype=float)
    return states[..., 4] + 2.0 * mean_motion_rad_s * states[..., 0]


def shell_rows(ab_km: np.ndarray, inner_km: float, outer_km: float) -> tuple[np.ndarray, np.ndarray]:
    """The two shell rows (>= 0 where met) at (a, b) = (r_N, v_N / n), km, and their Jacobian (2, 6) in (a, b).

    Per bound rho, s = |a|^2/rho^2 - 1, t = |b|^2/rho^2 - 1, w = a.b/rho^2 and
    h = sqrt((s - t)^2 + 4 w^2 + SHELL_SMOOTHING^2): the eigenvalues of G/rho^2 - I are (s + t -+ sqrt(
    (s - t)^2 + 4 w^2)) / 2, so s + t - h >= 0 at r_in gives lambda_min(G) >= r_in^2 and -(s + t) - h >= 0
    at r_max gives lambda_max(G) <= r_max^2 (module docstring).
    """
    a, b = ab_km[:3], ab_km[3:]
    values, jacobian = [], []
    zero = np.zeros(3)
    for bound, sign in ((inner_km, 1.0), (outer_km, -1.0)):
        s, t, w = a @ a / bound**2 - 1.0, b @ b / bound**2 - 1.0, a @ b / bound**2
        ds = np.concatenate([2.0 * a, zero]) / bound**2
        dt = np.concatenate([zero, 2.0 * b]) / bound**2
        dw = np.concatenate([b, a]) / bound**2
        h = math.sqrt((s - t) ** 2 + 4.0 * w * w + SHELL_SMOOTHING**2)
        dh = ((s - t) * (ds - dt) + 4.0 * w * dw) / h
        values.append(sign * (s + t) - h)
        jacobian.append(sign * (ds + dt) - dh)
    return np.array(values), np.array(jacobian)


def orbit_extremes_km(state: np.ndarray, mean_motion_rad_s: float) -> tuple[float, float]:
    """(closest, farthest) km over the centred drift-free orbit through ``state`` (km, km/s).

    The square roots of the eigenvalues of the Gram matrix of (a, b) = (r, v / n) (module docstring).
    """
    state = np.asarray(state, dtype=float).reshape(6)
    a, b = state[:3], state[3:] / mean_motion_rad_s
    closest, farthest = np.sqrt(np.linalg.eigvalsh(np.array([[a @ a, a @ b], [a @ b, b @ b]])))
    return float(closest), float(farthest)


def coast_distance_bounds(positions_km: np.ndarray, state: np.ndarray, mean_motion_rad_s: float, samples: int):
    """(lower, upper) km on |r(t)| over the orbit from M + 1 equispaced coast positions (M + 1, 3) of ``state``.

    A drift-free orbit is r = c + a cos + b sin, c = (0, y - 2 xdot / n, 0).  Between two grid points
    (angle Delta = 2 pi / M) the arc is within R_c epsilon of the chord, epsilon = 1 - cos(pi / M), R_c =
    max |r - c| (the chord point at lambda = sin(phi) / sin(Delta / 2) differs from the arc point by
    (r_mid - c)(cos(phi) - cos(Delta / 2))).  So lower = the chords' least distance from the target
    (each segment's closest point, exactly) - R_c epsilon and upper = max_j |r_j| + R_c epsilon (|.| is
    convex: a chord's farthest point is an end), with R_c bounded from the samples by
    max |r_j - c| / (1 - epsilon).  Exact for a drift-free orbit.
    """
    r = np.asarray(positions_km, dtype=float)
    epsilon = chord_epsilon(samples)
    centre = np.array([0.0, state[1] - 2.0 * state[3] / mean_motion_rad_s, 0.0])
    radius = float(np.linalg.norm(r - centre, axis=1).max()) / (1.0 - epsilon)
    start, step = r[:-1], np.diff(r, axis=0)
    squared = np.maximum(np.einsum("ja,ja->j", step, step), np.finfo(float).tiny)
    along = np.clip(-np.einsum("ja,ja->j", start, step) / squared, 0.0, 1.0)
    closest = float(np.linalg.norm(start + along[:, None] * step, axis=1).min())
    return closest - radius * epsilon, float(np.linalg.norm(r, axis=1).max()) + radius * epsilon


class NaturalMotionTerminalSet:
    """alpha_N on a drift-free orbit whose coast stays in [r_in, r_max]: the rows and the check (module docstring).

    Args:
        plant: orbit (n, T).
        params: the planning bounds (r_in = min_distance_km with the margin already applied, r_max).
        covariance_reach_km: where the terminal covariance bound has a closed-form reach (the isotropic
            model, :func:`~drake_inspect.mpc.terminal_covariance.covariance_reach_km`), the shell's outer
            radius is the smaller of r_max and it, so that the bound is invariant with the set too.
    """

    def __init__(self, plant: HcwPlantParams, params: ProblemParams, covariance_reach_km: float | None = None):
        self.mean_motion_rad_s = plant.mean_motion_rad_s
        self.period_s = plant.orbital_period_s
        self.inner_km = float(params.min_distance_km)
        self.outer_km = float(params.max_terminal_distance_km)
        if covariance_reach_km is not None:
            self.outer_km = min(self.outer_km, float(covariance_reach_km))
        if self.outer_km <= self.inner_km:
            raise ValueError(
                f"mpc.terminal_set nmt: the shell [{self.inner_km:g}, {self.outer_km:g}] km is empty (r_min + "
                "delta_r against r_max and, for a hard isotropic Gamma_f, the range within which it is reachable)"
            )
        # r(j T / M) = maps[j] @ alpha, j = 0..M: the check's dense one-orbit coast, by the ZOH propagator.
        coast = coast_position_maps(plant, CHECK_SAMPLES)
        self._check_maps = np.concatenate([np.hstack([np.eye(3), np.zeros((3, 3))])[None], coast])

    # ------------------------------------------------------------- the program
    def add_rows(self, prog: MathematicalProgram, terminal: np.ndarray, state_unit: np.ndarray) -> None:
        """Adds the drift and centre rows and the six shell rows on xi_N (program units).

        ``state_unit``: plant state / program state, entry by entry (km; km/s per m/s).
        """
        unit = np.asarray(state_unit, dtype=float)
        n = self.mean_motion_rad_s
        # ydot + 2 n x = 0 in m/s: (unit_v / 1 m/s) xi_4 + 2 n (unit_x / 1 m/s) xi_0 = 0.
        drift = np.zeros(6)
        drift[0] = 2.0 * n * unit[0] / VELOCITY_UNIT_KM_S
        drift[4] = unit[4] / VELOCITY_UNIT_KM_S
        # y - 2 xdot / n = 0 in the position unit.
        centre = np.zeros(6)
        centre[1] = 1.0
        centre[3] = -2.0 * unit[3] / (n * unit[1])
        prog.AddLinearEqualityConstraint(np.vstack([drift, centre]), np.zeros(2), terminal)
        # (a, b) = (r, v / n) = E xi_N, km.
        self._gram_map = np.diag(unit) / np.array([1.0] * 3 + [n] * 3)
        prog.AddConstraint(
            with_analytic_jacobian(self._shell_rows), np.zeros(2), np.full(2, np.inf), terminal
        ).evaluator().set_description("terminal_set_shell")

    def _shell_rows(self, scaled_terminal: np.ndarray, with_jacobian: bool) -> tuple[np.ndarray, np.ndarray]:
        values, jacobian = shell_rows(self._gram_map @ scaled_terminal, self.inner_km, self.outer_km)
        return values, jacobian @ self._gram_map

    # --------------------------------------------------------------- the check
    def violations(self, terminal_state: np.ndarray) -> dict[str, float]:
        """The check's view of alpha_N (km, km/s), independent of the rows: keys of :data:`TERMINAL_SET_GROUPS`.

        terminal_drift: |ydot + 2 n x|, km/s; terminal_coast_distance: how far the continuous zero-thrust
        coast over one orbit leaves [r_in, r_outer], km (:func:`coast_distance_bounds` on the dense grid),
        of the orbit alpha_N lies on: alpha_N with ydot set to -2 n x.  The drift the drift row's tolerance
        allows (1e-8 km/s at ten constraint tolerances) moves the coast by up to 3 * 1e-8 km/s * T = 0.17 m
        in one orbit, far past the distance's own tolerance (0.5 mm at r_min = 50 m), so each group
        judges its own part: the residual by terminal_drift, the orbit's shell by the distance.
        """
        state = np.asarray(terminal_state, dtype=float).reshape(6)
        drift = float(drift_residual_km_s(state, self.mean_motion_rad_s))
        orbit = state.copy()
        orbit[4] -= drift
        lower, upper = self.coast_bounds(orbit)
        return {
            "terminal_drift": abs(drift),
            "terminal_coast_distance": max(0.0, self.inner_km - lower, upper - self.outer_km),
        }

    def coast_bounds(self, state: np.ndarray) -> tuple[float, float]:
        """(lower, upper) km on the continuous |r(t)| of the one-orbit coast from ``state`` (dense grid)."""
        positions = self._check_maps @ np.asarray(state, dtype=float).reshape(6)
        return coast_distance_bounds(positions, state, self.mean_motion_rad_s, CHECK_SAMPLES)

    def row_margins(self, state: np.ndarray) -> np.ndarray:
        """The program's rows at ``state`` (km, km/s), each >= 0 where met, (8,): the set's membership test.

        [-|drift| (m/s), -|y_c| (km), the six shell rows] as :meth:`add_rows` poses them, in numpy.
        """
        state = np.asarray(state, dtype=float).reshape(6)
        n = self.mean_motion_rad_s
        drift = abs(float(drift_residual_km_s(state, n))) / VELOCITY_UNIT_KM_S
        centre = abs(state[1] - 2.0 * state[3] / n)
        shell, _ = shell_rows(state / np.array([1.0] * 3 + [n] * 3), self.inner_km, self.outer_km)
        return np.concatenate([[-drift, -centre], shell])


def terminal_set(
    plant: HcwPlantParams, params, covariance_reach_km: float | None = None
) -> NaturalMotionTerminalSet | None:
    """The scenario's set of natural motion (``params.terminal_set == "nmt"``, planning bounds), else None."""
    if params.terminal_set != "nmt":
        return None
    return NaturalMotionTerminalSet(plant, params, covariance_reach_km)
