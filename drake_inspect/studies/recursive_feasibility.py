"""Recursive feasibility over the feasibility mesh: the closed loop from every feasible start, certified per step.

For each mesh point whose first horizon is feasible (the solve's plan passes every group of the
independent check, at status 1 or at an iteration-limit stop: :func:`feasible_points`), the closed loop
(:func:`~drake_inspect.sim.closed_loop.run_closed_loop`) flies K orbits from the point's natural-motion
circumnavigation x(t_0), with the mesh's scenario otherwise (``mpc.terminal_set: nmt`` for the theorem
of docs/stability.md); its row keeps the certificate's shares (:mod:`~drake_inspect.mpc.certificate`)
and the safety numbers.  The runs are a sweep like the mesh's (:func:`~drake_inspect.studies.sweep.run_sweep`:
local processes or Dask, resumable), every row a deterministic function of (b, phi).
"""

from __future__ import annotations

import dataclasses
import json
import math
from collections.abc import Callable
from pathlib import Path

import numpy as np

from drake_inspect.dynamics.hcw import natural_motion_circumnavigation
from drake_inspect.mpc.solution import SolverStatus
from drake_inspect.scenario import Scenario
from drake_inspect.sim.closed_loop import run_closed_loop
from drake_inspect.studies.feasibility_mesh import MeshRow
from drake_inspect.studies.rows import RowTable, read_rows
from drake_inspect.studies.sweep import run_sweep
from drake_inspect.studies.workers import Sweep
from drake_inspect.validation import require_positive


@dataclasses.dataclass
class ClosedLoopRow:
    """The closed loop from one feasible mesh point (one CSV row)."""

    b_km: float  # NMC semi-minor axis b, km
    phi_deg: float  # NMC in-plane phase phi, deg
    steps: int  # MPC steps flown
    certificate_steps: int  # steps with a certificate (t_1..)
    certified_steps: int  # of those, certified (shifted plan feasible and the value within its tail bound)
    shifted_feasible_steps: int  # of those, the shifted plan feasible
    converged_steps: int  # steps whose solve has status 1
    max_value_excess: float  # max over the steps of value_decrease - tail_bound (eq. 22's units; <= ~0 certified)
    min_distance_samples_km: float  # min |r(t_i)|, km
    min_distance_continuous_km: float  # min |r(t)| between the samples, km
    recovery_share: float  # steps that followed a recovery or last-resort plan, share
    final_covariance_trace_km2: float  # tr P at the last step, km^2

    @property
    def key(self) -> tuple[float, float]:
        return (self.b_km, self.phi_deg)

    @property
    def certified_share(self) -> float:
        return self.certified_steps / self.certificate_steps if self.certificate_steps else float("nan")


CLOSED_LOOP_TABLE = RowTable.of(ClosedLoopRow, key=("b_km", "phi_deg"))
#: What run_closed_loop_mesh writes beside the mesh's CSV.
CLOSED_LOOP_CSV = "closed_loop.csv"


def feasible_points(rows: list[MeshRow]) -> list[tuple[float, float]]:
    """The (b, phi) whose first horizon has a feasible plan, sorted: the solve's plan passes the independent
    check (MeshRow.plan_passes: at status 1, or at an iteration-limit stop with a plan that passes)."""
    return sorted(row.key for row in rows if row.plan_passes)


class ClosedLoopEvaluator:
    """Runs the closed loop of ``scenario`` for ``orbits`` target periods from any mesh point (b, phi)."""

    def __init__(self, scenario: Scenario, orbits: float):
        require_positive("closed_loop_orbits", orbits)
        scenario.validate()
        self.scenario = dataclasses.replace(scenario, duration_orbits=float(orbits))

    def evaluate(self, b_km: float, phi_deg: float) -> ClosedLoopRow:
        # The mesh's x(t_0) of (b, phi) (InitialConditionEvaluator.initial_state).
        n = self.scenario.plant.mean_motion_rad_s
        state = natural_motion_circumnavigation(b_km, math.radians(phi_deg), n)
        scenario = dataclasses.replace(self.scenario, initial_state=state.tolist())
        run = run_closed_loop(scenario)
        defined = np.isfinite(run.shifted_feasible)
        excess = run.value_decrease[defined] - run.tail_bound[defined]
        return ClosedLoopRow(
            b_km=float(b_km),
            phi_deg=float(phi_deg),
            steps=len(run.times_s),
            certificate_steps=int(defined.sum()),
            certified_steps=int(np.nansum(run.certified[defined])),
            shifted_feasible_steps=int(np.nansum(run.shifted_feasible[defined])),
            converged_steps=int(np.count_nonzero(run.solver_status == SolverStatus.CONVERGED)),
            max_value_excess=float(np.nanmax(excess)) if np.isfinite(excess).any() else float("nan"),
            min_distance_samples_km=float(np.linalg.norm(run.states[:, :3], axis=1).min()),
            min_distance_continuous_km=float(np.linalg.norm(run.dense_positions_km, axis=1).min()),
            recovery_share=run.recovery_share,
            final_covariance_trace_km2=float(run.covariance_trace_km2[-1]),
        )


def evaluate_closed_loop(evaluator: ClosedLoopEvaluator, point: tuple[float, float]) -> ClosedLoopRow:
    """One start with a worker's evaluator: the sweep's evaluate function."""
    return evaluator.evaluate(*point)


def read_closed_loop_csv(path: str | Path) -> list[ClosedLoopRow]:
    """The complete rows of a closed-loop CSV; a last row cut short by an interruption is dropped."""
    return read_rows(path, CLOSED_LOOP_TABLE)


def run_closed_loop_mesh(
    scenario: Scenario,
    points: list[tuple[float, float]],
    csv_path: str | Path,
    orbits: float,
    workers: int | None = None,
    dask_scheduler: str | None = None,
    resume: bool = False,
    on_progress: Callable[[int, int], None] | None = None,
) -> list[ClosedLoopRow]:
    """The closed loop from every (b, phi) of ``points`` for ``orbits`` periods; rows sorted by (b, phi).

    Runs on :func:`~drake_inspect.studies.sweep.run_sweep` like the mesh (``workers`` local processes, or a
    Dask scheduler; ``resume`` keeps the rows of an earlier run of the same settings in ``csv_path``).
    """
    settings = json.dumps({"scenario": dataclasses.asdict(scenario), "orbits": float(orbits)}, sort_keys=True)
    sweep = Sweep(
        name="closed loop over the mesh",
        setup=ClosedLoopEvaluator,
        setup_args=(scenario, float(orbits)),
        evaluate=evaluate_closed_loop,
        table=CLOSED_LOOP_TABLE,
        settings=settings,
    )
    return run_sweep(
        sweep,
        points,
        csv_path,
        workers=workers,
        dask_scheduler=dask_scheduler,
        resume=resume,
        on_progress=on_progress,
    )


def summarize_closed_loop(rows: list[ClosedLoopRow], mesh_points: int, min_distance_km: float) -> dict:
    """The study's numbers: starts, the share of starts certified at every step, step shares, the closest approach."""
    steps = sum(row.certificate_steps for row in rows)
    every = [row for row in rows if row.certificate_steps and row.certified_steps == row.certificate_steps]
    return {
        "mesh_points": mesh_points,
        "feasible_starts": len(rows),
        "starts_certified_at_every_step": len(every),
        "starts_certified_at_every_step_share": len(every) / len(rows) if rows else None,
        "certificate_steps": steps,
        "certified_step_share": sum(row.certified_steps for row in rows) / steps if steps else None,
        "shifted_feasible_step_share": sum(row.shifted_feasible_steps for row in rows) / steps if steps else None,
        "converged_step_share": (
            sum(row.converged_steps for row in rows) / sum(row.steps for row in rows) if rows else None
        ),
        "max_value_excess": max((row.max_value_excess for row in rows), default=None),
        "min_distance_samples_km": min((row.min_distance_samples_km for row in rows), default=None),
        "min_distance_continuous_km": min((row.min_distance_continuous_km for row in rows), default=None),
        "min_distance_km": min_distance_km,
        "max_recovery_share": max((row.recovery_share for row in rows), default=None),
        "uncertified_starts": [list(row.key) for row in rows if row not in every],
    }
