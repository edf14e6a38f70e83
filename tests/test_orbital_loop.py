"""The orbital truth in the closed loop: the plant the scenario selects, inertial.csv, the continuous truth
between samples, the one-step departure from HCW, and Earth's shadow in the sensor and the run's counts."""

import csv
import dataclasses
from pathlib import Path

import inspection_diagram
import numpy as np
import pytest
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import DiagramBuilder

from drake_inspect.dynamics.hcw import discretize_hcw
from drake_inspect.dynamics.params import PlantParams
from drake_inspect.scenario import Scenario
from drake_inspect.sensing.model import MeasurementModel
from drake_inspect.sensing.params import SensorParams
from drake_inspect.sim.closed_loop import run_closed_loop
from drake_inspect.sim.diagram import AddInspectionLoop
from drake_inspect.sim.outputs import INERTIAL_COLUMNS, write_inertial_csv, write_run
from drake_inspect.systems.hcw_plant import HcwPlant
from drake_inspect.systems.integrator import configure_integrator
from drake_inspect.systems.orbital_plant import OrbitalPlant
from drake_inspect.viz.plots import plot_hcw_departure, plot_visibility


def _short(model: str, steps: int = 6, **plant) -> Scenario:
    scenario = Scenario(plant=PlantParams(model=model, **plant))
    return scenario.with_overrides(duration_s=steps * scenario.time_step_s)


@pytest.fixture(scope="module")
def j2_run():
    # paper.yaml under the J2 truth about an eccentric, inclined orbit: a second of solves.
    return run_closed_loop(_short("j2", eccentricity=0.01, raan_deg=30.0, argument_of_perigee_deg=60.0))


def test_the_scenario_selects_the_truth_and_the_mpc_keeps_hcw():
    for model, plant_type in (("hcw", HcwPlant), ("two_body", OrbitalPlant), ("j2", OrbitalPlant)):
        scenario = _short(model)
        loop = AddInspectionLoop(DiagramBuilder(), scenario)
        assert type(loop.plant) is plant_type
        # The MPC plans with HCW at n = sqrt(mu / a^3) whatever the truth.
        A, B = discretize_hcw(scenario.plant, scenario.time_step_s)
        np.testing.assert_array_equal(loop.controller.program.dynamics_matrices[0], A)
        np.testing.assert_array_equal(loop.controller.program.dynamics_matrices[1], B)
    with pytest.raises(ValueError, match=r"plant.eccentricity = 0.01 has no effect under plant.model = 'hcw'"):
        _short("hcw", eccentricity=0.01)


def test_inertial_csv_holds_both_spacecraft_in_the_issue_s_columns(j2_run, tmp_path):
    assert INERTIAL_COLUMNS == tuple(
        ["t_s"]
        + [f"{who}_{axis}_km" for who in ("target", "agent") for axis in "xyz"][:3]
        + [f"target_v{axis}_km_s" for axis in "xyz"]
        + [f"agent_{axis}_km" for axis in "xyz"]
        + [f"agent_v{axis}_km_s" for axis in "xyz"]
    )
    paths = write_run(j2_run, tmp_path)
    assert tmp_path / "inertial.csv" in paths
    with open(tmp_path / "inertial.csv", newline="") as stream:
        rows = list(csv.reader(stream))
    assert tuple(rows[0]) == INERTIAL_COLUMNS
    table = np.array(rows[1:], dtype=float)
    np.testing.assert_array_equal(table[:, 0], j2_run.times_s)
    np.testing.assert_array_equal(table[:, 1:], j2_run.inertial_states)  # repr round-trips exactly
    # The relative state logged at t_i is the inertial pair seen in the target's true LVLH frame.  The
    # agent's ECI position rounds at |R| eps = 1e-12 km, so the pair gives rho to ~1e-12 km: atol 1e-11 km.
    target, agent = j2_run.inertial_states[:, :6], j2_run.inertial_states[:, 6:]
    offset = agent - target
    continuous = np.column_stack([target[:, :3], offset[:, :3], target[:, 3:], offset[:, 3:]])
    relative = OrbitalPlant(j2_run.scenario.plant).relative_states(continuous)
    np.testing.assert_allclose(relative[:, :3], j2_run.states[:, :3], rtol=0, atol=1e-11)
    # An HCW run has no inertial states to write.
    hcw_run = dataclasses.replace(j2_run, inertial_states=None)
    with pytest.raises(ValueError, match="inertial.csv needs an orbital truth"):
        write_inertial_csv(hcw_run, tmp_path / "none.csv")


def test_the_continuous_trajectory_is_the_truth_between_samples(j2_run):
    run = j2_run
    dt = run.scenario.time_step_s
    # At the samples the dense output's knots are the integrator's states (Hermite interpolation is exact
    # there): the logged state to rounding.
    at_samples = np.searchsorted(run.dense_times_s, run.times_s)
    np.testing.assert_array_equal(run.dense_times_s[at_samples], run.times_s)
    np.testing.assert_allclose(run.dense_positions_km[at_samples], run.states[:, :3], rtol=0, atol=1e-12)
    # Between samples: against the OrbitalPlant alone, restarted from the logged inertial pair at t_2 under
    # the thrust applied then.  The pair's rounding (1e-12 km), the restart's own integration and the
    # dense output's cubic Hermite over ~6 s steps (h^4 |rho''''| / 384 ~ 1e-14 km at 1 km) bound the
    # difference well below the integrator's absolute 1e-10 km per step: atol 1e-9 km (1 um).
    i, offset = 2, 37.0
    dut = OrbitalPlant(run.scenario.plant)
    simulator = Simulator(dut)
    configure_integrator(simulator, dt)
    context = simulator.get_mutable_context()
    target, agent = run.inertial_states[i, :6], run.inertial_states[i, 6:]
    context.SetTime(run.times_s[i])
    rho = agent - target
    context.SetContinuousState(np.concatenate([target[:3], rho[:3], target[3:], rho[3:]]))
    dut.get_thrust_input_port().FixValue(context, run.applied_thrust_N[i])
    simulator.AdvanceTo(run.times_s[i] + offset)
    expected = dut.get_state_output_port().Eval(context)[:3]
    k = np.flatnonzero(np.isclose(run.dense_times_s, run.times_s[i] + offset))[0]
    np.testing.assert_allclose(run.dense_positions_km[k], expected, rtol=0, atol=1e-9)
    # ...and it is not the HCW ZOH arc, which misses the truth by the one-step departure (mm here).
    assert np.linalg.norm(run.hcw_one_step_errors()[:, :3], axis=1).max() > 1e-6


def test_one_step_hcw_error_vanishes_under_hcw_only(j2_run, tmp_path):
    # Under hcw the truth is the MPC's model: the error is the integrator's, <= ~10 steps of 1e-10 km (the
    # absolute tolerance) per dt: atol 1e-8 km and 1e-11 km/s.  Under J2 about e = 0.01 it is millimetres.
    hcw = run_closed_loop(_short("hcw"))
    np.testing.assert_allclose(hcw.hcw_one_step_errors()[:, :3], 0.0, rtol=0, atol=1e-8)
    np.testing.assert_allclose(hcw.hcw_one_step_errors()[:, 3:], 0.0, rtol=0, atol=1e-11)
    j2 = np.linalg.norm(j2_run.hcw_one_step_errors()[:, :3], axis=1)
    assert j2.min() > 1e-7 and j2.max() < 1e-3  # from 0.1 mm up to under a metre per 60 s step
    summary = j2_run.summary()
    np.testing.assert_allclose(summary["hcw_one_step_position_error_max_m"], 1e3 * j2.max())
    assert summary["samples_in_shadow"] == 0 and summary["measurements_lost_to_shadow"] == 0
    plot_hcw_departure(j2_run, tmp_path / "hcw_departure.png")
    assert (tmp_path / "hcw_departure.png").stat().st_size > 0


def test_the_shadow_takes_the_measurements_the_gates_would_allow(tmp_path):
    # Illumination and self-occlusion on, Earth's cylindrical shadow (theta in 180 -+ 70.22 deg): the sun at
    # theta_0 = 245 deg, on the +y faces the agent starts by, leaves the shadow after 80 s, so t_0 and t_1
    # are dark.
    sensor = SensorParams(
        self_occlusion=True, illumination=True, sun_initial_angle_deg=245.0, shadow_model="cylindrical"
    )
    scenario = dataclasses.replace(_short("hcw", steps=5), sensor=sensor)
    scenario.mpc.terminal_covariance_bound = "soft"  # as every gated scenario: the hidden side is out of reach
    run = run_closed_loop(scenario)
    np.testing.assert_array_equal(run.in_shadow, [True, True, False, False, False])
    assert run.visible[1].sum() == 0 and run.visible[2:].sum() > 0
    model = MeasurementModel.from_scenario(run.scenario)
    # t_0 is the prior (nothing absorbed), so the shadow's loss is what it hides at t_1.
    hidden = int(model.hidden_by_shadow(run.states[1, :3], run.times_s[1]).sum())
    assert hidden > 0 and run.measurements_lost_to_shadow == hidden
    assert run.summary()["samples_in_shadow"] == 2
    exit_s = (250.22 - 245.0) / np.degrees(scenario.plant.mean_motion_rad_s)
    np.testing.assert_allclose(run.shadow_intervals_s, [[0.0, exit_s]], atol=1.0)
    plot_visibility(run, tmp_path / "visibility.png")
    assert (tmp_path / "visibility.png").stat().st_size > 0


@pytest.mark.slow  # about 5 s: the ten figures
def test_the_sim_writes_the_orbital_outputs(tmp_path, capsys):
    # Two steps of j2.yaml through sims/inspection_diagram.py: its staged outputs own inertial.csv and
    # hcw_departure.png (an unowned file would fail the move).  Two steps cannot inspect the cube: exit 5.
    scenario = Path(__file__).resolve().parents[1] / "sims" / "scenarios" / "j2.yaml"
    code = inspection_diagram.main(["--scenario", str(scenario), "--duration", "120", "--output-dir", str(tmp_path)])
    assert code == 5 and "inspection incomplete" in capsys.readouterr().err
    with open(tmp_path / "inertial.csv", newline="") as stream:
        assert len(list(csv.reader(stream))) == 1 + 2
    assert (tmp_path / "hcw_departure.png").stat().st_size > 0
