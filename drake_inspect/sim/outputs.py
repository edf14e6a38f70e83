"""A run's files: trajectory.csv, points.csv, plans.csv, summary.json and, under an orbital truth, inertial.csv."""

from __future__ import annotations

import csv
import math
from pathlib import Path

import numpy as np

from drake_inspect.files import write_json
from drake_inspect.sim.closed_loop import ClosedLoopRun

#: The files :func:`write_run` writes, in order.
RUN_FILES = ("trajectory.csv", "summary.json", "points.csv", "plans.csv")
#: What it writes besides under an orbital truth (plant.model two_body or j2).
ORBITAL_RUN_FILES = ("inertial.csv",)

#: Columns of trajectory.csv, in order.
TRAJECTORY_COLUMNS = (
    "t_s", "r_x_km", "r_y_km", "r_z_km", "v_x_km_s", "v_y_km_s", "v_z_km_s", "u_x_N", "u_y_N", "u_z_N",
    "meas_var_km2", "cov_trace_km2", "value", "solver_status", "solve_time_s", "iterations",
    "plan_source", "terminal_slack", "points_visible", "shifted_feasible", "value_decrease", "tail_bound", "certified",
)  # fmt: skip
#: Columns of plans.csv, in order: one row per step t_i and stage k = 0..N of the plan followed at t_i (u at
#: stage N, which has no thrust, is nan).
PLANS_COLUMNS = (
    "t_s", "stage", "r_x_km", "r_y_km", "r_z_km", "v_x_km_s", "v_y_km_s", "v_z_km_s", "u_x_N", "u_y_N", "u_z_N",
    "plan_source",
)  # fmt: skip
#: Columns of points.csv, in order: one row per step and point, sorted by time then point.
POINTS_COLUMNS = (
    "t_s", "point", "visible", "p_xx_km2", "p_xy_km2", "p_xz_km2", "p_yy_km2", "p_yz_km2", "p_zz_km2",
    "err_x_km", "err_y_km", "err_z_km",
)  # fmt: skip
#: Columns of inertial.csv (orbital truths): both spacecraft's ECI states at each step t_i.
INERTIAL_COLUMNS = (
    "t_s", "target_x_km", "target_y_km", "target_z_km", "target_vx_km_s", "target_vy_km_s", "target_vz_km_s",
    "agent_x_km", "agent_y_km", "agent_z_km", "agent_vx_km_s", "agent_vy_km_s", "agent_vz_km_s",
)  # fmt: skip
#: Entries (row, column) of a 3x3 block written to points.csv: its upper triangle.
_UPPER_TRIANGLE = ((0, 0), (0, 1), (0, 2), (1, 1), (1, 2), (2, 2))


def write_trajectory_csv(run: ClosedLoopRun, path: Path) -> None:
    """trajectory.csv: one row per step t_i; ``u_*_N`` is the controller's command (see docs/outputs)."""
    with open(path, "w", newline="") as stream:
        writer = csv.writer(stream)
        writer.writerow(TRAJECTORY_COLUMNS)
        for i in range(len(run.times_s)):
            writer.writerow(
                [repr(float(run.times_s[i]))]
                + [repr(float(v)) for v in run.states[i]]
                + [repr(float(v)) for v in run.commanded_thrust_N[i]]
                + [repr(float(run.measurement_variance_km2[i])), repr(float(run.covariance_trace_km2[i]))]
                + [repr(float(run.value[i])), int(run.solver_status[i]), repr(float(run.solve_time_s[i]))]
                + [int(run.iterations[i])]
                + [run.plan_source[i], repr(float(run.terminal_slack[i])), int(run.visible[i].sum())]
                + [_flag(run.shifted_feasible[i]), repr(float(run.value_decrease[i]))]
                + [repr(float(run.tail_bound[i])), _flag(run.certified[i])]
            )


def _flag(value: float) -> str:
    """A 1/0 flag, or nan where it is undefined (the certificate's first step)."""
    return "nan" if math.isnan(value) else str(int(value))


def write_plans_csv(run: ClosedLoopRun, path: Path) -> None:
    """plans.csv: per step t_i and stage k the plan followed at t_i (alpha_k, beta_k), so that a check outside
    the project can verify every plan and the certificate; stage 0 is the state the controller saw at t_i."""
    num_stages = run.planned_states.shape[1]
    with open(path, "w", newline="") as stream:
        writer = csv.writer(stream)
        writer.writerow(PLANS_COLUMNS)
        for i, t in enumerate(run.times_s):
            for k in range(num_stages):
                thrust = run.planned_thrust_N[i, k] if k < num_stages - 1 else (math.nan,) * 3
                writer.writerow(
                    [repr(float(t)), k]
                    + [repr(float(v)) for v in run.planned_states[i, k]]
                    + [repr(float(v)) for v in thrust]
                    + [run.plan_source[i]]
                )


def write_points_csv(run: ClosedLoopRun, path: Path) -> None:
    """points.csv: per step and point the covariance block the controller used at t_i and estimate - truth."""
    blocks = run.covariance_km2.reshape(len(run.times_s), -1, 3, 3)
    errors = run.estimation_errors_km
    with open(path, "w", newline="") as stream:
        writer = csv.writer(stream)
        writer.writerow(POINTS_COLUMNS)
        for i, t in enumerate(run.times_s):
            for j in range(blocks.shape[1]):
                writer.writerow(
                    [repr(float(t)), j, int(run.visible[i, j])]
                    + [repr(float(blocks[i, j][entry])) for entry in _UPPER_TRIANGLE]
                    + [repr(float(v)) for v in errors[i, j]]
                )


def read_states_and_covariances(output_dir: str | Path) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(t_i (M,) s, x(t_i) (M, 6) km and km/s, P(t_i) (M, a, 3, 3) km^2) read back from a run's trajectory.csv
    and points.csv, each file once: what the controller used at every step (the CSVs hold every digit)."""
    output_dir = Path(output_dir)
    with open(output_dir / "trajectory.csv", newline="") as stream:
        rows = list(csv.DictReader(stream))
    times = np.array([float(row["t_s"]) for row in rows])
    states = np.array([[float(row[name]) for name in TRAJECTORY_COLUMNS[1:7]] for row in rows])
    with open(output_dir / "points.csv", newline="") as stream:
        points = list(csv.DictReader(stream))
    num_points = len(points) // len(rows)
    blocks = np.zeros((len(rows), num_points, 3, 3))
    upper = POINTS_COLUMNS[3:9]
    for index, point in enumerate(points):
        block = blocks[index // num_points, int(point["point"])]
        for (row, column), name in zip(_UPPER_TRIANGLE, upper):
            block[row, column] = block[column, row] = float(point[name])
    return times, states, blocks


def write_inertial_csv(run: ClosedLoopRun, path: Path) -> None:
    """inertial.csv: per step t_i the target's and the agent's ECI states, from the OrbitalPlant's ports.

    With trajectory.csv's thrust (along the target's LVLH axes) a check outside the project can replay the truth.
    """
    if run.inertial_states is None:
        raise ValueError("inertial.csv needs an orbital truth (plant.model two_body or j2)")
    with open(path, "w", newline="") as stream:
        writer = csv.writer(stream)
        writer.writerow(INERTIAL_COLUMNS)
        for t, row in zip(run.times_s, run.inertial_states):
            writer.writerow([repr(float(t))] + [repr(float(v)) for v in row])


def write_summary(run: ClosedLoopRun, path: Path) -> None:
    """summary.json: :meth:`ClosedLoopRun.summary`, strict JSON (NaN and inf as null)."""
    write_json(path, run.summary())


def write_run(run: ClosedLoopRun, output_dir: Path) -> list[Path]:
    """trajectory.csv, summary.json, points.csv, plans.csv and (orbital truths) inertial.csv into ``output_dir``
    (created if missing); returns their paths."""
    output_dir = Path(output_dir)
    output_dir.mkdir(parents=True, exist_ok=True)
    paths = [output_dir / name for name in RUN_FILES]
    write_trajectory_csv(run, paths[0])
    write_summary(run, paths[1])
    write_points_csv(run, paths[2])
    write_plans_csv(run, paths[3])
    if run.inertial_states is not None:
        paths.append(output_dir / ORBITAL_RUN_FILES[0])
        write_inertial_csv(run, paths[-1])
    return paths
