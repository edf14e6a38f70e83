import numpy as np
import pytest

from drake_inspect.estimation.kalman import covariance_step, vector_to_blocks
from drake_inspect.estimation.params import EstimatorParams
from drake_inspect.sensing.target import Target
from drake_inspect.systems.covariance_estimator import CovarianceEstimator


def test_ports_and_sizes():
    dut = CovarianceEstimator(target=Target())
    assert dut.get_measurement_input_port().size() == 24
    assert dut.get_noise_covariance_input_port().size() == 72
    assert dut.get_estimate_output_port().size() == 24
    assert dut.get_covariance_output_port().size() == 72
    assert dut.get_covariance_trace_output_port().size() == 1
    for port, name in [
        (dut.get_estimate_output_port(), "estimate"),
        (dut.get_covariance_output_port(), "covariance"),
        (dut.get_covariance_trace_output_port(), "covariance_trace"),
    ]:
        assert port.get_name() == name


def _fixed(dut, measurement, variance):
    context = dut.CreateDefaultContext()
    dut.get_measurement_input_port().FixValue(context, measurement)
    dut.get_noise_covariance_input_port().FixValue(context, np.tile(variance * np.eye(3), (8, 1, 1)).reshape(-1))
    return context


def test_timing_prior_at_t0_posterior_at_t1_held_between():
    dut = CovarianceEstimator(sample_period_s=60.0, target=Target())
    points = dut.get_estimate_output_port().Eval(dut.CreateDefaultContext()).copy()
    measurement = points + 1e-3
    context = _fixed(dut, measurement, 1e-5)
    # t_0: no measurement yet, the prior P(t_0) = I_24.
    np.testing.assert_allclose(
        vector_to_blocks(dut.get_covariance_output_port().Eval(context)), np.tile(np.eye(3), (8, 1, 1))
    )
    np.testing.assert_allclose(dut.get_covariance_trace_output_port().Eval(context), [24.0])
    # The update at t_0 stores the prior unchanged.
    context.SetDiscreteState(dut.EvalUniquePeriodicDiscreteUpdate(context).get_vector().get_value())
    np.testing.assert_allclose(dut.get_covariance_trace_output_port().Eval(context), [24.0])
    # Before the update at t_1 the outputs already hold the posterior of the measurement at t_1.
    context.SetTime(60.0)
    expected = covariance_step(np.eye(3), 1e-6, 1e-5)
    posterior = vector_to_blocks(dut.get_covariance_output_port().Eval(context)).copy()
    np.testing.assert_allclose(posterior, np.tile(expected, (8, 1, 1)), rtol=1e-12)
    gain = 1.000001 / 1.000011
    np.testing.assert_allclose(dut.get_estimate_output_port().Eval(context), points + gain * 1e-3, rtol=1e-12)
    # The update at t_1 stores exactly that posterior; between samples it is held.
    context.SetDiscreteState(dut.EvalUniquePeriodicDiscreteUpdate(context).get_vector().get_value())
    context.SetTime(90.0)
    np.testing.assert_allclose(vector_to_blocks(dut.get_covariance_output_port().Eval(context)), posterior, rtol=0)
    np.testing.assert_allclose(
        dut.get_covariance_trace_output_port().Eval(context), [np.trace(posterior, axis1=1, axis2=2).sum()]
    )


def test_anisotropic_prior_is_kept_as_full_blocks():
    prior = [[2.0, 0.5, 0.0], [0.5, 1.0, 0.1], [0.0, 0.1, 0.5]]
    dut = CovarianceEstimator(EstimatorParams(initial_covariance_km2=prior), target=Target())
    context = _fixed(dut, np.zeros(24), 1e-4)
    context.SetTime(60.0)
    blocks = vector_to_blocks(dut.get_covariance_output_port().Eval(context))
    np.testing.assert_allclose(blocks[3], covariance_step(np.array(prior), 1e-6, 1e-4), rtol=1e-12)
    assert abs(blocks[3][0, 1]) > 0


@pytest.mark.parametrize(
    "prior, message",
    [
        ([[1, 0.1, 0], [0, 1, 0], [0, 0, 1]], "must be symmetric"),
        ([[1, 0, 0], [0, -1, 0], [0, 0, 1]], "must be positive definite"),
        ([[1, 0], [0, 1]], "must be a 3x3 matrix"),
    ],
)
def test_bad_prior_is_rejected(prior, message):
    with pytest.raises(ValueError, match=f"estimator.initial_covariance_km2 {message}"):
        CovarianceEstimator(EstimatorParams(initial_covariance_km2=prior), target=Target())


def test_bad_process_noise_is_rejected():
    with pytest.raises(ValueError, match="estimator.process_noise_km2 must be >= 0"):
        CovarianceEstimator(EstimatorParams(process_noise_km2=-1e-6), target=Target())
    with pytest.raises(ValueError, match="estimator.process_noise_km2 must be a number, got None"):
        CovarianceEstimator(EstimatorParams(process_noise_km2=None), target=Target())
