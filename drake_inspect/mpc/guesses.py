"""The plans a solve starts from, and the plans made from thrust alone, by the prediction model.

The paper's first guess (zero thrust), the warm start (the previous plan shifted), the minimum-thrust
problem's approach, and ``mpc.seek_hidden_points``' guess toward a point no gradient leads to.
"""

from __future__ import annotations

import numpy as np

from drake_inspect.dynamics.zoh import stacked_propagation
from drake_inspect.mpc.params import MpcParams
from drake_inspect.mpc.solution import MpcPlan
from drake_inspect.sensing.model import MeasurementModel

#: mpc.seek_hidden_points: a point whose smooth weight stays below this along the plan is out of sight.
SEEK_WEIGHT = 1e-2


class PlanGuesses:
    """Plans over the horizon of ``params`` from thrust, by the exact ZOH model (A_d, B_d).

    Args:
        dynamics: (A_d, B_d), km, km/s, N.
        model: the measurement model (its inverse range for the approach; gates for the seek).
        params: the horizon N and the bounds (km, N, km^2).
        time_step_s: dt, s.
        horizon: the full-block program's HorizonCovariance (the seek evaluates plans with it); None
            for the channel program, which has no gates and so nothing to seek.
    """

    def __init__(
        self,
        dynamics: tuple[np.ndarray, np.ndarray],
        model: MeasurementModel,
        params: MpcParams,
        time_step_s: float,
        horizon=None,
    ):
        A, B = dynamics
        self._propagation = stacked_propagation(A, B, params.horizon_steps)
        self.model = model
        self.params = params
        self._time_step_s = float(time_step_s)
        self._horizon = horizon

    def from_thrust(self, state: np.ndarray, thrust: np.ndarray, start_time_s: float = 0.0) -> MpcPlan:
        """The plan that holds ``thrust`` ((N, 3), N) from ``state`` (km, km/s) at t (s), by the prediction model."""
        free, forced = self._propagation
        states = (free @ state + forced @ thrust.reshape(-1)).reshape(-1, 6)
        return MpcPlan(states=states, thrust_N=thrust.copy(), start_time_s=float(start_time_s))

    def zero_thrust(self, state: np.ndarray, start_time_s: float = 0.0) -> MpcPlan:
        """The paper's first guess: the current state propagated with zero thrust."""
        N = self.params.horizon_steps
        return self.from_thrust(np.asarray(state, float), np.zeros((N, 3)), start_time_s)

    def shifted(self, previous: MpcPlan, state: np.ndarray) -> MpcPlan:
        """Warm start after one step: drop beta_0, append zero thrust, re-propagate from ``state`` at t + dt.

        Re-propagating from the measured state keeps the guess dynamically
        consistent; in the nominal loop it equals the shifted previous states.
        """
        thrust = np.vstack([previous.thrust_N[1:], np.zeros((1, 3))])
        return self.from_thrust(np.asarray(state, float), thrust, previous.start_time_s + self._time_step_s)

    def approach(self, state: np.ndarray, num_eigenvalues: float, start_time_s: float = 0.0) -> MpcPlan:
        """A guess that meets every constraint from far away too, for "min_thrust_bound".

        The least-norm thrust that brings alpha_N onto the ray through the
        initial position, at a radius between r_min and the radius inside
        which tr(Gamma_N) <= Gamma_f whatever the prior (each of the
        ``num_eigenvalues`` eigenvalues ends below the largest eigenvalue of V_j at alpha_N,
        the noise model's :meth:`~drake_inspect.sensing.model.MeasurementModel.distance_for_variance`).
        Zero thrust, the paper's guess, misses the terminal constraints from
        afar, and the minimum-thrust problem does not recover from there.
        """
        p = self.params
        state = np.asarray(state, float)
        # A range-independent sensor (zeta = 0) meets the bound at any radius or at none.
        covariance_radius = self.model.distance_for_variance(p.terminal_covariance_trace_km2 / num_eigenvalues)
        outer = np.clip(covariance_radius, p.min_distance_km, p.max_terminal_distance_km)
        radius = 0.5 * (p.min_distance_km + outer)
        distance = np.linalg.norm(state[:3])
        direction = state[:3] / distance if distance > 0 else np.array([1.0, 0.0, 0.0])
        return self.from_thrust(state, self._thrust_reaching(state, radius * direction), start_time_s)

    def _thrust_reaching(self, state: np.ndarray, position_km: np.ndarray) -> np.ndarray:
        """(N, 3) N: the least-norm thrust that brings alpha_N from ``state`` to ``position_km`` (no bound)."""
        N = self.params.horizon_steps
        free, forced = self._propagation
        reach, drift = forced[6 * N : 6 * N + 3], free[6 * N : 6 * N + 3] @ state
        return np.linalg.lstsq(reach, position_km - drift, rcond=None)[0].reshape(N, 3)

    def seek(self, state: np.ndarray, covariance_blocks: np.ndarray, plan: MpcPlan) -> MpcPlan | None:
        """The guess of ``mpc.seek_hidden_points`` for ``plan`` from x(t_i), P(t_i); None where none is due.

        Due where the plan misses the terminal bound and its worst point j (largest tr(Gamma_N,j))
        has gamma_j < :data:`SEEK_WEIGHT` at every stage, but not at the goal: the mean of j's
        incident-face normals at t_N, at the plan's |r_N| kept inside [r_min + 10%, r_max].  The
        guess: the least-norm thrust (clipped to u_max) that brings alpha_N there.
        """
        p = self.params
        if not (p.seek_hidden_points and self._horizon is not None):
            return None
        state = np.asarray(state, dtype=float).reshape(6)
        if not np.isfinite(plan.states).all():
            return None
        self._horizon.set_start(plan.start_time_s, covariance_blocks)
        evaluation = self._horizon.evaluate(plan.states[1:, :3])
        if evaluation.traces[-1] <= p.terminal_covariance_trace_km2:
            return None
        worst = int(np.argmax(np.trace(evaluation.blocks[-1], axis1=1, axis2=2)))
        if evaluation.weights[:, worst].max() >= SEEK_WEIGHT:
            return None
        N = p.horizon_steps
        end_time = plan.start_time_s + N * self._time_step_s
        normal = self.model.geometry(end_time).normals[worst][self.model.target.face_mask[worst]].mean(axis=0)
        radius = np.clip(np.linalg.norm(plan.states[-1, :3]), 1.1 * p.min_distance_km, p.max_terminal_distance_km)
        goal = radius * normal / np.linalg.norm(normal)
        if self.model.visibility_weight(goal, end_time, p.smoothing)[worst] < SEEK_WEIGHT:
            # Not in sight from there either (unlit, or the sun in the camera's eye): no second solve.
            return None
        thrust = np.clip(self._thrust_reaching(state, goal), -p.max_thrust_N, p.max_thrust_N)
        return self.from_thrust(state, thrust, plan.start_time_s)
