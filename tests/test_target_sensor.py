import numpy as np
import pytest

from drake_inspect.target_sensor import SensorParams, TargetPointSensor, cube_corner_points


def test_cube_corners():
    points = cube_corner_points(1e-3)
    assert points.shape == (8, 3)
    np.testing.assert_allclose(np.abs(points), 0.5e-3)
    assert len({tuple(p) for p in points}) == 8


def test_ports_and_sizes():
    dut = TargetPointSensor()
    assert dut.get_agent_state_input_port().get_name() == "agent_state"
    assert dut.get_agent_state_input_port().size() == 6
    assert dut.get_measurement_output_port().get_name() == "measurement"
    assert dut.get_measurement_output_port().size() == 24
    assert dut.get_noise_covariance_output_port().get_name() == "noise_covariance"
    assert dut.get_noise_covariance_output_port().size() == 72
    assert dut.get_visible_output_port().size() == 8


def test_variance_grows_with_distance_eq16():
    dut = TargetPointSensor()
    context = dut.CreateDefaultContext()
    for position, expected in [([0, 0, 0], 1e-8), ([0, 1, 0], 1e-5 + 1e-8), ([0.03, 0.04, 0], 2.5e-8 + 1e-8)]:
        dut.get_agent_state_input_port().FixValue(context, np.concatenate([position, [1e-3, 0, 0]]))
        blocks = dut.get_noise_covariance_output_port().Eval(context).reshape(8, 3, 3)
        np.testing.assert_allclose(blocks, np.tile(expected * np.eye(3), (8, 1, 1)), rtol=1e-12, atol=0)


def test_noise_is_reproducible_held_and_has_the_model_statistics():
    dut = TargetPointSensor(SensorParams(noise_seed=7), sample_period_s=60.0)
    context = dut.CreateDefaultContext()
    dut.get_agent_state_input_port().FixValue(context, np.array([0, 1, 0, 0, 0, 0]))

    def measure(t):
        context.SetTime(t)
        return dut.get_measurement_output_port().Eval(context).copy()

    first = measure(120.0)
    np.testing.assert_array_equal(first, measure(120.0))
    np.testing.assert_array_equal(first, measure(179.0))  # held until the next sample
    assert not np.allclose(first, measure(180.0))
    other_seed = TargetPointSensor(SensorParams(noise_seed=8), sample_period_s=60.0)
    other_context = other_seed.CreateDefaultContext()
    other_seed.get_agent_state_input_port().FixValue(other_context, np.array([0, 1, 0, 0, 0, 0]))
    other_context.SetTime(120.0)
    assert not np.allclose(first, other_seed.get_measurement_output_port().Eval(other_context))

    samples = np.array([measure(60.0 * i) for i in range(400)]) - dut.points_km.reshape(-1)
    variance = 1e-5 + 1e-8
    # 9600 draws: the sample variance is within a few percent of V, the mean near zero.
    np.testing.assert_allclose(samples.var(), variance, rtol=0.05)
    assert abs(samples.mean()) < 4 * np.sqrt(variance / samples.size)


@pytest.mark.parametrize(
    "field, value, message",
    [
        ("variance_distance_scale", -1e-5, "sensor.variance_distance_scale must be >= 0"),
        ("variance_distance_scale", "1e-5", "sensor.variance_distance_scale must be a number"),
        ("min_variance_km2", -1e-8, "sensor.min_variance_km2 must be > 0"),
        ("cube_side_length_km", 0.0, "sensor.cube_side_length_km must be > 0"),
        ("noise_seed", 1.5, "sensor.noise_seed must be an integer"),
        ("noise_seed", -1, "sensor.noise_seed must be an integer >= 0"),
    ],
)
def test_bad_parameters_are_rejected(field, value, message):
    with pytest.raises(ValueError, match=message):
        TargetPointSensor(SensorParams(**{field: value}))
