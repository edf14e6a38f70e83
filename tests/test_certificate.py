"""The per-step certificate (mpc.certificate) and plans.csv: what the controller saw at t_i, checked from the logs."""

import csv
import json

import inspection_diagram
import numpy as np
import pytest

from drake_inspect.mpc.certificate import UNDEFINED, StepTerms, certify, stage_cost, value_tolerance
from drake_inspect.mpc.check import CHECK_TOLERANCES
from drake_inspect.mpc.program import InspectionMpcProgram
from drake_inspect.mpc.solution import STATE_GROUPS, MpcPlan
from drake_inspect.scenario import Scenario
from drake_inspect.sim.closed_loop import run_closed_loop
from drake_inspect.sim.outputs import PLANS_COLUMNS, TRAJECTORY_COLUMNS


@pytest.fixture(scope="module")
def paper_run():
    """Eight steps of Table 1's scenario: the approach, where the paper's rows alternate feasible shifts."""
    scenario = Scenario()
    scenario.duration_orbits = 480.0 / scenario.plant.orbital_period_s
    return run_closed_loop(scenario)


@pytest.fixture(scope="module")
def program(paper_run):
    return InspectionMpcProgram.from_scenario(paper_run.scenario)


def _read(path):
    with open(path, newline="") as stream:
        rows = list(csv.reader(stream))
    return tuple(rows[0]), rows[1:]


def _shifted(run, program, i) -> MpcPlan:
    """The plan followed at t_{i-1}, shifted to t_i from the state the controller saw there."""
    previous = MpcPlan(run.planned_states[i - 1], run.planned_thrust_N[i - 1], run.times_s[i - 1])
    return program.guesses.shifted(previous, run.navigation_states[i])


def test_plans_csv_stage_zero_is_trajectory_csv(paper_run, tmp_path):
    dut = paper_run
    inspection_diagram.write_outputs(dut, tmp_path, plots=False)
    header, rows = _read(tmp_path / "plans.csv")
    assert header == PLANS_COLUMNS
    M, N = len(dut.times_s), dut.planned_thrust_N.shape[1]
    assert len(rows) == M * (N + 1)
    table = np.array([row[:-1] for row in rows], dtype=float)
    np.testing.assert_array_equal(table[:, 0], np.repeat(dut.times_s, N + 1))
    np.testing.assert_array_equal(table[:, 1], np.tile(np.arange(N + 1), M))
    np.testing.assert_array_equal(table[:, 2:8], dut.planned_states.reshape(-1, 6))
    stage_zero = table[:: N + 1]
    trajectory_header, trajectory = _read(tmp_path / "trajectory.csv")
    trajectory = np.array(trajectory)
    columns = {name: trajectory[:, trajectory_header.index(name)] for name in TRAJECTORY_COLUMNS}
    state = np.column_stack([columns[c].astype(float) for c in TRAJECTORY_COLUMNS[1:7]])
    thrust = np.column_stack([columns[c].astype(float) for c in TRAJECTORY_COLUMNS[7:10]])
    # No navigation error: the state the controller saw is x(t_i).  The command is beta_0 saturated at
    # u_max, which beta_0 passes by no more than the check's thrust tolerance.
    np.testing.assert_array_equal(stage_zero[:, 2:8], state)
    u_max = dut.scenario.mpc.max_thrust_N
    np.testing.assert_array_equal(np.clip(stage_zero[:, 8:11], -u_max, u_max), thrust)
    tolerance = CHECK_TOLERANCES * dut.scenario.mpc.constraint_tolerance * u_max
    np.testing.assert_allclose(stage_zero[:, 8:11], thrust, rtol=0, atol=tolerance)
    assert np.isnan(table[N :: N + 1, 8:11]).all()  # stage N has no thrust
    assert [row[-1] for row in rows[:: N + 1]] == columns["plan_source"].tolist()


def test_the_certificate_of_t_i_uses_the_step_before_and_the_state_at_t_i(paper_run, program):
    dut = paper_run
    params = program.params
    assert np.isnan(dut.certificate[0]).all()  # no previous plan at t_0
    for i in range(1, len(dut.times_s)):
        blocks = dut.covariance_km2[i].reshape(-1, 3, 3)
        shifted = _shifted(dut, program, i)
        violations = program.check.violations(dut.navigation_states[i], blocks, shifted)
        expected = all(program.check.holds(violations, STATE_GROUPS).values())
        assert dut.shifted_feasible[i] == float(expected), i
        # l_{i-1}: beta_0 of the plan followed at t_{i-1} and tr P(t_{i-1}), both logged at t_{i-1}; to
        # round-off of J (the decrease is a difference of values ~10 times larger).
        stage = stage_cost(params, dut.planned_thrust_N[i - 1, 0], dut.covariance_trace_km2[i - 1])
        expected_decrease = dut.value[i] - dut.value[i - 1] + stage
        np.testing.assert_allclose(dut.value_decrease[i], expected_decrease, rtol=0, atol=1e-12 * dut.value[i - 1])
        within = dut.value_decrease[i] <= dut.tail_bound[i] + value_tolerance(params, dut.value[i - 1], dut.value[i])
        assert dut.certified[i] == float(expected and within)
    # Both verdicts occur in these steps, so the comparison above could fail either way.
    assert set(dut.shifted_feasible[1:]) == {0.0, 1.0}


def test_the_shifted_plan_costs_the_tail_identity(paper_run, program):
    """J_shift(i) = J(i-1) - l_{i-1} + tail_{i-1}: the derivation of mpc.certificate, where the prediction is exact
    (Table 1's isotropic model: P(t_i) is Gamma_{1|i-1})."""
    dut = paper_run
    for i in range(1, len(dut.times_s)):
        blocks = dut.covariance_km2[i].reshape(-1, 3, 3)
        shifted_cost = program.check.cost(blocks, _shifted(dut, program, i))
        stage = stage_cost(program.params, dut.planned_thrust_N[i - 1, 0], dut.covariance_trace_km2[i - 1])
        # J(i-1) is SNOPT's J*; the identity holds to its relative tolerance (value_tolerance's reason).
        np.testing.assert_allclose(
            shifted_cost,
            dut.value[i - 1] - stage + dut.tail_bound[i],
            rtol=0,
            atol=value_tolerance(program.params, dut.value[i - 1], shifted_cost),
        )


def test_the_summary_counts_the_steps_with_a_certificate(paper_run, tmp_path):
    dut = paper_run
    inspection_diagram.write_outputs(dut, tmp_path, plots=False)
    summary = json.loads((tmp_path / "summary.json").read_text())
    np.testing.assert_allclose(summary["certified_share"], np.mean(dut.certified[1:]))
    np.testing.assert_allclose(summary["shifted_feasible_share"], np.mean(dut.shifted_feasible[1:]))
    _, rows = _read(tmp_path / "trajectory.csv")
    first = rows[0][TRAJECTORY_COLUMNS.index("shifted_feasible") :]
    assert first == ["nan"] * 4


def test_certify_needs_the_previous_step_and_allows_only_the_tolerance():
    params = Scenario().mpc
    previous = StepTerms(value=1.0, stage_cost=0.25, tail_bound=0.5)
    assert certify(None, 1.0, None, params) is UNDEFINED
    # J(i) - J(i-1) + l = tail exactly: certified; a shifted plan that fails the check is not.
    assert certify(previous, 1.25, True, params).certified == 1.0
    assert certify(previous, 1.25, False, params).certified == 0.0
    tolerance = value_tolerance(params, 1.0, 1.25)
    assert certify(previous, 1.25 + 0.5 * tolerance, True, params).certified == 1.0
    assert certify(previous, 1.25 + 2 * tolerance, True, params).certified == 0.0
    undefined = certify(previous, np.nan, True, params)
    assert np.isnan(undefined.value_decrease) and undefined.certified == 0.0
