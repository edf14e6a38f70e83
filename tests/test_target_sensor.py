import numpy as np
import pytest
from support import table1_model

from drake_inspect.sensing.params import SensorParams
from drake_inspect.sensing.target import cube_corner_points
from drake_inspect.systems.target_sensor import TargetPointSensor


def test_cube_corners():
    points = cube_corner_points(1e-3)
    assert points.shape == (8, 3)
    np.testing.assert_allclose(np.abs(points), 0.5e-3)
    assert len({tuple(p) for p in points}) == 8


def test_ports_and_sizes():
    dut = TargetPointSensor(table1_model())
    assert dut.get_agent_state_input_port().get_name() == "agent_state"
    assert dut.get_agent_state_input_port().size() == 6
    assert dut.get_measurement_output_port().get_name() == "measurement"
    assert dut.get_measurement_output_port().size() == 24
    assert dut.get_noise_covariance_output_port().get_name() == "noise_covariance"
    assert dut.get_noise_covariance_output_port().size() == 72
    assert dut.get_visible_output_port().size() == 8


def test_variance_grows_with_distance_eq16():
    dut = TargetPointSensor(table1_model())
    context = dut.CreateDefaultContext()
    for position, expected in [([0, 0, 0], 1e-8), ([0, 1, 0], 1e-5 + 1e-8), ([0.03, 0.04, 0], 2.5e-8 + 1e-8)]:
        dut.get_agent_state_input_port().FixValue(context, np.concatenate([position, [1e-3, 0, 0]]))
        blocks = dut.get_noise_covariance_output_port().Eval(context).reshape(8, 3, 3)
        np.testing.assert_allclose(blocks, np.tile(expected * np.eye(3), (8, 1, 1)), rtol=1e-12, atol=0)


def test_noise_is_reproducible_held_and_has_the_model_statistics():
    dut = TargetPointSensor(table1_model(SensorParams(noise_seed=7)), sample_period_s=60.0)
    context = dut.CreateDefaultContext()
    dut.get_agent_state_input_port().FixValue(context, np.array([0, 1, 0, 0, 0, 0]))

    def measure(t):
        context.SetTime(t)
        return dut.get_measurement_output_port().Eval(context).copy()

    first = measure(120.0)
    np.testing.assert_array_equal(first, measure(120.0))
    np.testing.assert_array_equal(first, measure(179.0))  # held until the next sample
    assert not np.allclose(first, measure(180.0))
    other_seed = TargetPointSensor(table1_model(SensorParams(noise_seed=8)), sample_period_s=60.0)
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
        TargetPointSensor(table1_model(SensorParams(**{field: value})))


@pytest.mark.parametrize("noise_model", ["isotropic", "range_bearing"])
def test_truth_and_noise_are_computed_once_per_sample_for_every_output(monkeypatch, noise_model):
    params = SensorParams(noise_model=noise_model, noise_seed=3, point_random_walk_km2=1e-8)
    dut = TargetPointSensor(table1_model(params), sample_period_s=60.0)
    calls = {"true_points": 0, "noise_covariance": 0}

    def counted(name, function):
        def wrapper(*args):
            calls[name] += 1
            return function(*args)

        return wrapper

    reference = TargetPointSensor(table1_model(params), sample_period_s=60.0)  # uncounted, for the expected values
    monkeypatch.setattr(dut, "true_points", counted("true_points", dut.true_points))
    monkeypatch.setattr(dut.model, "noise_covariance", counted("noise_covariance", dut.model.noise_covariance))
    context = dut.CreateDefaultContext()
    ports = [dut.get_output_port(i) for i in range(dut.num_output_ports())]

    def evaluate_all(state, time_s):
        dut.get_agent_state_input_port().FixValue(context, state)
        if time_s != context.get_time():  # SetTime invalidates whatever depends on time, even to the same value
            context.SetTime(time_s)
        values = [port.Eval(context).copy() for port in ports + ports[::-1]]
        index = reference.sample_index(time_s)
        truth = reference.true_points(index)
        blocks = reference.noise_covariance(index, state[:3])
        noise = np.einsum("jab,jb->ja", np.linalg.cholesky(blocks), reference.noise_sample(index).reshape(-1, 3))
        np.testing.assert_allclose(values[0], truth + noise.reshape(-1), rtol=0, atol=1e-15)
        np.testing.assert_array_equal(values[1], blocks.reshape(-1))
        np.testing.assert_array_equal(values[3], truth)
        return values

    state = np.array([0.03, 0.04, 0.0, 0.0, 1e-4, 0.0])
    evaluate_all(state, 120.0)
    assert calls == {"true_points": 1, "noise_covariance": 1}
    evaluate_all(state + [0.01, 0, 0, 0, 0, 0], 120.0)  # the agent moved: new V_j, same truth
    assert calls == {"true_points": 1, "noise_covariance": 2}
    evaluate_all(state, 180.0)  # the next sample
    assert calls == {"true_points": 2, "noise_covariance": 3}
