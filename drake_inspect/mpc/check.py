"""The independent check of a plan against eqs. 23-33 and the safety rows: the verdict no solver gives itself.

Shared by the project's program, the controller's safety policy and the literal transcription, so all
report feasibility the same way.  Its covariance is the reference propagation
(:mod:`~drake_inspect.mpc.reference`), not the program's rows.
"""

import numpy as np

from drake_inspect.mpc.keep_out import SafetyRows
from drake_inspect.mpc.params import VELOCITY_UNIT_KM_S, MpcParams, control_cost, terminal_penalty
from drake_inspect.mpc.reference import reference_traces
from drake_inspect.mpc.solution import MpcPlan, SolverStatus
from drake_inspect.mpc.terminal_set import NaturalMotionTerminalSet
from drake_inspect.sensing.model import MeasurementModel

#: A constraint holds if its violation is within this many constraint tolerances of its bound
#: (the solver's own tolerance applies to the scaled constraint, so it must count as holding).
CHECK_TOLERANCES = 10.0


class ConstraintCheck:
    """Checks a plan against the constraints of eqs. 23-33, independently of any solver.

    Shared by the project's program and the literal transcription, so both
    report feasibility the same way.

    Args:
        dynamics: (A_d, B_d), km, km/s, N.
        model: the measurement model the prediction uses.
        process_noise_km2: w, km^2.
        params: the bounds (km, N, km^2) and the constraint tolerance.
        safety: the between-sample and passive-safety rows (:func:`safety_rows`),
            checked as the groups "between_samples_distance" and
            "passive_safety_distance" (km); None checks eqs. 23-33 only, as the
            paper poses them (the literal transcription's check), and leaves
            both groups out of :meth:`violations`.
        state_min_distance_km: r_min against which the measured state itself (eq. 25 at k = 0,
            ``initial_distance``) is judged, km; None: params.min_distance_km.  A program planning with
            a keep-out margin passes the true r_min here: the margin is for the plan's states, which
            the plan can move, while the measured state inside r_min + delta_r but outside r_min is
            safe and no plan can change it (judged against the margin, every such step reported a
            converged, passing plan as infeasible).
        terminal_set: ``mpc.terminal_set: nmt``'s set (:class:`NaturalMotionTerminalSet`), checked on
            alpha_N as the groups "terminal_drift" (km/s) and "terminal_coast_distance" (km, the
            continuous one-orbit coast outside [r_min, r_max]); None (the paper) leaves both out.
    """

    def __init__(
        self,
        dynamics: tuple[np.ndarray, np.ndarray],
        model: MeasurementModel,
        process_noise_km2: float,
        params: MpcParams,
        safety: SafetyRows | None = None,
        *,
        time_step_s: float,
        state_min_distance_km: float | None = None,
        terminal_set: NaturalMotionTerminalSet | None = None,
    ):
        self._A, self._B = dynamics
        self._state_min_distance_km = params.min_distance_km if state_min_distance_km is None else state_min_distance_km
        self.model = model
        self._time_step_s = float(time_step_s)
        self._w = float(process_noise_km2)
        self.params = params
        self.safety = safety
        self.terminal_set = terminal_set

    def assess(
        self,
        state: np.ndarray,
        covariance_blocks: np.ndarray,
        plan: MpcPlan,
        reported: SolverStatus,
        ignore: tuple[str, ...] = (),
    ) -> tuple[dict[str, float], dict[str, bool], SolverStatus]:
        """(:meth:`violations`, :meth:`holds`, :meth:`status`) of a solver's returned ``plan``."""
        violations = self.violations(state, covariance_blocks, plan)
        holds = self.holds(violations, ignore)
        return violations, holds, self.status(reported, holds)

    @staticmethod
    def status(reported: SolverStatus, holds: dict[str, bool]) -> SolverStatus:
        """The solver's status, with "converged" kept only where every constraint holds (:meth:`holds`).

        A solver's "solved" is checked, not trusted (IPOPT's acceptable points,
        for one, may break constraints): a point that breaks one is what
        fmincon calls converged infeasible.
        """
        if reported == SolverStatus.CONVERGED and not all(holds.values()):
            return SolverStatus.INFEASIBLE
        return reported

    def violations(
        self, state: np.ndarray, covariance_blocks: np.ndarray, plan: MpcPlan, trace: np.ndarray | None = None
    ) -> dict[str, float]:
        """Largest violation of each constraint group at ``plan``, in the constraint's unit.

        Checked independently of the solver: the covariance is propagated
        through the Kalman map (eq. 32) of every block along the plan's
        positions (:func:`~drake_inspect.mpc.reference.reference_traces`), not through
        the program's channels; ``trace``, if given, is that propagation's
        :meth:`covariance_trace` (it saves doing it twice).  Keys: initial_state (km, km/s),
        dynamics_position (km), dynamics_velocity (km/s), thrust (N), initial_distance (km, eq. 25
        at k = 0: the given state inside r_min), min_distance (km, eq. 25 at k = 1..N),
        terminal_distance (km), terminal_covariance (km^2) and, with safety rows,
        between_samples_distance and passive_safety_distance (km, below r_min at
        the sub-samples of :meth:`between_sample_positions` and :meth:`passive_positions`) and, with
        a terminal set, terminal_drift (km/s) and terminal_coast_distance (km).
        Zero means satisfied.
        """
        p = self.params
        states, thrust = plan.states, plan.thrust_N
        distances = np.sqrt(np.einsum("ij,ij->i", states[:, :3], states[:, :3]))
        dynamics = np.abs(states[:-1] @ self._A.T + thrust @ self._B.T - states[1:]).max(axis=0).tolist()
        terminal_trace = (self.covariance_trace(covariance_blocks, plan) if trace is None else trace)[-1]
        violations = {
            "initial_state": float(np.abs(states[0] - state).max()),
            "dynamics_position": max(dynamics[:3]),
            "dynamics_velocity": max(dynamics[3:]),
            "thrust": max(0.0, float(np.abs(thrust).max()) - p.max_thrust_N),
            # Eq. 25 at k = 0 is the measured state's, which no plan changes; k = 1..N are the plan's.
            "initial_distance": max(0.0, self._state_min_distance_km - float(distances[0])),
            "min_distance": max(0.0, p.min_distance_km - float(distances[1:].min())),
            "terminal_distance": max(0.0, float(distances[-1]) - p.max_terminal_distance_km),
            "terminal_covariance": max(0.0, float(terminal_trace) - p.terminal_covariance_trace_km2),
        }
        if self.safety is not None:
            for name, positions in (
                ("between_samples_distance", self.between_sample_positions(plan)),
                ("passive_safety_distance", self.passive_positions(plan)),
            ):
                closest = float(np.linalg.norm(positions, axis=-1).min()) if positions.size else np.inf
                violations[name] = max(0.0, p.min_distance_km - closest)
        if self.terminal_set is not None:
            violations.update(self.terminal_set.violations(states[-1]))
        return violations

    def between_sample_positions(self, plan: MpcPlan) -> np.ndarray:
        """(N, K, 3) km: r(t_k + j dt/(K+1)), j = 1..K, along ``plan`` (its states and held thrust)."""
        stages = np.hstack([plan.states[:-1], plan.thrust_N])
        return np.einsum("jab,kb->kja", self.safety.between_samples, stages)

    def passive_positions(self, plan: MpcPlan) -> np.ndarray:
        """(N, L, 3) km: the zero-thrust drift from alpha_k, k = 1..N, at j dt/(K+1), j = 1..L."""
        return np.einsum("jab,kb->kja", self.safety.passive, plan.states[1:])

    def scaled_excess(self, plan: MpcPlan, terminal_trace_km2: float) -> dict[str, float]:
        """Per soft group, how far ``plan`` is past its bound in the program's scaled units (> 0: violated).

        Terminal distance |r_N|^2/r_max^2 - 1, terminal covariance tr Gamma_N/Gamma_f - 1 (with the
        given trace), keep-out rows 1 - |r|^2/r_min^2 at their closest sub-sample: the recovery
        program's slacks, as they must start for ``plan`` to be feasible.
        """
        p = self.params
        excess = {
            "terminal_distance": float(plan.states[-1, :3] @ plan.states[-1, :3]) / p.max_terminal_distance_km**2 - 1,
            "terminal_covariance": terminal_trace_km2 / p.terminal_covariance_trace_km2 - 1,
        }
        if self.safety is not None:
            for name, positions in (
                ("between_samples_distance", self.between_sample_positions(plan)),
                ("passive_safety_distance", self.passive_positions(plan)),
            ):
                if positions.size:
                    excess[name] = (
                        1 - float(np.einsum("...i,...i->...", positions, positions).min()) / p.min_distance_km**2
                    )
        return excess

    def holds(self, violations: dict[str, float], ignore: tuple[str, ...] = ()) -> dict[str, bool]:
        """Per constraint group of :meth:`violations`: is it met within tolerance?

        Tolerance: CHECK_TOLERANCES constraint tolerances of the group's own
        scale (its bound; 1 km for positions; 1 m/s for velocities, the
        program's velocity unit).
        """
        p = self.params
        tolerance = CHECK_TOLERANCES * p.constraint_tolerance
        scale = {
            "initial_state": VELOCITY_UNIT_KM_S,
            "dynamics_position": 1.0,
            "dynamics_velocity": VELOCITY_UNIT_KM_S,
            "thrust": p.max_thrust_N,
            "initial_distance": p.min_distance_km,
            "min_distance": p.min_distance_km,
            "terminal_distance": p.max_terminal_distance_km,
            "terminal_covariance": p.terminal_covariance_trace_km2,
            "between_samples_distance": p.min_distance_km,
            "passive_safety_distance": p.min_distance_km,
            # The drift row holds to the constraint tolerance in m/s, the program's velocity unit.
            "terminal_drift": VELOCITY_UNIT_KM_S,
            "terminal_coast_distance": p.min_distance_km,
        }
        if p.soft_terminal:
            # The soft bound is a penalty, not a constraint (terminal_slack measures it).
            ignore = tuple(ignore) + ("terminal_covariance",)
        return {name: value <= tolerance * scale[name] for name, value in violations.items() if name not in ignore}

    def reported(
        self, status: SolverStatus, covariance_blocks: np.ndarray, plan: MpcPlan, value: float, trace: np.ndarray
    ) -> tuple[float, np.ndarray]:
        """(J*, tr Gamma_k) as the solver gave them where it converged; elsewhere the plan's own.

        Away from an optimum a program's objective is not the cost of any plan
        (its covariance rows need not hold yet: 49% off at an iteration-limit
        stop of the paper run), so :meth:`cost_and_trace` re-evaluates eq. 22
        at the returned plan.
        """
        if status == SolverStatus.CONVERGED:
            return value, trace
        return self.cost_and_trace(covariance_blocks, plan)

    def cost(self, covariance_blocks: np.ndarray, plan: MpcPlan) -> float:
        """J of eq. 22 at ``plan``, with Gamma_k by Kalman propagation of every block: the value, re-evaluated."""
        return self.cost_and_trace(covariance_blocks, plan)[0]

    def cost_and_trace(self, covariance_blocks: np.ndarray, plan: MpcPlan) -> tuple[float, np.ndarray]:
        """(:meth:`cost`, :meth:`covariance_trace`) from one Kalman propagation along ``plan``."""
        p = self.params
        trace = self.covariance_trace(covariance_blocks, plan)
        cost = control_cost(plan.thrust_N, p) + p.covariance_weight_per_km2 * float(trace.sum())
        # The soft program's J: S Gamma_f rho_s sigma with sigma the slack the plan needs (0 for the hard bound).
        cost += terminal_penalty(trace[-1], p)
        return cost, trace

    def covariance_trace(self, covariance_blocks: np.ndarray, plan: MpcPlan) -> np.ndarray:
        """tr(Gamma_k), k = 0..N, by the reference propagation along ``plan`` from ``plan.start_time_s`` (km^2).

        :func:`~drake_inspect.mpc.reference.reference_traces`: where the channels are exact, the Kalman map
        with the isotropic v (every point measured); elsewhere the full blocks with the smooth gates the
        program predicts with.
        """
        return reference_traces(
            self.model,
            covariance_blocks,
            plan.states[1:, :3],
            plan.start_time_s,
            self._time_step_s,
            self._w,
            self.params,
        )
