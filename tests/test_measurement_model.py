import re
from pathlib import Path

import numpy as np
import pytest
from support import model_on, table1_model

from drake_inspect.dynamics.hcw import HcwPlantParams
from drake_inspect.estimation.kalman import covariance_step, joseph_update, weighted_update
from drake_inspect.estimation.params import EstimatorParams
from drake_inspect.mpc.params import MpcParams
from drake_inspect.mpc.program import InspectionMpcProgram
from drake_inspect.mpc.solution import SolverStatus
from drake_inspect.scenario import Scenario
from drake_inspect.sensing.model import MeasurementModel
from drake_inspect.sensing.params import SensorParams
from drake_inspect.sensing.target import Target, TargetParams, rotation_about
from drake_inspect.systems.covariance_estimator import CovarianceEstimator
from drake_inspect.systems.mpc_controller import InspectionMpcController
from drake_inspect.systems.target_sensor import TargetPointSensor

PACKAGE = Path(__file__).resolve().parents[1] / "drake_inspect"
HALF = 0.5e-3


class FourTimesNoise(MeasurementModel):
    """The issue's experiment: the noise function multiplied by 4, in one place."""

    def isotropic_variance(self, position_km):
        return 4.0 * super().isotropic_variance(position_km)


def test_eq16_is_written_once():
    # The noise parameters are read only by the sensing package (its parameters, noise models and model):
    # no copy of eq. 16 elsewhere.
    for path in PACKAGE.rglob("*.py"):
        if path.relative_to(PACKAGE).parts[0] == "sensing":
            continue
        text = path.read_text()
        assert not re.search(r"\.(variance_distance_scale|min_variance_km2)\b", text), path.name


def test_changing_the_model_in_one_place_moves_the_sensor_the_program_and_the_check():
    state = np.array([0.0, 0.06, 0.0, 0.0, 0.0, 0.0])
    blocks = np.tile(1e-6 * np.eye(3), (8, 1, 1))
    sensor = TargetPointSensor(FourTimesNoise.from_scenario(Scenario()))
    context = sensor.CreateDefaultContext()
    sensor.get_agent_state_input_port().FixValue(context, state)
    context.SetTime(60.0)
    v = 1e-5 * 0.06**2 + 1e-8
    np.testing.assert_allclose(sensor.get_noise_covariance_output_port().Eval(context)[0], 4 * v, rtol=1e-12)
    terminal = {}
    for name, model in (("nominal", table1_model()), ("four_times", FourTimesNoise.from_scenario(Scenario()))):
        dut = InspectionMpcProgram(HcwPlantParams(), model, 1e-6, MpcParams(), 60.0)
        solution = dut.solve(state, blocks)
        assert solution.status == SolverStatus.CONVERGED
        # The program's own prediction is the independent check's Kalman propagation of every block.
        checked = dut.check.covariance_trace(blocks, solution.plan)
        np.testing.assert_allclose(solution.covariance_trace_km2, checked, rtol=1e-6)
        terminal[name] = solution.covariance_trace_km2[-1]
    # The 4x noise moves the program's terminal trace (it has to work harder for the same bound).
    assert terminal["four_times"] > 1.5 * terminal["nominal"]


def test_the_controller_shares_one_model_between_its_programs():
    model = FourTimesNoise.from_scenario(Scenario())
    dut = InspectionMpcController.from_scenario(Scenario(), model)
    assert dut.program.model is model and dut.recovery_program.model is model and dut.program.check.model is model


def test_from_far_along_x_only_the_four_plus_x_corners_pass_self_occlusion():
    dut = table1_model(SensorParams(self_occlusion=True))
    seen = dut.visible([10.0, 0.0, 0.0], 0.0)
    np.testing.assert_array_equal(seen, dut.target.points_km()[:, 0] > 0)
    assert seen.sum() == 4
    # Off a corner's diagonal, at 45 deg between +x and +y, every corner with x or y = +d/2 (6 of 8).
    seen = dut.visible([10.0, 10.0, 0.0], 0.0)
    points = dut.target.points_km()
    np.testing.assert_array_equal(seen, (points[:, 0] > 0) | (points[:, 1] > 0))


def test_a_point_whose_only_faces_are_unlit_is_not_visible():
    # Sun along +x (theta_0 = 0, beta = 0, t = 0): only the +x faces are lit within 60 deg.
    dut = table1_model(SensorParams(illumination=True))
    np.testing.assert_allclose(dut.sun_direction(0.0), [1.0, 0.0, 0.0])
    seen = dut.visible([0.0, 10.0, 0.0], 0.0)
    np.testing.assert_array_equal(seen, dut.target.points_km()[:, 0] > 0)
    # Face points: one face each; a point on the -x face is never lit by a +x sun.
    face = table1_model(SensorParams(illumination=True), TargetParams(points="face_points"))
    normals = face.target.normals()[:, 0]
    np.testing.assert_array_equal(face.visible([0.0, 10.0, 0.0], 0.0), normals[:, 0] > 0.5)


def test_the_sun_behind_the_target_blinds_the_camera_and_the_fov_gates_off_boresight_points():
    dut = table1_model(SensorParams(sun_exclusion=True))
    # Agent on -x looking along +x at the target, sun along +x: the sun is on the boresight.
    assert not dut.visible([-1.0, 0.0, 0.0], 0.0).any()
    assert dut.visible([1.0, 0.0, 0.0], 0.0).all()
    assert dut.margins([-1.0, 0.0, 0.0], 0.0)["sun_exclusion"] == pytest.approx(np.cos(np.deg2rad(30)) - 1)
    # 15 deg field of view: from 5 m every corner is inside it, from 1 m none is (they sit ~31 deg off).
    fov = table1_model(SensorParams(field_of_view=True))
    assert fov.visible([0.005, 0.0, 0.0], 0.0).all()
    assert not fov.visible([0.0012, 0.0, 0.0], 0.0).any()


def test_range_bearing_covariance_has_sigma_r_along_the_line_of_sight_and_sigma_c_across():
    dut = table1_model(SensorParams(noise_model="range_bearing"))
    position = np.array([0.03, -0.04, 0.02])
    blocks = dut.noise_covariance(position, dut.target.points_km())
    for block, point in zip(blocks, dut.target.points_km()):
        line = position - point
        rho2 = line @ line
        u = line / np.sqrt(rho2)
        eigenvalues, vectors = np.linalg.eigh(block)
        np.testing.assert_allclose(eigenvalues, sorted([1e-5 * rho2 + 1e-8] * 2 + [1e-3 * rho2 + 1e-8]), rtol=1e-10)
        np.testing.assert_allclose(abs(vectors[:, -1] @ u), 1.0, rtol=1e-10)
        np.testing.assert_allclose(block @ u, (1e-3 * rho2 + 1e-8) * u, rtol=1e-10)


def test_the_sun_turns_with_the_mean_motion():
    plant = HcwPlantParams(semi_major_axis_km=7357.0)
    n = plant.mean_motion_rad_s
    dut = MeasurementModel(SensorParams(sun_initial_angle_deg=30.0, sun_elevation_deg=20.0), Target(), plant)
    t = 600.0
    theta, beta = np.deg2rad(30.0) + n * t, np.deg2rad(20.0)
    expected = [np.cos(beta) * np.cos(theta), -np.cos(beta) * np.sin(theta), np.sin(beta)]
    np.testing.assert_allclose(dut.sun_direction(t), expected, rtol=1e-12)


def test_tumbling_target_turns_points_and_normals_by_the_exact_rotation():
    target = Target(1e-3, TargetParams(spin_rate_deg_s=0.2))
    A = target.step_rotation(60.0)
    np.testing.assert_allclose(A, rotation_about([0, 0, 1], np.deg2rad(12.0)), rtol=1e-12, atol=1e-15)
    np.testing.assert_allclose(target.points_km(120.0), target.points_km(60.0) @ A.T, rtol=1e-12, atol=1e-18)
    np.testing.assert_allclose(target.normals(60.0), target.body_normals @ A.T, atol=1e-15)
    # After 90 deg (450 s) the +x faces point along +y: seen from far +y, the corners that were at x = +d/2.
    model = model_on(SensorParams(self_occlusion=True), target)
    np.testing.assert_array_equal(model.visible([0.0, 10.0, 0.0], 450.0), target.body_points_km[:, 0] > 0)


def test_estimator_with_full_noise_blocks_and_a_tumbling_target():
    target = Target(1e-3, TargetParams(spin_rate_deg_s=0.2))
    dut = CovarianceEstimator(EstimatorParams(), 60.0, target=target)
    context = dut.CreateDefaultContext()
    model = model_on(SensorParams(noise_model="range_bearing"), target)
    noise = model.noise_covariance([0.05, 0.02, 0.0], target.points_km(60.0))
    dut.get_noise_covariance_input_port().FixValue(context, noise.reshape(-1))
    dut.get_measurement_input_port().FixValue(context, target.points_km(60.0).reshape(-1))
    context.SetTime(60.0)
    A = target.step_rotation(60.0)
    prior = A @ np.eye(3) @ A.T + 1e-6 * np.eye(3)
    blocks = dut.get_covariance_output_port().Eval(context).reshape(8, 3, 3)
    for j in range(8):
        # Joseph form with the full V_j, written out.
        K = prior @ np.linalg.inv(prior + noise[j])
        expected = (np.eye(3) - K) @ prior @ (np.eye(3) - K).T + K @ noise[j] @ K.T
        np.testing.assert_allclose(blocks[j], expected, rtol=1e-9, atol=1e-20)
    # The estimate is rotated with the target before the update: a perfect measurement leaves it there.
    np.testing.assert_allclose(
        dut.get_estimate_output_port().Eval(context), target.points_km(60.0).reshape(-1), rtol=1e-9, atol=1e-15
    )


def test_isotropic_ungated_estimator_equals_the_paper_kernel():
    # V_j = v I on every block selects the scalar kernel: bit for bit the paper's filter.
    prior = np.diag([2.0, 1.0, 0.5])
    scalar = joseph_update(prior, 1e-5)[1]
    full = joseph_update(prior, 1e-5 * np.eye(3)[None])[1][0]
    np.testing.assert_allclose(full, scalar, rtol=1e-12)
    dut = CovarianceEstimator(EstimatorParams(initial_covariance_km2=prior.tolist()), target=Target())
    context = dut.CreateDefaultContext()
    dut.get_noise_covariance_input_port().FixValue(context, np.tile(1e-5 * np.eye(3), (8, 1, 1)).reshape(-1))
    dut.get_measurement_input_port().FixValue(context, np.zeros(24))
    context.SetTime(60.0)
    blocks = dut.get_covariance_output_port().Eval(context).reshape(8, 3, 3)
    np.testing.assert_array_equal(blocks[0], covariance_step(prior, 1e-6, 1e-5))


def test_weighted_update_is_the_kalman_update_at_one_and_none_at_zero():
    prior = np.array([[2.0, 0.3, 0.0], [0.3, 1.0, 0.1], [0.0, 0.1, 0.5]])
    noise = np.diag([1e-3, 2e-3, 5e-4])
    np.testing.assert_allclose(weighted_update(prior, noise, 1.0), joseph_update(prior, noise)[1], rtol=1e-10)
    np.testing.assert_allclose(weighted_update(prior, noise, 0.0), prior, rtol=0)
    # Between, the information form: (P^-1 + gamma V^-1)^-1.
    expected = np.linalg.inv(np.linalg.inv(prior) + 0.3 * np.linalg.inv(noise))
    np.testing.assert_allclose(weighted_update(prior, noise, 0.3), expected, rtol=1e-9)


def test_smooth_weights_tend_to_the_hard_gates_away_from_the_boundaries():
    dut = table1_model(SensorParams(self_occlusion=True, illumination=True, field_of_view=True, sun_exclusion=True))
    # Paths whose smallest margin is 0.033 or more of its gate's cosine range 1 - |cos theta_g|: the error
    # falls with delta (a share 2 delta of that range) and vanishes at delta = 2.5e-3.
    for position, t in (([0.006, 0.002, 0.0], 0.0), ([0.004, 0.0, 0.003], 300.0), ([-0.005, 0.0, 0.0], 0.0)):
        hard = dut.visible(position, t).astype(float)
        errors = [np.abs(dut.visibility_weight(position, t, delta) - hard).max() for delta in (0.25, 0.025, 0.0025)]
        assert errors[0] >= errors[1] >= errors[2] and errors[0] > 1e-12 and errors[2] < 1e-12
        assert 0 < hard.sum() < 8 or position[0] < 0


@pytest.mark.parametrize(
    "field, value, message",
    [
        ("noise_model", "lidar", r"sensor.noise_model must be one of \['isotropic', 'range_bearing'\]"),
        ("max_emission_angle_deg", 0.0, r"sensor.max_emission_angle_deg must be in \(0, 90\) deg"),
        ("sun_elevation_deg", 91.0, r"sensor.sun_elevation_deg must be in \[-90, 90\] deg"),
        ("range_variance_scale", -1.0, "sensor.range_variance_scale must be >= 0"),
    ],
)
def test_bad_sensor_fields_are_rejected(field, value, message):
    scenario = Scenario()
    setattr(scenario.sensor, field, value)
    with pytest.raises(ValueError, match=message):
        scenario.validate()


def test_bad_target_fields_are_rejected():
    with pytest.raises(ValueError, match="target.points must be one of"):
        TargetParams(points="edges").validate()
    with pytest.raises(ValueError, match="target.spin_axis must be a non-zero vector"):
        TargetParams(spin_axis=[0.0, 0.0, 0.0]).validate()


@pytest.mark.parametrize("noise_model", ["isotropic", "range_bearing"])
def test_batched_calls_equal_one_position_at_a_time(noise_model):
    # The MPC's horizon evaluates every stage at once: positions (N, 3) with a geometry per stage.
    dut = table1_model(
        SensorParams(
            noise_model=noise_model,
            self_occlusion=True,
            illumination=True,
            field_of_view=True,
            sun_exclusion=True,
            sun_initial_angle_deg=30.0,
            sun_elevation_deg=20.0,
        ),
        TargetParams(spin_rate_deg_s=0.3),
    )
    rng = np.random.default_rng(3)
    times = np.array([0.0, 200.0, 450.0, 900.0])
    positions = rng.normal(0.0, 0.05, (len(times), 3))
    geometry = dut.geometries(times)
    # The batched pose and sun are the per-instant ones: the target's rotations, points and normals and the sun,
    # computed for all the times at once.  Bit for bit on the machine that wrote this; numpy may take sin and cos
    # of an array by vector kernels a few ulps off its scalar ones, so 16 ulps of each field's largest entry.
    for k, t in enumerate(times):
        for stacked, one in zip(geometry, dut.geometry(t)):
            scale = max(float(np.abs(one).max()), np.finfo(float).tiny)
            np.testing.assert_allclose(np.asarray(stacked)[k], one, rtol=0, atol=16 * np.finfo(float).eps * scale)
    weights, gradients = dut.visibility_weight_gradient(positions, geometry, 0.1)
    noise = dut.noise_covariance(positions, geometry.points)
    noise_gradient = dut.noise_covariance_gradient(positions, geometry.points)
    for k, (r, t) in enumerate(zip(positions, times)):
        one = dut.geometry(t)
        weight, gradient = dut.visibility_weight_gradient(r, one, 0.1)
        np.testing.assert_allclose(weights[k], weight, rtol=1e-14)
        np.testing.assert_allclose(gradients[k], gradient, rtol=1e-14, atol=1e-14)
        np.testing.assert_allclose(weights[k], dut.visibility_weight(r, t, 0.1), rtol=1e-14)
        np.testing.assert_allclose(noise[k], dut.noise_covariance(r, one.points), rtol=1e-14)
        np.testing.assert_allclose(noise_gradient[k], dut.noise_covariance_gradient(r, one.points), rtol=1e-14)
    assert 0 < weights.min() and weights.max() < 1


def test_a_point_with_fewer_faces_counts_each_of_its_faces_once():
    # A corner (3 faces) pads the face centre's single face to 3; the smooth OR must not count it thrice.
    centre_near_edge = [HALF, 0.0, 0.0]
    sensor = SensorParams(self_occlusion=True)
    mixed = model_on(sensor, Target(1e-3, points_km=[[HALF, HALF, HALF], centre_near_edge]))
    alone = model_on(sensor, Target(1e-3, points_km=[centre_near_edge]))
    np.testing.assert_array_equal(mixed.target.face_mask, [[True, True, True], [True, False, False]])
    # 58 deg off the +x normal, inside the 60 deg limit: a weight well inside (0, 1).
    r = 0.05 * np.array([np.cos(np.deg2rad(58.0)), np.sin(np.deg2rad(58.0)), 0.0])
    weight = alone.visibility_weight(r, 0.0, 0.05)[0]
    assert 0.1 < weight < 0.9
    np.testing.assert_allclose(mixed.visibility_weight(r, 0.0, 0.05)[1], weight, rtol=1e-12)
    mixed_weight, mixed_gradient = mixed.visibility_weight_gradient(r, mixed.geometry(0.0), 0.05)
    alone_weight, alone_gradient = alone.visibility_weight_gradient(r, alone.geometry(0.0), 0.05)
    np.testing.assert_allclose(mixed_gradient[1], alone_gradient[0], rtol=1e-12)
    assert mixed.visible(r, 0.0)[1] == alone.visible(r, 0.0)[0]


def test_a_position_that_is_not_finite_gives_weights_no_check_accepts():
    dut = table1_model(SensorParams(self_occlusion=True))
    assert np.isnan(dut.visibility_weight([np.nan, 0.0, 0.0], 0.0, 0.05)).all()
    with pytest.raises(ValueError, match="undefined at the target's centre"):
        dut.visibility_weight([0.0, 0.0, 0.0], 0.0, 0.05)


@pytest.mark.parametrize("points", ["corners", "face_points"])
def test_visible_through_faces_is_per_face_and_its_or_is_visible(points):
    gates = dict(self_occlusion=True, illumination=True, field_of_view=True, sun_exclusion=True)
    sensor = SensorParams(sun_initial_angle_deg=30.0, sun_elevation_deg=20.0, **gates)
    dut = table1_model(sensor, TargetParams(points=points, num_face_points=26, spin_rate_deg_s=0.3))
    rng = np.random.default_rng(3)
    mask = dut.target.face_mask
    for _ in range(40):
        direction = rng.normal(size=3)
        position, time = 0.06 * direction / np.linalg.norm(direction), float(rng.uniform(0, 3000))
        faces = dut.visible_through_faces(position, time)
        np.testing.assert_array_equal(faces.any(axis=1), dut.visible(position, time))
        assert not np.any(faces & ~mask)  # padding faces never
        # A face passes iff its own self-occlusion and illumination margins do (and the point's camera gates).
        margins = dut.margins(position, time)
        camera = (margins["field_of_view"] > 0) & (margins["sun_exclusion"] > 0)
        own = (margins["self_occlusion"] > 0) & (margins["illumination"] > 0) & mask & camera[:, None]
        np.testing.assert_array_equal(faces, own)
