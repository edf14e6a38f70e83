"""Faults as scenario fields: each system alone, then each in the closed loop."""

import dataclasses
from pathlib import Path

import numpy as np
import pytest
from support import table1_model

from drake_inspect.dynamics.hcw import discretize_hcw
from drake_inspect.estimation.kalman import covariance_step, vector_to_blocks
from drake_inspect.mpc.solution import SolverStatus
from drake_inspect.sampling import Stream, sample_generator
from drake_inspect.scenario import Scenario, load_scenario
from drake_inspect.sensing.model import MeasurementModel
from drake_inspect.sensing.target import Target
from drake_inspect.sim.closed_loop import run_closed_loop
from drake_inspect.sim.diagram import BuildInspectionDiagram
from drake_inspect.systems.covariance_estimator import CovarianceEstimator
from drake_inspect.systems.faults import FaultParams, NavigationError
from drake_inspect.systems.target_sensor import TargetPointSensor


def _scenario(duration_s: float, **faults) -> Scenario:
    scenario = Scenario(faults=FaultParams(**faults))
    scenario.duration_orbits = duration_s / scenario.plant.orbital_period_s
    return scenario


@pytest.mark.parametrize(
    "text, message",
    [
        ("faults:\n  measurement_dropout_probability: 1.5\n", "faults.measurement_dropout_probability must be in"),
        ("faults:\n  measurement_dropout_probability: -0.1\n", "faults.measurement_dropout_probability must be in"),
        ("faults:\n  thruster_efficiency: 0\n", "faults.thruster_efficiency must be > 0"),
        ("faults:\n  dead_thruster_axes: [w]\n", "faults.dead_thruster_axes entries must be one of"),
        ("faults:\n  dead_thruster_axes: [z, z]\n", "faults.dead_thruster_axes must not repeat"),
        ("faults:\n  navigation_position_sigma_km: -1.0e-3\n", "faults.navigation_position_sigma_km must be >= 0"),
        ("faults:\n  navigation_velocity_sigma_km_s: .nan\n", "faults.navigation_velocity_sigma_km_s must be finite"),
        ("faults:\n  seed: -1\n", "faults.seed must be an integer >= 0"),
        ("dispersion:\n  initial_position_sigma_km: -1\n", "dispersion.initial_position_sigma_km must be >= 0"),
        (
            "initial_state: [0, 0.05, 0, 0, 0, 0]\ndispersion:\n  initial_position_sigma_km: 1.0e-3\n  seed: 3\n",
            r"dispersion \(seed 3\) puts initial_state inside",
        ),
        ("sensor:\n  point_random_walk_km2: -1.0e-6\n", "sensor.point_random_walk_km2 must be >= 0"),
    ],
)
def test_bad_fault_fields_name_the_field(tmp_path, text, message):
    path = tmp_path / "bad.yaml"
    path.write_text(text)
    with pytest.raises(ValueError, match=message):
        load_scenario(path)


def test_fault_scenario_files_load_and_set_their_fault():
    from pathlib import Path

    folder = Path(__file__).resolve().parents[1] / "sims" / "scenarios"
    nominal = Scenario().faults
    for name in ["faults_dropout", "faults_thruster_efficiency", "faults_dead_z_axis", "faults_navigation"]:
        assert load_scenario(folder / f"{name}.yaml").faults != nominal, name


def test_thruster_gain_is_eta_on_live_axes():
    np.testing.assert_array_equal(FaultParams().thruster_gain(), np.eye(3))
    gain = FaultParams(thruster_efficiency=0.5, dead_thruster_axes=["z"]).thruster_gain()
    np.testing.assert_array_equal(gain, np.diag([0.5, 0.5, 0.0]))


def test_navigation_error_is_seeded_held_and_has_its_sigma():
    dut = NavigationError(FaultParams(navigation_position_sigma_km=1e-3, navigation_velocity_sigma_km_s=1e-6, seed=3))
    context = dut.CreateDefaultContext()
    truth = np.array([0.1, 1.0, -0.2, 1e-4, 2e-4, -3e-4])
    dut.get_true_state_input_port().FixValue(context, truth)

    def seen(t):
        context.SetTime(t)
        return dut.get_state_output_port().Eval(context).copy()

    np.testing.assert_array_equal(seen(120.0), seen(179.0))
    assert not np.allclose(seen(120.0), seen(180.0))
    np.testing.assert_array_equal(seen(120.0), truth + dut.error(2))
    errors = np.array([seen(60.0 * i) - truth for i in range(2000)])
    np.testing.assert_allclose(errors.std(axis=0), [1e-3] * 3 + [1e-6] * 3, rtol=0.06)
    # No navigation fault: the true state exactly.
    nominal = NavigationError()
    nominal_context = nominal.CreateDefaultContext()
    nominal.get_true_state_input_port().FixValue(nominal_context, truth)
    nominal_context.SetTime(60.0)
    np.testing.assert_array_equal(nominal.get_state_output_port().Eval(nominal_context), truth)


def test_dropout_loses_whole_samples_with_probability_p():
    dut = TargetPointSensor(table1_model(), dropout_probability=0.3, dropout_seed=5)
    assert dut.get_visible_output_port().size() == 8
    flags = np.array([dut.visible(i) for i in range(4000)])
    assert set(np.unique(flags)) == {0.0, 1.0}
    assert np.all(flags.min(axis=1) == flags.max(axis=1))  # all points at once
    np.testing.assert_allclose(1 - flags[:, 0].mean(), 0.3, atol=0.03)
    np.testing.assert_array_equal(
        flags[17], TargetPointSensor(table1_model(), dropout_probability=0.3, dropout_seed=5).visible(17)
    )
    assert np.all(TargetPointSensor(table1_model()).visible(3) == 1)
    context = dut.CreateDefaultContext()
    context.SetTime(60.0 * 17 + 30.0)
    np.testing.assert_array_equal(dut.get_visible_output_port().Eval(context), flags[17])


def test_estimator_updates_visible_points_and_propagates_all():
    dut = CovarianceEstimator(sample_period_s=60.0, target=Target())
    context = dut.CreateDefaultContext()
    points = dut.get_estimate_output_port().Eval(context).copy()
    dut.get_measurement_input_port().FixValue(context, points + 1e-3)
    dut.get_noise_covariance_input_port().FixValue(context, np.tile(1e-5 * np.eye(3), (8, 1, 1)).reshape(-1))
    visible = np.array([1, 0, 1, 1, 0, 1, 1, 1], dtype=float)
    dut.get_visible_input_port().FixValue(context, visible)
    context.SetTime(60.0)
    blocks = vector_to_blocks(dut.get_covariance_output_port().Eval(context))
    estimate = dut.get_estimate_output_port().Eval(context).reshape(8, 3)
    for j in range(8):
        if visible[j]:
            np.testing.assert_allclose(blocks[j], covariance_step(np.eye(3), 1e-6, 1e-5), rtol=1e-12)
            assert np.all(estimate[j] != points.reshape(8, 3)[j])
        else:
            np.testing.assert_allclose(blocks[j], (1 + 1e-6) * np.eye(3), rtol=1e-15)
            np.testing.assert_array_equal(estimate[j], points.reshape(8, 3)[j])
    # Nothing visible: every point only propagated.
    dut.get_visible_input_port().FixValue(context, np.zeros(8))
    np.testing.assert_allclose(dut.get_covariance_trace_output_port().Eval(context), [24 * (1 + 1e-6)], rtol=1e-15)
    dut.get_visible_input_port().FixValue(context, np.full(8, 0.5))
    with pytest.raises(RuntimeError, match="visible flags must be 0 or 1"):
        dut.get_covariance_output_port().Eval(context)


def test_closed_loop_with_dropout_propagates_lost_samples():
    scenario = _scenario(900.0, measurement_dropout_probability=0.5, seed=1)
    run = run_closed_loop(scenario)
    sensor = TargetPointSensor(MeasurementModel.from_scenario(scenario), dropout_probability=0.5, dropout_seed=1)
    expected = np.array([sensor.visible(i) for i in range(len(run.times_s))])
    expected[0] = 0
    np.testing.assert_array_equal(run.visible, expected)
    lost = np.flatnonzero(run.visible[1:, 0] == 0) + 1
    kept = np.flatnonzero(run.visible[1:, 0] == 1) + 1
    assert lost.size >= 3 and kept.size >= 3
    w = scenario.estimator.process_noise_km2
    # A lost sample only propagates, P+ = P + W: the trace grows by 3 a w exactly.
    np.testing.assert_allclose(run.covariance_trace_km2[lost], run.covariance_trace_km2[lost - 1] + 24 * w, rtol=1e-12)
    for i in kept:
        previous = vector_to_blocks(run.covariance_km2[i - 1])
        expected = covariance_step(previous, w, run.measurement_variance_km2[i])
        np.testing.assert_allclose(vector_to_blocks(run.covariance_km2[i]), expected, rtol=1e-9)
    assert run.summary()["samples_lost"] == lost.size
    assert run.non_finite_count() == 0


def test_closed_loop_thruster_faults_reach_the_plant():
    scenario = _scenario(600.0, thruster_efficiency=0.5, dead_thruster_axes=["z"])
    run = run_closed_loop(scenario)
    np.testing.assert_array_equal(run.applied_thrust_N, run.commanded_thrust_N * [0.5, 0.5, 0.0])
    assert np.abs(run.commanded_thrust_N[:, 2]).max() > 1e-3  # the controller does not know z is dead
    A, B = discretize_hcw(scenario.plant, scenario.time_step_s)
    for i in range(len(run.times_s) - 1):
        np.testing.assert_allclose(
            run.states[i + 1], A @ run.states[i] + B @ run.applied_thrust_N[i], rtol=1e-7, atol=1e-10
        )
    summary = run.summary()
    np.testing.assert_allclose(summary["applied_delta_v_m_s"] * 2, summary["total_delta_v_m_s"], rtol=0.2)
    assert summary["applied_delta_v_m_s"] < summary["total_delta_v_m_s"]


def test_closed_loop_controller_sees_the_noisy_state_of_t_i():
    """At t_i the controller solves from x(t_i) + e_i, not from x(t_{i-1}) or the true state."""
    scenario = _scenario(300.0, navigation_position_sigma_km=1e-3, navigation_velocity_sigma_km_s=1e-6, seed=2)
    run = run_closed_loop(scenario)
    diagram, loop, _ = BuildInspectionDiagram(scenario)
    for i in range(len(run.times_s)):
        np.testing.assert_array_equal(run.navigation_states[i], run.states[i] + loop.navigation.error(i))
    program = loop.controller.program
    guess = None
    for i in range(len(run.times_s)):
        blocks = vector_to_blocks(run.covariance_km2[i])
        seen = run.navigation_states[i]
        solution = program.solve(seen, blocks, guess)
        np.testing.assert_allclose(run.commanded_thrust_N[i], solution.plan.thrust_N[0], atol=1e-6)
        if i > 0:
            truth = program.solve(run.states[i], blocks, guess)
            assert np.abs(truth.plan.thrust_N[0] - run.commanded_thrust_N[i]).max() > 1e-5
        next_seen = run.navigation_states[i + 1] if i + 1 < len(run.times_s) else seen
        guess = program.guesses.shifted(solution.plan, next_seen)
    assert run.summary()["max_navigation_error_km"] > 0


def test_closed_loop_with_a_tiny_iteration_cap_stays_finite_and_bounded():
    scenario = _scenario(600.0)
    scenario.mpc.max_iterations = 2
    run = run_closed_loop(scenario)
    assert np.any(run.solver_status == SolverStatus.ITERATION_LIMIT)
    assert run.iterations.max() <= 2
    assert run.non_finite_count() == 0
    assert np.abs(run.commanded_thrust_N).max() <= scenario.mpc.max_thrust_N


def test_point_random_walk_moves_the_truth_with_variance_q():
    scenario = Scenario()
    scenario.sensor.point_random_walk_km2 = 1e-6
    dut = TargetPointSensor(MeasurementModel.from_scenario(scenario))
    walk = np.array([dut.true_points(i) for i in range(1500)])
    np.testing.assert_array_equal(walk[0], dut.points_km.reshape(-1))
    np.testing.assert_allclose(np.diff(walk, axis=0).var(), 1e-6, rtol=0.05)
    np.testing.assert_array_equal(
        walk[700], TargetPointSensor(MeasurementModel.from_scenario(scenario)).true_points(700)
    )
    context = dut.CreateDefaultContext()
    dut.get_agent_state_input_port().FixValue(context, [0, 1e-3, 0, 0, 0, 0])
    context.SetTime(60.0 * 40)
    np.testing.assert_array_equal(dut.get_true_points_output_port().Eval(context), walk[40])
    # The sensor measures the moving truth.
    variance = dut.get_noise_covariance_output_port().Eval(context)[0]
    noise = np.sqrt(variance) * dut.noise_sample(40)
    np.testing.assert_allclose(dut.get_measurement_output_port().Eval(context), walk[40] + noise, rtol=1e-12)


def test_dispersion_draws_the_initial_state_and_estimate():
    scenario = Scenario()
    scenario.dispersion = dataclasses.replace(
        scenario.dispersion,
        initial_position_sigma_km=0.01,
        initial_velocity_sigma_km_s=1e-5,
        initial_estimate_from_prior=True,
        seed=4,
    )
    scenario.duration_orbits = 120.0 / scenario.plant.orbital_period_s
    run = run_closed_loop(scenario)
    np.testing.assert_array_equal(run.states[0], scenario.dispersion.initial_state(scenario.initial_state))
    assert not np.allclose(run.states[0], scenario.initial_state)
    estimate = scenario.dispersion.initial_estimate(run.points_km, np.eye(3))
    np.testing.assert_array_equal(run.estimates_km[0], estimate.reshape(-1))
    # N(truth, P(t_0)) with an anisotropic P(t_0): the sample covariance over many seeds.
    prior = np.array([[2.0, 0.5, 0.0], [0.5, 1.0, 0.1], [0.0, 0.1, 0.5]])
    errors = np.concatenate(
        [dataclasses.replace(scenario.dispersion, seed=s).initial_estimate(np.zeros((8, 3)), prior) for s in range(500)]
    )
    np.testing.assert_allclose(np.cov(errors.T), prior, atol=0.1)
    draws = sample_generator(4, 0, Stream.INITIAL_STATE).standard_normal(6)
    sigma = np.array([0.01] * 3 + [1e-5] * 3)
    np.testing.assert_allclose(run.states[0] - scenario.initial_state, sigma * draws, rtol=1e-12, atol=1e-18)


def test_samples_lost_counts_the_dropout_not_samples_every_gate_hides():
    """sunlit.yaml starts where no face is both lit and in view: blank samples, none lost."""
    scenario = load_scenario(Path(__file__).parents[1] / "sims" / "scenarios" / "sunlit.yaml")
    scenario.duration_orbits = 180.0 / scenario.plant.orbital_period_s
    run = run_closed_loop(scenario)
    assert (run.visible[1:].max(axis=1) == 0).any()
    assert run.summary()["samples_lost"] == 0
