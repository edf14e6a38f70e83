"""mpc.terminal_set: nmt, the set of natural motion: its proof's bounds, the check's view, the program's rows."""

import dataclasses
import math
from pathlib import Path

import numpy as np
import pytest

from drake_inspect.dynamics.hcw import HcwPlantParams, clohessy_wiltshire_stm, natural_motion_state
from drake_inspect.mpc.check import CHECK_TOLERANCES
from drake_inspect.mpc.params import VELOCITY_UNIT_KM_S, MpcParams
from drake_inspect.mpc.program import InspectionMpcProgram
from drake_inspect.mpc.terminal_set import SHELL_SMOOTHING, NaturalMotionTerminalSet
from drake_inspect.scenario import load_scenario

SCENARIOS = Path(__file__).resolve().parents[1] / "sims" / "scenarios"
PLANT = HcwPlantParams()
N_RAD_S = PLANT.mean_motion_rad_s


def exact_coast_distances(state: np.ndarray, count: int = 20000) -> np.ndarray:
    """|r(t)| over one orbit by the closed-form CW solution, a grid independent of the set's own maps."""
    n, (x, y, z, vx, vy, vz) = N_RAD_S, state
    t = np.linspace(0.0, PLANT.orbital_period_s, count)
    s, c = np.sin(n * t), np.cos(n * t)
    # The position rows of clohessy_wiltshire_stm, for all times at once.
    rx = (4 - 3 * c) * x + s / n * vx + 2 * (1 - c) / n * vy
    ry = 6 * (s - n * t) * x + y - 2 * (1 - c) / n * vx + (4 * s - 3 * n * t) / n * vy
    rz = c * z + s / n * vz
    return np.sqrt(rx**2 + ry**2 + rz**2)


def random_orbit(rng: np.random.Generator) -> np.ndarray:
    """A closed natural motion trajectory, centred on the target half of the time (the set's own kind)."""
    return natural_motion_state(
        rng.uniform(0.0, 0.8),
        rng.uniform(0.0, 1.5),
        rng.uniform(0, 2 * math.pi),
        rng.choice([0.0, rng.uniform(-1.0, 1.0)]),
        rng.uniform(0, 2 * math.pi),
        N_RAD_S,
    )


def test_terminal_set_defaults_to_the_paper_and_is_validated():
    assert MpcParams().terminal_set == "paper"
    with pytest.raises(ValueError, match="mpc.terminal_set"):
        MpcParams(terminal_set="invariant").validate()


def test_natural_motion_states_are_periodic():
    dut = natural_motion_state(0.1, 0.2, 0.3, 0.05, 1.0, N_RAD_S)
    np.testing.assert_allclose(dut[4] + 2 * N_RAD_S * dut[0], 0.0, atol=1e-18)
    # One orbit later the same state (to the STM's rounding, km).
    np.testing.assert_allclose(clohessy_wiltshire_stm(N_RAD_S, PLANT.orbital_period_s) @ dut, dut, atol=1e-12)


def test_the_rows_are_the_shell_exactly_for_centred_orbits():
    # The module's claim: a centred drift-free orbit meets the rows iff its coast stays in [r_in, r_max].
    dut = NaturalMotionTerminalSet(PLANT, MpcParams())
    rng = np.random.default_rng(1)
    verdicts = []
    for _ in range(300):
        state = random_orbit(rng)
        distances = exact_coast_distances(state)
        in_shell = distances.min() >= dut.inner_km and distances.max() <= dut.outer_km
        # The equality rows (drift, centre) to the rounding of the construction (1e-9 m/s, km).
        meets_rows = dut.row_margins(state).min() >= -1e-9
        centred = abs(state[1] - 2 * state[3] / N_RAD_S) < 1e-12
        if centred:
            # Equal unless the orbit grazes a bound within the rows' smoothing (a relative SHELL_SMOOTHING / 4,
            # on the safe side) or the 20,000-point grid's resolution.
            grazing = (
                min(abs(distances.min() / dut.inner_km - 1), abs(distances.max() / dut.outer_km - 1)) < SHELL_SMOOTHING
            )
            assert meets_rows <= in_shell
            assert meets_rows == in_shell or grazing
        else:
            assert not meets_rows
        if meets_rows:
            assert dut.violations(state)["terminal_coast_distance"] == 0.0
        verdicts.append((centred, meets_rows))
    assert (True, True) in verdicts and (True, False) in verdicts  # the sample exercised both sides


def test_the_coast_meets_the_same_rows():
    # Invariance: along the coast G changes by a rotation's congruence, so its eigenvalues, and the rows
    # (functions of them), stay (to rounding).
    dut = NaturalMotionTerminalSet(PLANT, MpcParams())
    state = natural_motion_state(0.04, 0.07, 0.5, 0.0, 0.2, N_RAD_S)
    assert dut.row_margins(state).min() >= -1e-9
    for time in (60.0, 1234.5, 3 * PLANT.orbital_period_s + 7.0):
        later = clohessy_wiltshire_stm(N_RAD_S, time) @ state
        np.testing.assert_allclose(dut.row_margins(later)[2:], dut.row_margins(state)[2:], rtol=1e-9)


def test_check_measures_drift_and_the_continuous_coast():
    dut = NaturalMotionTerminalSet(PLANT, MpcParams())
    inside = natural_motion_state(0.02, 0.0, 0.0, 0.0, 0.0, N_RAD_S)  # |r| from 20 m to 40 m
    distances = exact_coast_distances(inside)
    violations = dut.violations(inside)
    # The check's chord bound against a 20,000-point closed-form grid: equal to a few mm.
    np.testing.assert_allclose(violations["terminal_coast_distance"], 0.05 - distances.min(), atol=5e-6)
    assert violations["terminal_drift"] < 1e-18
    drifting = inside + np.array([0, 0, 0, 0, 1e-6, 0])
    np.testing.assert_allclose(dut.violations(drifting)["terminal_drift"], 1e-6, rtol=1e-9)


def test_nmt_program_ends_in_the_set_and_paper_has_no_set_groups():
    scenario = load_scenario(SCENARIOS / "safe.yaml")
    assert scenario.mpc.terminal_set == "nmt"
    scenario.mpc = dataclasses.replace(scenario.mpc, horizon_steps=4)
    dut = InspectionMpcProgram.from_scenario(scenario)
    # On a 90 m circular NMT (B = sqrt(3) A): the zero-thrust guess is in the set.
    state = natural_motion_state(0.045, 0.045 * math.sqrt(3), 0.0, 0.0, 0.3, N_RAD_S)
    blocks = np.tile(np.eye(3) * 1e-7, (8, 1, 1))
    solution = dut.solve(state, blocks, time_s=300.0)
    assert solution.holds["terminal_drift"] and solution.holds["terminal_coast_distance"]
    terminal = solution.plan.states[-1]
    # The drift row holds to the solver's constraint tolerance in m/s (CHECK_TOLERANCES of it).
    tolerance = CHECK_TOLERANCES * scenario.mpc.constraint_tolerance * VELOCITY_UNIT_KM_S
    assert abs(terminal[4] + 2 * N_RAD_S * terminal[0]) <= tolerance
    assert exact_coast_distances(terminal, 4000).min() >= scenario.mpc.min_distance_km - 1e-6
    paper = InspectionMpcProgram.from_scenario(load_scenario(SCENARIOS / "paper.yaml"))
    assert "terminal_drift" not in paper.solve(state, blocks, time_s=300.0).violations
