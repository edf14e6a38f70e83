"""What the sections solve: a scenario's program with another solver, horizon or mpc fields, and its warm start."""

from __future__ import annotations

import dataclasses

import numpy as np

from drake_inspect.mpc.program import InspectionMpcProgram
from drake_inspect.mpc.solution import MpcSolution, SolverStatus
from drake_inspect.scenario import Scenario

#: End of the paper run's approach, s: from here on the agent holds station near r_min, where the
#: zero-thrust guess is itself close to the optimum (the optimal thrust is ~0.01 N).
APPROACH_END_S = 600.0


def with_mpc(scenario: Scenario, solver: str, **mpc) -> Scenario:
    """``scenario`` with ``mpc.solver`` and any other mpc fields replaced."""
    return dataclasses.replace(scenario, mpc=dataclasses.replace(scenario.mpc, solver=solver, **mpc))


def cut_to_steps(scenario: Scenario, steps: int | None) -> Scenario:
    """``scenario`` cut to ``steps`` MPC steps (None: as written)."""
    if steps is None:
        return scenario
    return dataclasses.replace(scenario, duration_orbits=steps * scenario.time_step_s / scenario.plant.orbital_period_s)


def make_program(scenario: Scenario, solver: str, **mpc) -> InspectionMpcProgram:
    """The project's program of ``scenario`` with ``solver`` and the mpc fields ``mpc`` (e.g. horizon_steps)."""
    return InspectionMpcProgram.from_scenario(with_mpc(scenario, solver, **mpc))


def initial_blocks(scenario: Scenario, num_points: int) -> np.ndarray:
    """P(t_0) of ``num_points`` points, (a, 3, 3) km^2."""
    return np.repeat(np.array(scenario.estimator.initial_covariance_km2)[None], num_points, axis=0)


def warm_or_cold(
    program: InspectionMpcProgram, state, blocks, previous: MpcSolution | None, time_s: float = 0.0
) -> MpcSolution:
    """``program`` at t_i = ``time_s`` (s) from the previous solve's plan shifted if it converged or stopped at
    the iteration limit, else cold.

    The benchmark's warm start: after a failed solve the controller shifts the plan it followed (the
    fallback), which a replay without the safety policy does not have, so it starts cold instead.
    """
    warm = previous is not None and previous.status in (SolverStatus.CONVERGED, SolverStatus.ITERATION_LIMIT)
    return program.solve(state, blocks, program.guesses.shifted(previous.plan, state) if warm else None, time_s)


def relative_difference(a: float, b: float) -> float:
    """|a - b| / |b|."""
    return abs(a - b) / abs(b)


def signed_relative_difference(project: float, literal: float) -> float:
    """(project - literal) / |literal|: < 0 where the project's optimum is cheaper."""
    return (project - literal) / abs(literal)
