"""The paper's initial-condition feasibility mesh, plus a solver-independent thrust answer.

Each initial condition is a natural-motion circumnavigation (b, phi).  For it,
the first horizon is solved once with the paper's program and settings (zero-
thrust guess, Table 1), and once with the same constraints but the per-axis
thrust bound as the variable to minimize: u*, the smallest bound for which the
first-horizon constraints can be met.  The paper's thrust-infeasible region is
an artefact of fmincon returning points outside its bounds; {u* > u_max} is
the region where no solver can meet every constraint with u_max.

The sweep is embarrassingly parallel.  Every solve is a deterministic function
of (b, phi) (fresh guess, fixed settings), so the rows do not depend on the
number of workers or the order they finish in; the CSV is written as rows
arrive and sorted by (b, phi) at the end.
"""

from __future__ import annotations

import dataclasses
import json
import math
import sys
from collections import Counter
from collections.abc import Callable
from pathlib import Path

import numpy as np

from drake_inspect.dynamics.hcw import natural_motion_circumnavigation
from drake_inspect.mpc.channels import channels_needed
from drake_inspect.mpc.program import InspectionMpcProgram
from drake_inspect.mpc.solution import SolverStatus
from drake_inspect.scenario import Scenario
from drake_inspect.sensing.model import MeasurementModel
from drake_inspect.studies.rows import RowTable, read_rows
from drake_inspect.studies.sweep import run_sweep
from drake_inspect.studies.workers import Sweep
from drake_inspect.validation import require_positive, require_positive_int

#: The constraints the paper maps one by one (its Fig. 10), as constraint_violations keys.
CONSTRAINTS = ("thrust", "min_distance", "terminal_distance", "terminal_covariance")
#: The maps drawn from mesh.csv (drake_inspect.viz.mesh_figures): removed when new rows replace it.
FIGURE_FILES = ("value_function.png", "solver_status.png", "constraint_feasibility.png", "min_thrust_needed.png")


@dataclasses.dataclass(frozen=True)
class MeshGrid:
    """The (b, phi) grid; both ends of each range are included."""

    b_km: tuple[float, ...]  # semi-minor axes b, km, increasing
    phi_deg: tuple[float, ...]  # in-plane phases phi, deg, increasing

    def points(self) -> list[tuple[float, float]]:
        """Every (b, phi), sorted by b then phi: the CSV's row order."""
        return [(b, phi) for b in self.b_km for phi in self.phi_deg]

    @property
    def size(self) -> int:
        return len(self.b_km) * len(self.phi_deg)


#: The paper's mesh (Fig. 10): b in [0.05, 10] km at 40 points, phi in [0, 360] deg at 37, ends included.
PAPER_GRID = {"b_range": (0.05, 10.0), "b_points": 40, "phi_range": (0.0, 360.0), "phi_points": 37}


def make_grid(
    b_range_km: tuple[float, float] = PAPER_GRID["b_range"],
    b_points: int = PAPER_GRID["b_points"],
    phi_range_deg: tuple[float, float] = PAPER_GRID["phi_range"],
    phi_points: int = PAPER_GRID["phi_points"],
) -> MeshGrid:
    """Evenly spaced b (km) and phi (deg), ends included; the default is 40 x 37 over the paper's ranges."""
    require_positive_int("b_points", b_points)
    require_positive_int("phi_points", phi_points)
    b_min, b_max = (float(v) for v in b_range_km)
    phi_min, phi_max = (float(v) for v in phi_range_deg)
    require_positive("b_range minimum", b_min)
    for name, low, high, count in (("b_range", b_min, b_max, b_points), ("phi_range", phi_min, phi_max, phi_points)):
        if not (math.isfinite(low) and math.isfinite(high)) or low > high:
            raise ValueError(f"{name} must be finite with MIN <= MAX, got {low:g} {high:g}")
        if count > 1 and low == high:
            raise ValueError(f"{name} MIN == MAX ({low:g}) needs exactly 1 point, got {count}")
    return MeshGrid(
        b_km=tuple(float(v) for v in np.linspace(b_min, b_max, b_points)),
        phi_deg=tuple(float(v) for v in np.linspace(phi_min, phi_max, phi_points)),
    )


@dataclasses.dataclass
class MeshRow:
    """One initial condition's results (one CSV row)."""

    b_km: float  # NMC semi-minor axis b, km
    phi_deg: float  # NMC in-plane phase phi, deg
    initial_distance_km: float  # |r(t_0)|, km (b at phi = 90 deg, 2b at 0 or 180 deg)
    solver_status: int  # SolverStatus of the first-horizon solve (fmincon numbering)
    value: float  # J* of that solve (eq. 22), whatever its status
    solve_time_s: float  # wall time inside that solver call, s
    thrust_ok: bool  # |beta_k|_inf <= u_max at the returned point
    min_distance_ok: bool  # |r_k| >= r_min, k = 0..N
    terminal_distance_ok: bool  # |r_N| <= r_max
    terminal_covariance_ok: bool  # tr(Gamma_N) <= Gamma_f (full Kalman propagation)
    min_thrust_needed_N: float  # u*, N: smallest per-axis bound with a verified feasible plan; NaN if none found
    # The returned plan passes every group of the independent check (MpcSolution.plan_passes, the measured
    # state's own keep-out apart), whatever the status: a feasible plan exists even where the solver stopped
    # at its iteration limit (with mpc.terminal_set nmt, also its groups, which the four above leave out).
    plan_passes: bool = False

    @property
    def key(self) -> tuple[float, float]:
        return (self.b_km, self.phi_deg)


#: How mesh rows are stored; the CSV's columns are MeshRow's fields, booleans written 1 (holds) or 0 (violated).
MESH_TABLE = RowTable.of(MeshRow, key=("b_km", "phi_deg"))
MESH_COLUMNS = MESH_TABLE.columns


def _max_thrust(plan) -> float:
    return float(np.abs(plan.thrust_N).max()) if plan.thrust_N.size else 0.0


class InitialConditionEvaluator:
    """Both first-horizon programs of one scenario, built once; evaluates any (b, phi).

    Args:
        scenario: Table 1 (or a variant); its initial_state is ignored.
        solver: the solver of the paper's solve, "snopt" or "ipopt"; the
            scenario's if None.  u* is always solved with SNOPT (IPOPT stalls on
            the minimum-thrust problem); where SNOPT is missing, with IPOPT.
    """

    def __init__(self, scenario: Scenario, solver: str | None = None):
        scenario.validate()
        mpc = dataclasses.replace(scenario.mpc, solver=solver or scenario.mpc.solver)
        self.scenario = scenario
        model = MeasurementModel.from_scenario(scenario)
        num_points = model.num_points
        prior = np.asarray(scenario.estimator.initial_covariance_km2, float)
        self.covariance_blocks = np.repeat(prior[None], num_points, axis=0)
        channels = channels_needed(self.covariance_blocks)
        args = (scenario.plant, model, scenario.estimator.process_noise_km2)
        self.program = InspectionMpcProgram(*args, mpc, scenario.time_step_s, channels)
        self.min_thrust_program = InspectionMpcProgram(
            *args,
            dataclasses.replace(mpc, solver="snopt"),
            scenario.time_step_s,
            channels,
            objective="min_thrust_bound",
        )

    def initial_state(self, b_km: float, phi_deg: float) -> np.ndarray:
        return natural_motion_circumnavigation(b_km, math.radians(phi_deg), self.scenario.plant.mean_motion_rad_s)

    def min_thrust_needed(self, state: np.ndarray) -> float:
        """u*, N: the minimum-thrust solution's largest |beta|, if its plan meets every other constraint.

        The plan is checked independently of the solver (ConstraintCheck),
        so u* is always the bound of a plan that truly works; NaN if the solve
        returned none.
        """
        solution = self.min_thrust_program.solve(state, self.covariance_blocks)
        return _max_thrust(solution.plan) if all(solution.holds.values()) else float("nan")

    def evaluate(self, b_km: float, phi_deg: float) -> MeshRow:
        """The paper's first-horizon solve from the zero-thrust guess, its constraint check, and u*."""
        state = self.initial_state(b_km, phi_deg)
        solution = self.program.solve(state, self.covariance_blocks)
        holds = solution.holds
        return MeshRow(
            b_km=float(b_km),
            phi_deg=float(phi_deg),
            initial_distance_km=float(np.linalg.norm(state[:3])),
            solver_status=int(solution.status),
            value=float(solution.value),
            solve_time_s=float(solution.solve_time_s),
            thrust_ok=holds["thrust"],
            min_distance_ok=holds["min_distance"],
            terminal_distance_ok=holds["terminal_distance"],
            terminal_covariance_ok=holds["terminal_covariance"],
            min_thrust_needed_N=self.min_thrust_needed(state),
            plan_passes=solution.plan_passes,
        )


def _settings_key(scenario: Scenario, solver: str | None) -> str:
    return json.dumps({"scenario": dataclasses.asdict(scenario), "solver": solver}, sort_keys=True)


def evaluate_point(evaluator: InitialConditionEvaluator, point: tuple[float, float]) -> MeshRow:
    """One (b, phi) with a worker's evaluator: the sweep's evaluate function."""
    return evaluator.evaluate(*point)


# ---------------------------------------------------------------------- CSV
def read_mesh_csv(path: str | Path) -> list[MeshRow]:
    """The complete rows of a mesh CSV; a last row cut short by an interruption is dropped."""
    return read_rows(path, MESH_TABLE)


# -------------------------------------------------------------------- sweep
def run_mesh(
    scenario: Scenario,
    grid: MeshGrid,
    csv_path: str | Path,
    solver: str | None = None,
    workers: int | None = None,
    dask_scheduler: str | None = None,
    resume: bool = False,
    on_row: Callable[[MeshRow], None] | None = None,
    on_progress: Callable[[int, int], None] | None = None,
) -> list[MeshRow]:
    """Evaluates every grid point and returns the rows sorted by (b, phi).

    Runs on drake_inspect.sweep.run_sweep, which states what an interrupted,
    resumed or concurrent run keeps.  With ``resume`` the rows already in
    ``csv_path`` (for the same scenario and solver, all on this grid's points)
    are kept and their points skipped.  At the end the CSV holds exactly the
    grid's rows, sorted.

    Args:
        scenario: the settings every point shares (Table 1 by default).
        grid: the (b, phi) points.
        csv_path: where the mesh CSV goes; its directory also gets
            ``mesh_settings.json``, which a resumed run must match.
        solver: "snopt" or "ipopt" for the paper's solve; the scenario's if None.
        workers: local processes; all cores if None.  Ignored with
            ``dask_scheduler``.
        dask_scheduler: address of a Dask distributed scheduler to run on.
        resume: keep the rows of an earlier run of the same settings.
        on_row: called with every newly computed row (after it is written).
        on_progress: called with (points computed, points to compute), first with (0, total).
    """
    scenario.validate()
    sweep = Sweep(
        name="feasibility mesh",
        setup=InitialConditionEvaluator,
        setup_args=(scenario, solver),
        evaluate=evaluate_point,
        table=MESH_TABLE,
        settings=_settings_key(scenario, solver),
        derived=FIGURE_FILES,
    )
    return run_sweep(
        sweep,
        grid.points(),
        csv_path,
        workers=workers,
        dask_scheduler=dask_scheduler,
        resume=resume,
        on_row=on_row,
        on_progress=on_progress,
    )


# ------------------------------------------------------------------ summary
def summarize(rows: list[MeshRow], max_thrust_N: float) -> dict:
    """Counts per solver status, feasible shares, and solve-time statistics."""
    statuses = Counter(row.solver_status for row in rows)
    names = {int(s): s.name for s in SolverStatus}
    times = np.array([row.solve_time_s for row in rows])
    u_star = np.array([row.min_thrust_needed_N for row in rows])
    count = max(1, len(rows))
    all_hold = [all(getattr(row, f"{name}_ok") for name in CONSTRAINTS) for row in rows]
    return {
        "initial_conditions": len(rows),
        "status_counts": {f"{code} {names.get(code, 'OTHER')}": statuses[code] for code in sorted(statuses)},
        "converged_feasible_share": statuses[int(SolverStatus.CONVERGED)] / count,
        "all_constraints_hold_share": sum(all_hold) / count,
        "min_thrust_feasible_share": float(np.sum(u_star <= max_thrust_N)) / count,
        "min_thrust_not_found": int(np.sum(np.isnan(u_star))),
        "solve_time_mean_s": float(times.mean()) if times.size else float("nan"),
        "solve_time_median_s": float(np.median(times)) if times.size else float("nan"),
        "solve_time_max_s": float(times.max()) if times.size else float("nan"),
    }


def print_summary(summary: dict, stream=None) -> None:
    stream = sys.stdout if stream is None else stream
    lines = [
        ("initial conditions", summary["initial_conditions"]),
        ("solver status counts", ", ".join(f"{k}: {v}" for k, v in summary["status_counts"].items())),
        ("converged feasible (status 1)", f"{100 * summary['converged_feasible_share']:.1f} %"),
        ("all four constraints hold", f"{100 * summary['all_constraints_hold_share']:.1f} %"),
        ("feasible by u* <= u_max", f"{100 * summary['min_thrust_feasible_share']:.1f} %"),
        (
            "solve time mean / median / max [ms]",
            f"{1e3 * summary['solve_time_mean_s']:.1f} / {1e3 * summary['solve_time_median_s']:.1f} / "
            f"{1e3 * summary['solve_time_max_s']:.1f}",
        ),
    ]
    if summary["min_thrust_not_found"]:
        lines.append(("u* not found (NaN)", summary["min_thrust_not_found"]))
    if "wall_time_s" in summary:
        lines.append(("wall time [s]", f"{summary['wall_time_s']:.1f}"))
    width = max(len(name) for name, _ in lines)
    for name, value in lines:
        print(f"{name:<{width}}  {value}", file=stream)


def mesh_arrays(rows: list[MeshRow], column: str) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(b_km, phi_deg, values) with values[i, j] at (phi_deg[i], b_km[j]); NaN where a point is missing."""
    b = np.array(sorted({row.b_km for row in rows}))
    phi = np.array(sorted({row.phi_deg for row in rows}))
    values = np.full((phi.size, b.size), np.nan)
    column_of_b = {v: j for j, v in enumerate(b)}
    row_of_phi = {v: i for i, v in enumerate(phi)}
    for row in rows:
        values[row_of_phi[row.phi_deg], column_of_b[row.b_km]] = float(getattr(row, column))
    return b, phi, values
