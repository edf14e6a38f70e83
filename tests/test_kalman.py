import numpy as np
import pytest

from drake_inspect.estimation.kalman import (
    block_traces,
    blocks_to_vector,
    covariance_step,
    covariance_traces,
    expected_update,
    is_diagonal,
    joseph_update,
    predict,
    simple_update,
    smooth_update_gain,
    variance_step,
    vector_to_blocks,
    weighted_update,
)
from drake_inspect.mpc.program import InspectionMpcProgram
from drake_inspect.mpc.solution import SolverStatus
from drake_inspect.scenario import Scenario
from drake_inspect.sensing.model import MeasurementModel
from drake_inspect.sim.closed_loop import run_closed_loop


def test_scalar_hand_computation():
    # P = 1, w = 1e-6, v = 1e-5: P- = 1.000001, K = P-/(P- + v), P+ = P- v / (P- + v).
    prior = predict(np.eye(3), 1e-6)
    np.testing.assert_allclose(prior, 1.000001 * np.eye(3))
    gain, posterior = joseph_update(prior, 1e-5)
    np.testing.assert_allclose(gain, 1.000001 / 1.000011 * np.eye(3), rtol=1e-14)
    np.testing.assert_allclose(posterior, 1.000001 * 1e-5 / 1.000011 * np.eye(3), rtol=1e-12)
    np.testing.assert_allclose(variance_step(1.0, 1e-6, 1e-5), 1.000001 * 1e-5 / 1.000011, rtol=1e-14)


def test_joseph_equals_simple_form_and_stays_spd():
    rng = np.random.default_rng(3)
    for _ in range(20):
        root = rng.standard_normal((5, 3, 3))
        P = root @ root.swapaxes(1, 2) + 1e-3 * np.eye(3)
        v = 10 ** rng.uniform(-8, 0)
        prior = predict(P, 1e-6)
        _, joseph = joseph_update(prior, v)
        np.testing.assert_allclose(joseph, simple_update(prior, v), rtol=1e-7, atol=1e-12 * np.abs(prior).max())
        np.testing.assert_array_equal(joseph, joseph.swapaxes(1, 2))
        assert np.linalg.eigvalsh(joseph).min() > 0


def test_isotropic_map_moves_eigenvalues_by_the_scalar_recursion():
    rng = np.random.default_rng(4)
    Q, _ = np.linalg.qr(rng.standard_normal((3, 3)))
    eigenvalues = np.array([1.0, 1e-3, 1e-6])
    P = Q @ np.diag(eigenvalues) @ Q.T
    stepped = covariance_step(P, 1e-6, 3.5e-8)
    np.testing.assert_allclose(
        np.sort(np.linalg.eigvalsh(stepped)), np.sort(variance_step(eigenvalues, 1e-6, 3.5e-8)), rtol=1e-9
    )


def test_vector_layout_round_trip():
    blocks = np.arange(2 * 9, dtype=float).reshape(2, 3, 3)
    vector = blocks_to_vector(blocks)
    np.testing.assert_array_equal(vector[9:12], [9, 10, 11])  # point 1, row 0
    np.testing.assert_array_equal(vector_to_blocks(vector), blocks)
    # Traces per block, of one vector or of a stack of them (one per step).
    np.testing.assert_array_equal(block_traces(vector), [0 + 4 + 8, 9 + 13 + 17])
    np.testing.assert_array_equal(block_traces(np.stack([vector, 2 * vector])), [[12, 39], [24, 78]])
    with pytest.raises(ValueError, match="length 10 are not a multiple of 9"):
        block_traces(np.zeros(10))


def test_diagonal_blocks_take_the_entrywise_path_and_agree_with_the_matrix_form():
    # A rotation R makes the blocks full; F commutes with it (W, V isotropic), so
    # R^T F(R D R^T) R, computed by the matrix form, must equal F(D), computed entry by entry.
    rng = np.random.default_rng(5)
    R, _ = np.linalg.qr(rng.standard_normal((3, 3)))
    diagonal = np.stack([np.diag(rng.uniform(1e-8, 1.0, 3)) for _ in range(4)])
    rotated = R @ diagonal @ R.T
    assert is_diagonal(diagonal) and not is_diagonal(rotated)
    for v in (1e-8, 3.5e-8, 1e-3):
        stepped = covariance_step(diagonal, 1e-6, v)
        assert is_diagonal(stepped)
        np.testing.assert_allclose(R.T @ covariance_step(rotated, 1e-6, v) @ R, stepped, rtol=1e-9, atol=1e-18)
        gain, _ = joseph_update(predict(diagonal, 1e-6), v)
        rotated_gain, _ = joseph_update(predict(rotated, 1e-6), v)
        np.testing.assert_allclose(R.T @ rotated_gain @ R, gain, atol=1e-12)
    variances = np.array([1e-8, 3.5e-8, 1e-3, 2e-7])
    traces = covariance_traces(diagonal, 1e-6, variances)
    np.testing.assert_allclose(traces, covariance_traces(rotated, 1e-6, variances), rtol=1e-9)
    blocks = diagonal
    for k, v in enumerate(variances):
        blocks = covariance_step(blocks, 1e-6, v)
        np.testing.assert_allclose(traces[k + 1], np.trace(blocks, axis1=1, axis2=2).sum(), rtol=1e-14)


# ------------------------------------------- W = 0 and zeta = 0, closed loop
def _short_run(group: str, field: str, steps: int = 20):
    scenario = Scenario()
    setattr(getattr(scenario, group), field, 0.0)
    scenario.duration_orbits = steps * scenario.time_step_s / scenario.plant.orbital_period_s
    return scenario, run_closed_loop(scenario)


def _information_form_traces(initial_variances, measurement_variances):
    """tr P after each update with W = 0: 1/p = 1/p_0 + sum 1/v (no Joseph form, no gain)."""
    information = np.concatenate([[0.0], np.cumsum(1.0 / np.asarray(measurement_variances))])
    return np.sum(1.0 / (1.0 / np.asarray(initial_variances)[None, :] + information[:, None]), axis=1)


def test_zero_process_noise_closed_loop_follows_the_information_form():
    scenario, run = _short_run("estimator", "process_noise_km2")
    assert np.all(run.solver_status == SolverStatus.CONVERGED) and run.non_finite_count() == 0
    assert np.linalg.norm(run.states[:, :3], axis=1).min() >= scenario.mpc.min_distance_km * (1 - 1e-6)
    # P(t_i) has absorbed v(x(t_i)), i >= 1, every point seen at every sample (24 unit variances at t_0).
    assert np.all(run.visible[1:] == 1)
    expected = _information_form_traces(np.ones(24), run.measurement_variance_km2[1:])
    np.testing.assert_allclose(run.covariance_trace_km2, expected, rtol=1e-9)


def test_zero_process_noise_mpc_predicts_the_information_form_on_two_channels():
    blocks = np.tile(np.diag([1.0, 0.25, 0.25]), (8, 1, 1))
    scenario = Scenario()
    dut = InspectionMpcProgram(
        scenario.plant, MeasurementModel.from_scenario(scenario), 0.0, scenario.mpc, scenario.time_step_s, 2
    )
    solution = dut.solve(np.array(scenario.initial_state), blocks)
    assert solution.status == SolverStatus.CONVERGED and all(solution.holds.values())
    variances = dut.model.isotropic_variance(solution.plan.states[1:, :3])
    expected = _information_form_traces(np.diagonal(blocks, axis1=1, axis2=2).ravel(), variances)
    np.testing.assert_allclose(solution.covariance_trace_km2, expected, rtol=1e-6)
    np.testing.assert_allclose(
        dut.check.violations(np.array(scenario.initial_state), blocks, solution.plan)["terminal_covariance"], 0.0
    )


def test_range_independent_sensor_closed_loop_coasts_at_the_fixed_covariance():
    scenario, run = _short_run("sensor", "variance_distance_scale")
    assert np.all(run.solver_status == SolverStatus.CONVERGED) and run.non_finite_count() == 0
    eps, w = scenario.sensor.min_variance_km2, scenario.estimator.process_noise_km2
    np.testing.assert_allclose(run.measurement_variance_km2, eps, rtol=1e-15)
    # V = eps I whatever the range: each of the 24 variances follows p' = (p + w) eps / (p + w + eps) from 1.
    variances = [1.0]
    for _ in range(len(run.times_s) - 1):
        variances.append((variances[-1] + w) * eps / (variances[-1] + w + eps))
    np.testing.assert_allclose(run.covariance_trace_km2, 24 * np.array(variances), rtol=1e-12)
    # No plan changes the covariance, and Table 1's NMC meets every bound coasting: no thrust.
    assert np.abs(run.commanded_thrust_N).max() < 1e-6 * scenario.mpc.max_thrust_N
    # J* is then S times the traces over the horizon (eq. 22), the first being P(t_i)'s.
    for step, start in enumerate(variances):
        traces = [start]
        for _ in range(scenario.mpc.horizon_steps):
            traces.append((traces[-1] + w) * eps / (traces[-1] + w + eps))
        expected = scenario.mpc.covariance_weight_per_km2 * 24 * sum(traces)
        # J* from the program's channel rows, which hold to SNOPT's tolerance (1e-6): ten times that.
        np.testing.assert_allclose(run.value[step], expected, rtol=1e-5, err_msg=f"step {step}")


def test_the_expected_update_is_never_below_the_weighted_one():
    rng = np.random.default_rng(5)
    B = rng.normal(size=(200, 3, 3))
    P_prior = B @ B.swapaxes(1, 2) + 1e-3 * np.eye(3)
    C = rng.normal(size=(200, 3, 3))
    V = C @ C.swapaxes(1, 2) + 1e-3 * np.eye(3)
    gamma = rng.uniform(0, 1, 200)
    gap = expected_update(P_prior, V, gamma) - weighted_update(P_prior, V, gamma)
    assert np.linalg.eigvalsh(gap).min() >= -1e-12 * np.abs(P_prior).max()
    assert np.linalg.eigvalsh(gap).max() > 1e-3  # strictly above in between
    for ends in (np.zeros(200), np.ones(200)):
        np.testing.assert_allclose(expected_update(P_prior, V, ends), weighted_update(P_prior, V, ends), atol=1e-10)
    # gamma = 1 is the Kalman update, and the expected one is linear in gamma between its ends.
    np.testing.assert_allclose(expected_update(P_prior, V, np.ones(200)), joseph_update(P_prior, V)[1], atol=1e-10)
    halfway = 0.5 * (P_prior + joseph_update(P_prior, V)[1])
    np.testing.assert_allclose(expected_update(P_prior, V, np.full(200, 0.5)), halfway, atol=1e-10)


def test_an_unknown_smooth_update_is_refused():
    with pytest.raises(ValueError, match="update must be one of"):
        smooth_update_gain(np.eye(3), 1e-2 * np.eye(3), 0.5, "Weighted")
