"""Runs the inspection diagram with Drake's Simulator and turns its logs into per-step data."""

import csv
import dataclasses
import json
import time
from collections import Counter
from collections.abc import Callable
from importlib.metadata import version
from pathlib import Path

import numpy as np
from pydrake.systems.analysis import ResetIntegratorFromFlags, Simulator
from pydrake.systems.framework import EventStatus

from drake_inspect.hcw_plant import discretize_hcw
from drake_inspect.inspection_loop import BuildInspectionDiagram
from drake_inspect.mpc_program import SolverStatus, resolve_solver
from drake_inspect.scenario import Scenario

#: Columns of trajectory.csv, in order.
TRAJECTORY_COLUMNS = (
    "t_s", "r_x_km", "r_y_km", "r_z_km", "v_x_km_s", "v_y_km_s", "v_z_km_s", "u_x_N", "u_y_N", "u_z_N",
    "meas_var_km2", "cov_trace_km2", "value", "solver_status", "solve_time_s",
)  # fmt: skip
#: Sub-steps per dt for the continuous trajectory between samples (1 s at dt = 60 s).
_DENSE_SUBSTEPS = 60
#: The plant is integrated to this relative accuracy (the MPC's model is exact).
_INTEGRATOR_ACCURACY = 1e-10


@dataclasses.dataclass
class ClosedLoopRun:
    """One row per MPC step i: the data the controller used at t_i and what it did."""

    scenario: Scenario
    solver: str
    times_s: np.ndarray  # (M,) t_i, s
    states: np.ndarray  # (M, 6) x(t_i), km and km/s
    thrust_N: np.ndarray  # (M, 3) thrust applied on [t_i, t_i + dt), N
    measurement_variance_km2: np.ndarray  # (M,) v(x(t_i)) = Psi_0 of step i, km^2
    covariance_km2: np.ndarray  # (M, 9a) P(t_i) blocks, row-major, km^2
    covariance_trace_km2: np.ndarray  # (M,) tr P(t_i), km^2
    value: np.ndarray  # (M,) J* of step i
    solver_status: np.ndarray  # (M,) SolverStatus of step i
    solve_time_s: np.ndarray  # (M,) s
    iterations: np.ndarray  # (M,)
    points_km: np.ndarray  # (a, 3) true points of interest, km
    end_time_s: float  # t_f, s
    dense_times_s: np.ndarray  # (K,) s, the continuous trajectory between samples
    dense_positions_km: np.ndarray  # (K, 3) km
    wall_time_s: float  # s, simulating [0, t_f] (AdvanceTo and the final publish)
    build_time_s: float  # s, building the diagram and the Simulator, before wall_time_s

    def summary(self) -> dict:
        """The numbers of summary.json (units in the keys)."""
        p = self.scenario
        arc = np.diff(np.append(self.times_s, self.end_time_s))
        # |F|_2 is the delta-v of one steerable thruster; with the paper's per-axis bound the
        # thrust comes from three axis thrusters, whose propellant follows |F|_1.
        impulse = arc / p.plant.agent_mass_kg
        delta_v = float(np.sum(np.linalg.norm(self.thrust_N, axis=1) * impulse))
        delta_v_axes = float(np.sum(np.abs(self.thrust_N).sum(axis=1) * impulse))
        distances = np.linalg.norm(self.states[:, :3], axis=1)
        near = np.flatnonzero(distances <= 1.01 * p.mpc.min_distance_km)
        counts = Counter(int(s) for s in self.solver_status)
        return {
            "scenario": dataclasses.asdict(p),
            "solver": self.solver,
            "drake_version": version("drake"),
            "steps": len(self.times_s),
            "duration_s": self.end_time_s,
            "total_delta_v_m_s": delta_v,
            "total_delta_v_per_axis_sum_m_s": delta_v_axes,
            "time_to_within_1pct_of_r_min_s": float(self.times_s[near[0]]) if near.size else None,
            "final_covariance_trace_km2": float(self.covariance_trace_km2[-1]),
            "final_measurement_variance_km2": float(self.measurement_variance_km2[-1]),
            "min_distance_at_samples_km": float(distances.min()),
            "min_distance_continuous_km": float(np.linalg.norm(self.dense_positions_km, axis=1).min()),
            "max_thrust_N": float(np.abs(self.thrust_N).max()),
            "solver_status_counts": {SolverStatus(s).name: counts.get(int(s), 0) for s in SolverStatus},
            "solve_time_median_s": float(np.median(self.solve_time_s)),
            "solve_time_max_s": float(np.max(self.solve_time_s)),
            "wall_time_s": self.wall_time_s,
            "build_time_s": self.build_time_s,
        }

    def write_csv(self, path: Path) -> None:
        with open(path, "w", newline="") as stream:
            writer = csv.writer(stream)
            writer.writerow(TRAJECTORY_COLUMNS)
            for i in range(len(self.times_s)):
                writer.writerow(
                    [repr(float(self.times_s[i]))]
                    + [repr(float(v)) for v in self.states[i]]
                    + [repr(float(v)) for v in self.thrust_N[i]]
                    + [repr(float(self.measurement_variance_km2[i])), repr(float(self.covariance_trace_km2[i]))]
                    + [repr(float(self.value[i])), int(self.solver_status[i]), repr(float(self.solve_time_s[i]))]
                )

    def write_summary(self, path: Path) -> None:
        with open(path, "w") as stream:
            json.dump(self.summary(), stream, indent=2)


def run_closed_loop(scenario: Scenario, monitor: Callable[[float], None] | None = None) -> ClosedLoopRun:
    """Builds the diagram, simulates t in [0, t_f] and returns the per-step data.

    ``monitor(t)`` is called after every simulator step (e.g. a progress bar).
    Drake's loggers sample every dt before that instant's updates, so the
    sample at t_i holds the state and covariance the controller used at t_i,
    and the sample at t_{i+1} (or the final forced publish at t_f) holds the
    outputs of the solve at t_i.
    """
    scenario.validate()
    solver = resolve_solver(scenario.mpc.solver)
    build_start = time.perf_counter()
    diagram, loop, loggers = BuildInspectionDiagram(scenario)
    simulator = Simulator(diagram)
    dt = scenario.time_step_s
    ResetIntegratorFromFlags(simulator, "runge_kutta5", dt)
    simulator.get_mutable_integrator().set_target_accuracy(_INTEGRATOR_ACCURACY)
    if monitor is not None:

        def _monitor(context):
            monitor(context.get_time())
            return EventStatus.Succeeded()

        simulator.set_monitor(_monitor)
    context = simulator.get_mutable_context()
    end_time = scenario.duration_s
    start = time.perf_counter()
    build = start - build_start
    simulator.AdvanceTo(end_time)
    diagram.ForcedPublish(context)
    wall = time.perf_counter() - start

    def data(name):
        return loggers[name].FindLog(context).data().T

    M = scenario.num_steps
    times = loggers["state"].FindLog(context).sample_times()
    if len(times) < M + 1 or not np.allclose(times[:M], dt * np.arange(M)):
        raise RuntimeError("logger samples do not line up with the MPC steps")
    states = data("state")[:M]
    thrust = data("thrust")[1 : M + 1]
    dense_times, dense_positions = dense_trajectory(scenario, times[:M], states, thrust, end_time)
    return ClosedLoopRun(
        scenario=scenario,
        solver=solver,
        times_s=times[:M].copy(),
        states=states,
        thrust_N=thrust,
        measurement_variance_km2=data("measurement_variance")[:M, 0],
        covariance_km2=data("covariance")[:M],
        covariance_trace_km2=data("covariance_trace")[:M, 0],
        value=data("value")[1 : M + 1, 0],
        solver_status=data("solver_status")[1 : M + 1, 0].astype(int),
        solve_time_s=data("solve_time")[1 : M + 1, 0],
        iterations=data("iterations")[1 : M + 1, 0].astype(int),
        points_km=loop.sensor.points_km,
        end_time_s=end_time,
        dense_times_s=dense_times,
        dense_positions_km=dense_positions,
        wall_time_s=wall,
        build_time_s=build,
    )


def dense_trajectory(
    scenario: Scenario, times_s: np.ndarray, states: np.ndarray, thrust_N: np.ndarray, end_time_s: float
) -> tuple[np.ndarray, np.ndarray]:
    """Positions between samples by the exact ZOH propagator (1/60 of dt sub-steps)."""
    h = scenario.time_step_s / _DENSE_SUBSTEPS
    A, B = discretize_hcw(scenario.plant, h)
    dense_t, dense_r = [], []
    for i, (t, x, u) in enumerate(zip(times_s, states, thrust_N)):
        arc_end = times_s[i + 1] if i + 1 < len(times_s) else end_time_s
        steps = int(np.floor((arc_end - t) / h + 1e-9))
        for k in range(steps + (i + 1 == len(times_s))):
            dense_t.append(t + k * h)
            dense_r.append(x[:3])
            x = A @ x + B @ u
    return np.array(dense_t), np.array(dense_r)
