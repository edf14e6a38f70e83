import numpy as np
import pytest
from support import table1_model

from drake_inspect.dynamics.hcw import HcwPlantParams
from drake_inspect.mpc.horizon import HorizonCovariance
from drake_inspect.mpc.params import MpcParams
from drake_inspect.mpc.program import InspectionMpcProgram
from drake_inspect.mpc.reference import propagate_blocks
from drake_inspect.mpc.solution import SolverStatus
from drake_inspect.sensing.model import MeasurementModel
from drake_inspect.sensing.params import SensorParams
from drake_inspect.sensing.target import TargetParams

EVERY_GATE = dict(self_occlusion=True, illumination=True, field_of_view=True, sun_exclusion=True)
# The program's own smooth gates (the width share f and the side), which the references must use too.
DT, W, DELTA = 60.0, 1e-6, MpcParams().smoothing


def sunlit_tumbling_model() -> MeasurementModel:
    return table1_model(
        SensorParams(noise_model="range_bearing", sun_initial_angle_deg=20.0, sun_elevation_deg=10.0, **EVERY_GATE),
        TargetParams(spin_rate_deg_s=0.2),
    )


def positions_near_gate_edges(N: int) -> np.ndarray:
    # On the sunlit side, sweeping across the faces' 60 deg emission limits, so every gate's weight is
    # strictly inside (0, 1) somewhere and the Jacobian has every kind of term.
    angles = np.linspace(-0.9, 0.3, N)
    return 0.06 * np.stack([np.cos(angles), np.sin(angles), 0.3 * np.sin(2 * angles)], axis=1)


def prior_blocks(a: int, seed: int = 0) -> np.ndarray:
    B = np.random.default_rng(seed).normal(size=(a, 3, 3))
    return B @ B.swapaxes(1, 2) * 1e-5 + 1e-6 * np.eye(3)


@pytest.mark.parametrize("update", ["weighted", "expected"])
def test_the_blocks_are_the_independent_smooth_propagation(update):
    model = sunlit_tumbling_model()
    dut = HorizonCovariance(model, W, 6, DT, DELTA, update)
    blocks = prior_blocks(model.num_points)
    positions = positions_near_gate_edges(6)
    dut.set_start(300.0, blocks)
    evaluation = dut.evaluate(positions)
    expected = propagate_blocks(model, blocks, positions, 300.0, DT, W, DELTA, update)
    np.testing.assert_allclose(evaluation.blocks, expected, rtol=1e-10, atol=1e-16)
    np.testing.assert_allclose(evaluation.traces, np.trace(expected, axis1=2, axis2=3).sum(axis=1), rtol=1e-10)
    weights = model.visibility_weight(positions[2], 300.0 + 3 * DT, DELTA)
    assert 0.01 < weights.max() < 0.99, "the path should cross a gate's edge, where the gradient is largest"


@pytest.mark.parametrize("update, side", [("weighted", "centred"), ("expected", "centred"), ("weighted", "one_sided")])
def test_the_trace_jacobian_matches_finite_differences(update, side):
    model = sunlit_tumbling_model()
    N = 5
    dut = HorizonCovariance(model, W, N, DT, DELTA._replace(side=side), update)
    dut.set_start(300.0, prior_blocks(model.num_points, seed=1))
    positions = positions_near_gate_edges(N)
    jacobian = dut.evaluate(positions).trace_jacobian
    numeric = np.zeros_like(jacobian)
    step = 1e-7
    for m in range(N):
        for i in range(3):
            up, down = positions.copy(), positions.copy()
            up[m, i] += step
            down[m, i] -= step
            numeric[:, m, i] = (dut.evaluate(up).traces[1:] - dut.evaluate(down).traces[1:]) / (2 * step)
    np.testing.assert_allclose(jacobian, numeric, rtol=1e-5, atol=1e-7 * np.abs(numeric).max())
    # Causality: tr(Gamma_k) does not depend on where the agent is after t_k.
    assert np.all(jacobian[np.triu_indices(N, 1)] == 0)
    if side == "centred":
        # One-sided: a stage with every point out of sight weighs them all 0, flat, with no gradient at all.
        assert np.abs(np.diagonal(jacobian, axis1=0, axis2=1)).min() > 0


def test_the_last_evaluation_is_cached_until_the_start_changes():
    model = sunlit_tumbling_model()
    dut = HorizonCovariance(model, W, 4, DT, DELTA)
    positions = positions_near_gate_edges(4)
    dut.set_start(0.0, prior_blocks(model.num_points))
    first = dut.evaluate(positions)
    assert dut.evaluate(positions.copy()) is first
    dut.set_start(0.0, 2 * prior_blocks(model.num_points))
    again = dut.evaluate(positions)
    assert again is not first
    assert again.traces[0] == pytest.approx(2 * first.traces[0])


def test_a_prior_of_the_wrong_size_is_refused():
    dut = HorizonCovariance(sunlit_tumbling_model(), W, 4, DT, DELTA)
    with pytest.raises(ValueError, match="3 blocks, the model 8 points"):
        dut.set_start(0.0, np.tile(np.eye(3), (3, 1, 1)))


def test_the_program_predicts_with_the_conservative_update_when_asked():
    model = table1_model(SensorParams(noise_model="range_bearing", **EVERY_GATE))
    params = MpcParams(
        horizon_steps=4, terminal_covariance_bound="soft", keep_out_between_samples=4, visibility_update="expected"
    )
    dut = InspectionMpcProgram(HcwPlantParams(), model, W, params, DT)
    # On the sunlit side at t = 600 s: lit faces in view, the sun behind the camera.
    state = np.array([0.06, -0.05, 0.01, 0.0, 0.0, 0.0])
    blocks = np.tile(np.diag([2e-5, 1e-5, 3e-5]), (8, 1, 1))
    solution = dut.solve(state, blocks, time_s=600.0)
    assert solution.status == SolverStatus.CONVERGED
    positions = solution.plan.states[1:, :3]
    expected = propagate_blocks(model, blocks, positions, 600.0, DT, W, DELTA, "expected")
    np.testing.assert_allclose(solution.covariance_trace_km2, np.trace(expected, axis1=2, axis2=3).sum(axis=1))
    weighted = propagate_blocks(model, blocks, positions, 600.0, DT, W, DELTA)
    assert np.all(np.trace(expected - weighted, axis1=2, axis2=3)[1:] > 0)


def test_evaluating_before_the_start_is_set_is_refused():
    dut = HorizonCovariance(sunlit_tumbling_model(), W, 4, DT, DELTA)
    with pytest.raises(RuntimeError, match="set_start must come before evaluate"):
        dut.evaluate(positions_near_gate_edges(4))
