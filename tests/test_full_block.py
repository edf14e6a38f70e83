import base64
import re

import numpy as np
import pytest
from pydrake.solvers import MathematicalProgram
from smooth_propagation import numpy_propagation
from support import table1_model

from drake_inspect.dynamics.hcw import HcwPlantParams
from drake_inspect.estimation.kalman import joseph_update, weighted_update
from drake_inspect.mpc.literal import FullBlockRows, to_upper
from drake_inspect.mpc.params import MpcParams
from drake_inspect.mpc.program import InspectionMpcProgram
from drake_inspect.mpc.solution import SolverStatus
from drake_inspect.scenario import load_scenario
from drake_inspect.sensing.model import MeasurementModel
from drake_inspect.sensing.params import SensorParams
from drake_inspect.sensing.target import Target, TargetParams
from drake_inspect.sim.closed_loop import run_closed_loop
from drake_inspect.viz.animation import animation_html
from drake_inspect.viz.scene import InspectionScene

SCENARIOS = "sims/scenarios"
EVERY_GATE = dict(self_occlusion=True, illumination=True, field_of_view=True, sun_exclusion=True)


def camera(**gates):
    return table1_model(SensorParams(noise_model="range_bearing", self_occlusion=True, **gates))


@pytest.mark.parametrize("update", ["weighted", "expected"])
def test_the_stage_jacobian_matches_finite_differences(update):
    model = table1_model(SensorParams(noise_model="range_bearing", **EVERY_GATE), TargetParams(spin_rate_deg_s=0.2))
    dut = FullBlockRows(model, 1e-6, 3, 60.0, 0.05, update)
    prog = MathematicalProgram()
    dut.add(prog, prog.NewContinuousVariables(4, 3))
    dut.place(100.0)
    rng = np.random.default_rng(0)
    positions = np.array([0.01, 0.004, 0.003]) + rng.normal(0, 1e-3, (4, 3))
    B = rng.normal(size=(8, 3, 3))
    P = B @ B.swapaxes(1, 2) * 1e-4 + 1e-5 * np.eye(3)
    # Entries in km^2 as the literal's variables hold them: P ~ 1e-5, the following block O(1e-4).
    x = np.concatenate([positions[2], to_upper(P).ravel(), 1e-4 * rng.normal(size=48)])
    _, jacobian = dut.stage_residual(1, x, True)
    numeric = np.zeros_like(jacobian)
    for i in range(len(x)):
        h = 1e-6 * max(abs(x[i]), 1e-3)
        up, down = x.copy(), x.copy()
        up[i] += h
        down[i] -= h
        numeric[:, i] = (dut.stage_residual(1, up, False)[0] - dut.stage_residual(1, down, False)[0]) / (2 * h)
    np.testing.assert_allclose(jacobian, numeric, rtol=1e-4, atol=1e-6 * np.abs(numeric).max())


@pytest.mark.parametrize(
    "model, solver",
    [
        (camera(), "snopt"),
        (camera(illumination=True, field_of_view=True, sun_exclusion=True), "snopt"),
        (table1_model(SensorParams(self_occlusion=True), TargetParams(spin_rate_deg_s=0.2)), "ipopt"),
    ],
    ids=["camera", "sunlit", "tumbling_ipopt"],
)
def test_every_returned_plan_covariance_is_the_independent_smooth_propagation(model, solver):
    params = MpcParams(
        solver=solver,
        horizon_steps=4,
        terminal_covariance_bound="soft",
        keep_out_between_samples=4,
        max_iterations=1000,
    )
    dut = InspectionMpcProgram(HcwPlantParams(), model, 1e-6, params, 60.0)
    assert dut.full_blocks
    # On the sunlit side at t = 600 s (s = [0.78, -0.63, 0]): lit faces in view, the sun behind the camera.
    state = np.array([0.06, -0.05, 0.01, 0.0, 0.0, 0.0])
    blocks = np.tile(np.diag([2e-5, 1e-5, 3e-5]), (8, 1, 1))
    solution = dut.solve(state, blocks, time_s=600.0)
    assert solution.status == SolverStatus.CONVERGED
    expected = numpy_propagation(model, blocks, solution.plan.states[1:, :3], 600.0, 60.0, 1e-6, params.smoothing)
    np.testing.assert_allclose(solution.covariance_trace_km2, expected, rtol=1e-5)
    np.testing.assert_allclose(dut.check.covariance_trace(blocks, solution.plan), expected, rtol=1e-9)
    # The soft bound's value: eq. 22 plus S Gamma_f rho_s sigma, as the check re-evaluates it.
    np.testing.assert_allclose(solution.value, dut.check.cost(blocks, solution.plan), rtol=1e-5)


@pytest.mark.slow
@pytest.mark.parametrize("name, steps", [("occlusion", 8), ("camera", 20)])
def test_closed_loop_sees_every_point_and_stays_safe(name, steps):
    # The first steps of the orbit, long enough to have seen every point (the last first sight is at
    # step 6 of occlusion.yaml's full run, step 19 of camera.yaml's); the full orbits are the README's.
    scenario = load_scenario(f"{SCENARIOS}/{name}.yaml")
    scenario.duration_orbits = steps * 60.0 / scenario.plant.orbital_period_s
    run = run_closed_loop(scenario)
    assert run.visible.max(axis=0).min() == 1  # every point measured at least once
    assert run.samples_inside_r_min == 0
    # Between the K sub-samples the swing to the hidden side could still cut into r_min: that would be
    # reported as a safety failure (exit code 3), never silent.
    continuous = np.linalg.norm(run.dense_positions_km, axis=1).min()
    assert bool(run.safety_failures()) == (continuous < scenario.mpc.min_distance_km - 1e-3)
    # Failed or unconverged solves are normal events (mostly on the approach from 1 km); the policy follows
    # checked plans only, so no step applies an unchecked plan and recovery stays rare.
    assert run.recovery_share <= 0.1
    # The filter converges: every point's trace, 3 km^2 at t_0, has fallen by three orders of magnitude,
    # and the median by four.
    traces = np.trace(run.covariance_km2[-1].reshape(-1, 3, 3), axis1=1, axis2=2)
    assert traces.max() < 3e-3 and np.median(traces) < 1e-4


def test_the_smooth_prediction_tends_to_the_hard_gated_filter_as_delta_shrinks():
    # A path that passes from the -x side (no corner seen) to the +x side, staying >= 0.033 of each gate's cosine
    # range from its edge: the error falls with delta.
    model = table1_model(SensorParams(noise_model="range_bearing", **EVERY_GATE))
    positions = np.array([[-0.005, 0.0, 0.0], [0.006, 0.002, 0.0], [0.006, 0.002, 0.0], [0.004, 0.0, 0.003]])
    times = np.array([0.0, 0.0, 0.0, 300.0])
    blocks = np.tile(np.eye(3) * 1e-4, (8, 1, 1))
    # The hard-gated Kalman filter (Joseph form), with the model's V_j at each (r_k, t_k).
    hard, P = [blocks], blocks
    for r, t in zip(positions, times):
        prior = P + 1e-6 * np.eye(3)
        V = model.noise_covariance(r, model.target.points_km(t))
        posterior = joseph_update(prior, V)[1]
        P = np.where(model.visible(r, t)[:, None, None], posterior, prior)
        hard.append(P)
    errors = []
    for delta in (0.25, 0.025, 0.0025):
        smooth, P = [blocks], blocks
        for r, t in zip(positions, times):
            weight = model.visibility_weight(r, t, delta)
            P = weighted_update(P + 1e-6 * np.eye(3), model.noise_covariance(r, model.target.points_km(t)), weight)
            smooth.append(P)
        errors.append(np.abs(np.array(smooth) - np.array(hard)).max() / np.abs(np.array(hard)).max())
    assert errors[0] > errors[1] > errors[2] and errors[2] < 1e-9


def test_a_sunlit_run_gives_the_animation_its_sun_and_a_tumbling_run_its_attitude():
    scenario = load_scenario(f"{SCENARIOS}/sunlit.yaml")
    scenario.duration_orbits = 2 * 60.0 / scenario.plant.orbital_period_s
    run = run_closed_loop(scenario)
    model = MeasurementModel.from_scenario(scenario)
    np.testing.assert_allclose(run.sun_directions, model.sun_direction(run.times_s), rtol=1e-12)
    assert run.target_rotations is None
    scene = InspectionScene.from_run(run)
    assert scene.sun_directions is not None and b"/drake/sun" in animation_commands(animation_html(scene))
    tumbling = Target(1e-3, TargetParams(spin_rate_deg_s=0.2))
    np.testing.assert_allclose(tumbling.rotation(120.0), tumbling.step_rotation(60.0) @ tumbling.step_rotation(60.0))


def animation_commands(text: str) -> bytes:
    payloads = re.findall(r'fetch\("data:application/octet-binary;base64,([A-Za-z0-9+/=]+)"\)', text)
    return b"".join(base64.b64decode(payload) for payload in payloads)
