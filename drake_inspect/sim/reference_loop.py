"""The paper's closed loop without Drake's Simulator: an independent reference for the diagram and the benchmark.

Each step applies the chosen thrust, clipped to +-u_max, over dt by the exact ZOH map (eqs. 10-11), and
moves the covariance by the filter's map F of eq. 32 with the isotropic v at the new state (every point
measured): the paper's loop, written in numpy, so that the Drake diagram (its timing, its logging, its
plant's integration) can be checked against it.  It holds only where the model is the paper's
(:attr:`~drake_inspect.sensing.model.MeasurementModel.channels_exact`).
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable

import numpy as np

from drake_inspect.dynamics.hcw import HcwPlantParams, discretize_hcw
from drake_inspect.estimation.kalman import covariance_step
from drake_inspect.mpc.program import InspectionMpcProgram
from drake_inspect.mpc.solution import MpcSolution
from drake_inspect.sensing.model import MeasurementModel


@dataclasses.dataclass
class ReferenceStep:
    """One step of the reference loop: what the controller saw at t_i and what it decided."""

    state: np.ndarray  # (6,) x(t_i), km and km/s
    covariance_blocks: np.ndarray  # (a, 3, 3) P(t_i), km^2
    solution: MpcSolution  # the solve at t_i


class ReferenceLoop:
    """The exact ZOH plant step and the paper's filter step, for a model whose eigenvalue channels are exact.

    Args:
        plant: orbit and agent mass (km^3/s^2, km, kg).
        model: the measurement model (must be the paper's kind: isotropic, ungated, fixed target).
        process_noise_km2: w, km^2.
        time_step_s: dt, s.
        max_thrust_N: u_max, N: the applied thrust is clipped to +-u_max, as the controller clips it.
    """

    def __init__(
        self,
        plant: HcwPlantParams,
        model: MeasurementModel,
        process_noise_km2: float,
        time_step_s: float,
        max_thrust_N: float,
    ):
        if not model.channels_exact:
            raise ValueError(
                "the reference loop is the paper's (isotropic noise, no gate, a fixed target); this model is not"
            )
        self._A, self._B = discretize_hcw(plant, time_step_s)
        self._model = model
        self._w = float(process_noise_km2)
        self._u_max = float(max_thrust_N)

    @classmethod
    def from_scenario(cls, scenario) -> ReferenceLoop:
        return cls(
            scenario.plant,
            MeasurementModel.from_scenario(scenario),
            scenario.estimator.process_noise_km2,
            scenario.time_step_s,
            scenario.mpc.max_thrust_N,
        )

    def step(self, state: np.ndarray, covariance_blocks: np.ndarray, thrust_N: np.ndarray):
        """(x(t_{i+1}), P(t_{i+1})) from x(t_i), P(t_i) under ``thrust_N`` (3, N) held over dt."""
        state = self._A @ np.asarray(state, float) + self._B @ np.clip(thrust_N, -self._u_max, self._u_max)
        variance = float(self._model.isotropic_variance(state[:3]))
        return state, covariance_step(covariance_blocks, self._w, variance)

    def run(
        self,
        state: np.ndarray,
        covariance_blocks: np.ndarray,
        steps: int,
        solve: Callable[[np.ndarray, np.ndarray, MpcSolution | None, float], MpcSolution],
        time_step_s: float,
    ) -> list[ReferenceStep]:
        """``steps`` steps from x(t_0), P(t_0); ``solve(state, blocks, previous solution, t_i)`` decides each thrust."""
        history, previous = [], None
        state, blocks = np.asarray(state, float), np.asarray(covariance_blocks, float)
        for i in range(steps):
            previous = solve(state, blocks, previous, i * time_step_s)
            history.append(ReferenceStep(state, blocks, previous))
            state, blocks = self.step(state, blocks, previous.plan.thrust_N[0])
        return history


def warm_started(program: InspectionMpcProgram) -> Callable:
    """A ``solve`` for :meth:`ReferenceLoop.run`: ``program`` from the previous plan shifted, as the controller does."""

    def solve(state, blocks, previous: MpcSolution | None, time_s: float) -> MpcSolution:
        guess = None if previous is None else program.guesses.shifted(previous.plan, state)
        return program.solve(state, blocks, guess, time_s)

    return solve
