"""The prior-free bound on the covariance along a periodic coast (terminal_covariance.coast_trace_bound)."""

import json
import math
from pathlib import Path

import numpy as np
import pytest
import reachable_covariance

from drake_inspect.dynamics.hcw import discretize_hcw
from drake_inspect.estimation.kalman import predict, weighted_update
from drake_inspect.mpc.reference import propagate_blocks
from drake_inspect.mpc.terminal_covariance import (
    CoastTraceBound,
    centred_orbit,
    coast_trace_bound,
    reachable_terminal_trace,
    steady_coast_traces,
)
from drake_inspect.scenario import load_scenario
from drake_inspect.sensing.model import MeasurementModel
from drake_inspect.sim import closed_loop
from drake_inspect.sim.closed_loop import run_closed_loop

SCENARIOS = Path(__file__).resolve().parents[1] / "sims" / "scenarios"


def camera():
    scenario = load_scenario(SCENARIOS / "camera.yaml")
    model = MeasurementModel.from_scenario(scenario)
    n = scenario.plant.mean_motion_rad_s
    return scenario, model, centred_orbit(scenario.mpc.planning().min_distance_km, math.sqrt(3), 0.7, 0.4, n)


def coast_from(scenario, state, start_time_s, steps):
    # The coast's states at start + k dt, k = 0..steps - 1, from the orbit's state at t = 0.
    A, _ = discretize_hcw(scenario.plant, scenario.time_step_s)
    first, _ = discretize_hcw(scenario.plant, start_time_s)
    states = [first @ state]
    for _ in range(steps - 1):
        states.append(A @ states[-1])
    return np.array(states)


def test_the_filter_stays_below_it_from_two_priors_at_phases_off_the_grid():
    scenario, model, state = camera()
    w, dt = scenario.estimator.process_noise_km2, scenario.time_step_s
    dut = coast_trace_bound(model, scenario.plant, state, 0.0, dt, w)
    assert np.isfinite(dut.total_km2)
    highest_total, highest_point = 0.0, np.zeros(model.num_points)
    # Phases off the bound's grid of dt / 16: the supremum is over a grid, the samples anywhere.
    for start in (1234.567, 4321.0):
        states = coast_from(scenario, state, start, 2 * dut.window_steps)
        for prior in (1.0, 0.0):
            blocks = np.tile(prior * np.eye(3), (model.num_points, 1, 1))
            for k, x in enumerate(states):
                t = start + k * dt
                blocks = predict(blocks, w) if k else blocks
                noise = model.noise_covariance(x[:3], model.target.points_km(t))
                blocks = weighted_update(blocks, noise, model.visible(x[:3], t).astype(float))
                if k >= dut.window_steps - 1:
                    traces = np.trace(blocks, axis1=1, axis2=2)
                    highest_total = max(highest_total, traces.sum())
                    highest_point = np.maximum(highest_point, traces)
    assert highest_total <= dut.total_km2
    assert np.all(highest_point <= dut.point_km2)
    # Not vacuous: the filter comes within a factor of two of it (measured: 0.91 of the total).
    assert highest_total > 0.5 * dut.total_km2


def test_the_prediction_stays_below_its_smooth_bound_and_the_regime_with_it():
    scenario, model, state = camera()
    w, dt, smoothing = scenario.estimator.process_noise_km2, scenario.time_step_s, scenario.mpc.smoothing
    dut = coast_trace_bound(model, scenario.plant, state, 0.0, dt, w, smoothing)
    start = 777.7
    states = coast_from(scenario, state, start, 2 * dut.window_steps)
    history = propagate_blocks(
        model, np.tile(np.eye(3), (model.num_points, 1, 1)), states[1:, :3], start, dt, w, smoothing
    )
    traces = np.trace(history[dut.window_steps - 1 :], axis1=2, axis2=3)
    assert traces.sum(axis=1).max() <= dut.total_km2
    # The steady regime is one of the trajectories the bound covers.
    assert steady_coast_traces(model, scenario.plant, state, 0.0, dt, w, smoothing).largest_km2 <= dut.total_km2


def test_on_a_circle_the_isotropic_bound_is_three_v_per_point():
    # Table 1's model sees every point with V = v I: c = 3 v(rho) at every sample, the bound's m = 0 term.
    scenario = load_scenario(SCENARIOS / "paper.yaml")
    model = MeasurementModel.from_scenario(scenario)
    n = scenario.plant.mean_motion_rad_s
    circle = centred_orbit(0.06, math.sqrt(3), 0.0, 0.0, n)
    dut = coast_trace_bound(model, scenario.plant, circle, 0.0, scenario.time_step_s, 1e-6)
    v = float(model.isotropic_variance(circle[:3]))
    np.testing.assert_allclose(dut.total_km2, 3 * model.num_points * v, rtol=1e-9)


def test_a_point_the_coast_never_sees_has_no_bound():
    # At rest 1 km ahead (drift-free: an HCW equilibrium) the camera never sees the -y face's corners.
    scenario, model, _ = camera()
    ahead = np.array([0.0, 1.0, 0.0, 0.0, 0.0, 0.0])
    dut = coast_trace_bound(model, scenario.plant, ahead, 0.0, scenario.time_step_s, 1e-6)
    assert dut.total_km2 == math.inf
    assert np.sum(np.isinf(dut.point_km2)) == 4


def test_it_refuses_what_does_not_repeat():
    scenario, model, state = camera()
    drifting = state + np.array([0, 0, 0, 0, 1e-6, 0])
    with pytest.raises(ValueError, match="drifts"):
        coast_trace_bound(model, scenario.plant, drifting, 0.0, scenario.time_step_s, 1e-6)
    tumbling = load_scenario(SCENARIOS / "tumbling.yaml")
    with pytest.raises(ValueError, match="tumbling"):
        coast_trace_bound(MeasurementModel.from_scenario(tumbling), tumbling.plant, state, 0.0, 60.0, 1e-6)
    with pytest.raises(ValueError, match="resolution"):
        coast_trace_bound(model, scenario.plant, state, 0.0, 60.0, 1e-6, resolution=0)
    with pytest.raises(ValueError, match="expected"):
        coast_trace_bound(model, scenario.plant, state, 0.0, 60.0, 1e-6, 0.05, update="expected")
    # An orbital truth's sun is seen from its ephemeris, which does not repeat with T.
    eccentric = load_scenario(SCENARIOS / "eccentric.yaml")
    with pytest.raises(ValueError, match="ephemeris"):
        coast_trace_bound(MeasurementModel.from_scenario(eccentric), eccentric.plant, state, 0.0, 60.0, 1e-6)


def test_no_bound_is_claimed_under_dropout():
    # A dropped sample skips the update the bound counts on: the search reports none.
    scenario = load_scenario(SCENARIOS / "faults_dropout.yaml")
    assert scenario.faults.measurement_dropout_probability > 0
    dut = reachable_terminal_trace(scenario, shapes=(math.sqrt(3.0),), tilts=1, phases=1, orbits=2)
    assert dut.coast_bound is None and dut.provable_bound is None and dut.provable_state is None


def test_docs_quote_the_reachable_json_and_its_bound_reproduces():
    root = Path(__file__).resolve().parents[1]
    records = json.loads((root / "docs" / "reachable_covariance.json").read_text())
    assert reachable_covariance.bound_table(records) in (root / "docs" / "stability.md").read_text()
    # The stored orbits give the stored bounds (deterministic numpy: to rounding).
    scenario, model, _ = camera()
    record = records["camera.yaml"]
    w, dt = scenario.estimator.process_noise_km2, scenario.time_step_s
    dut, provable = (
        coast_trace_bound(model, scenario.plant, np.array(record[key]), 0.0, dt, w)
        for key in ("state", "provable_state")
    )
    np.testing.assert_allclose(dut.total_km2, record["bound_total_km2"], rtol=1e-12)
    np.testing.assert_allclose(provable.total_km2, record["provable_total_km2"], rtol=1e-12)
    assert provable.total_km2 <= dut.total_km2  # the least over a grid that holds the reachable orbit


def test_a_run_reports_the_bound_of_coasting_from_its_last_plan():
    scenario = load_scenario(SCENARIOS / "safe.yaml").with_overrides(duration_s=600.0)
    run = run_closed_loop(scenario)
    summary = run.summary()
    terminal = run.planned_states[-1, -1].copy()
    terminal[4] = -2.0 * scenario.plant.mean_motion_rad_s * terminal[0]  # the orbit the check judges alpha_N on
    t_N = run.times_s[-1] + scenario.mpc.horizon_steps * scenario.time_step_s
    model = MeasurementModel.from_scenario(scenario)
    dut = coast_trace_bound(model, scenario.plant, terminal, t_N, scenario.time_step_s, 1e-6)
    assert scenario.estimator.process_noise_km2 == 1e-6
    np.testing.assert_allclose(summary["last_plan_coast_bound_km2"], dut.total_km2, rtol=1e-12)
    assert summary["last_plan_coast_unseen_points"] == []
    # The paper's terminal rows put alpha_N on no periodic orbit: nothing to bound.
    paper = run_closed_loop(load_scenario(SCENARIOS / "paper.yaml").with_overrides(duration_s=120.0)).summary()
    assert paper["last_plan_coast_bound_km2"] is None and paper["last_plan_coast_unseen_points"] is None


def test_an_unseen_point_is_listed_and_the_total_left_out():
    bound = CoastTraceBound(math.inf, np.array([1e-6, math.inf, 2e-6, math.inf]), 94, 16)
    assert closed_loop._coast_bound_fields(bound) == {
        "last_plan_coast_bound_km2": None,
        "last_plan_coast_unseen_points": [1, 3],
    }
