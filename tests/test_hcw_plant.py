import numpy as np
import pytest
from pydrake.systems.analysis import ResetIntegratorFromFlags, Simulator
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.primitives import ConstantVectorSource, Linearize

from drake_inspect.dynamics.hcw import (
    HcwPlantParams,
    clohessy_wiltshire_stm,
    discretize_hcw,
    hcw_continuous_matrices,
    natural_motion_circumnavigation,
)
from drake_inspect.systems.hcw_plant import HcwPlant


def test_mean_motion_and_period_of_table1_orbit():
    params = HcwPlantParams()
    np.testing.assert_allclose(params.mean_motion_rad_s, 1.1314e-3, rtol=1e-4)
    np.testing.assert_allclose(params.orbital_period_s, 5553, atol=1.0)


def test_ports_and_sizes():
    dut = HcwPlant()
    assert dut.num_input_ports() == 1 and dut.num_output_ports() == 1
    assert dut.get_thrust_input_port().get_name() == "thrust"
    assert dut.get_thrust_input_port().size() == 3
    assert dut.get_state_output_port().get_name() == "state"
    assert dut.get_state_output_port().size() == 6
    assert dut.CreateDefaultContext().num_continuous_states() == 6


def test_output_is_state_and_derivatives_are_hcw():
    dut = HcwPlant()
    context = dut.CreateDefaultContext()
    x = np.array([0.1, -0.2, 0.3, 1e-4, -2e-4, 3e-4])
    thrust = np.array([0.5, -1.0, 0.25])
    context.SetContinuousState(x)
    dut.get_thrust_input_port().FixValue(context, thrust)
    np.testing.assert_allclose(dut.get_state_output_port().Eval(context), x)
    n = HcwPlantParams().mean_motion_rad_s
    acceleration = thrust / (1000.0 * 50.0)
    expected = np.concatenate([x[3:], [3 * n**2 * x[0] + 2 * n * x[4], -2 * n * x[3], -(n**2) * x[2]] + acceleration])
    np.testing.assert_allclose(dut.EvalTimeDerivatives(context).CopyToVector(), expected, rtol=1e-14)


@pytest.mark.parametrize("dt", [1.0, 60.0, 600.0])
def test_discretization_matches_closed_form_cw(dt):
    params = HcwPlantParams()
    A_d, B_d = discretize_hcw(params, dt)
    n = params.mean_motion_rad_s
    np.testing.assert_allclose(A_d, clohessy_wiltshire_stm(n, dt), atol=1e-11 * max(1.0, dt))
    # B_d = int_0^dt Phi(dt - tau) B_c dtau, by Gauss-Legendre quadrature of the closed form.
    _, B_c = hcw_continuous_matrices(params)
    nodes, weights = np.polynomial.legendre.leggauss(20)
    taus = 0.5 * dt * (nodes + 1.0)
    B_quad = sum(0.5 * dt * w * clohessy_wiltshire_stm(n, dt - t) @ B_c for t, w in zip(taus, weights))
    np.testing.assert_allclose(B_d, B_quad, rtol=1e-10, atol=1e-18)


def test_natural_motion_matches_table1_and_closes_after_one_period():
    params = HcwPlantParams()
    x0 = natural_motion_circumnavigation(0.5, 0.0, params.mean_motion_rad_s)
    np.testing.assert_allclose(x0, [0, 1, 0, 5.657e-4, 0, 1.1314e-4], rtol=1e-4, atol=1e-12)
    builder = DiagramBuilder()
    dut = builder.AddSystem(HcwPlant(params, x0))
    zero = builder.AddSystem(ConstantVectorSource(np.zeros(3)))
    builder.Connect(zero.get_output_port(), dut.get_thrust_input_port())
    simulator = Simulator(builder.Build())
    ResetIntegratorFromFlags(simulator, "runge_kutta5", 60.0)
    simulator.get_mutable_integrator().set_target_accuracy(1e-12)
    simulator.AdvanceTo(params.orbital_period_s)
    x_T = simulator.get_context().get_continuous_state_vector().CopyToVector()
    np.testing.assert_allclose(x_T[:3], x0[:3], atol=1e-8)
    np.testing.assert_allclose(x_T[3:], x0[3:], atol=1e-11)
    # Halfway round, the NMC is on the other side of the target.
    np.testing.assert_allclose(
        clohessy_wiltshire_stm(params.mean_motion_rad_s, params.orbital_period_s / 2) @ x0,
        -x0,
        atol=1e-12,
    )


def test_nmc_phase_sets_distance():
    n = HcwPlantParams().mean_motion_rad_s
    for b in (0.05, 2.0, 10.0):
        near = natural_motion_circumnavigation(b, np.pi / 2, n)
        far = natural_motion_circumnavigation(b, np.pi, n)
        np.testing.assert_allclose(np.linalg.norm(near[:3]), b * np.sqrt(1.04), rtol=1e-12)
        np.testing.assert_allclose(np.linalg.norm(far[:3]), 2 * b, rtol=1e-12)


def test_autodiff_conversion_and_linearize():
    dut = HcwPlant(HcwPlantParams(agent_mass_kg=80.0), np.ones(6))
    converted = dut.ToAutoDiffXd()
    assert converted.get_thrust_input_port().size() == 3
    default_state = converted.CreateDefaultContext().get_continuous_state_vector().CopyToVector()
    np.testing.assert_allclose([v.value() for v in default_state], np.ones(6))
    # Linearize about the equilibrium at the target.
    context = dut.CreateDefaultContext()
    context.SetContinuousState(np.zeros(6))
    dut.get_thrust_input_port().FixValue(context, np.zeros(3))
    linear = Linearize(dut, context)
    A_c, B_c = hcw_continuous_matrices(HcwPlantParams(agent_mass_kg=80.0))
    np.testing.assert_allclose(linear.A(), A_c, atol=1e-15)
    np.testing.assert_allclose(linear.B(), B_c, atol=1e-15)
    np.testing.assert_allclose(linear.C(), np.eye(6))


def test_bad_parameters_are_rejected():
    with pytest.raises(ValueError, match="plant.agent_mass_kg must be > 0"):
        HcwPlant(HcwPlantParams(agent_mass_kg=0.0))
    with pytest.raises(ValueError, match="initial_state must be finite"):
        HcwPlant(initial_state=[0, 1, 0, np.nan, 0, 0])
    with pytest.raises(ValueError, match="time_step_s must be > 0"):
        discretize_hcw(HcwPlantParams(), -1.0)
