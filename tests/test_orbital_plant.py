import dataclasses
import math

import numpy as np
import orbit_reference as ref
import pytest
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import DiagramBuilder, LeafSystem

from drake_inspect.dynamics.hcw import clohessy_wiltshire_stm, natural_motion_circumnavigation
from drake_inspect.dynamics.orbit import keplerian_to_inertial
from drake_inspect.dynamics.params import PlantParams
from drake_inspect.systems.integrator import INTEGRATOR_ACCURACY, configure_integrator
from drake_inspect.systems.orbital_plant import OrbitalPlant

PLANT = PlantParams()
MU, MASS = PLANT.gravitational_parameter_km3_s2, PLANT.agent_mass_kg
#: The NMC of Table 1 at b = 0.1 km: 100 m radial, 200 m along-track.
NMC = natural_motion_circumnavigation(0.1, 0.0, PLANT.mean_motion_rad_s)
#: Every element away from its special value; e = 0.01 as issue 18's eccentric scenario.
ECCENTRIC = PlantParams(
    model="j2",
    eccentricity=0.01,
    inclination_deg=51.6,
    raan_deg=30.0,
    argument_of_perigee_deg=60.0,
    true_anomaly_deg=20.0,
)
#: The thrust segments of the tests with thrust, s (the closed loop's dt).
SEGMENT_S = 60.0


class _ThrustSchedule(LeafSystem):
    # Piecewise-constant thrust: the k-th row over [k dt, (k + 1) dt), by a periodic discrete update, so the
    # simulator steps to every switch as the closed loop's zero-order hold makes it.
    def __init__(self, thrust_N: np.ndarray, period_s: float):
        super().__init__()
        self._thrust, self._period = np.asarray(thrust_N, dtype=float), period_s
        index = self.DeclareDiscreteState(self._thrust[0])
        self.DeclarePeriodicDiscreteUpdateEvent(period_s, 0.0, self._update)
        self.DeclareStateOutputPort("thrust", index)

    def _update(self, context, state):
        k = min(round(context.get_time() / self._period), len(self._thrust) - 1)
        state.set_value(self._thrust[k])


def _simulator(dut: OrbitalPlant, thrust_N: np.ndarray | None = None):
    """A Simulator of ``dut`` at the documented integrator setting; zero thrust unless a schedule is given."""
    builder = DiagramBuilder()
    builder.AddSystem(dut)
    schedule = builder.AddSystem(_ThrustSchedule(np.zeros((1, 3)) if thrust_N is None else thrust_N, SEGMENT_S))
    builder.Connect(schedule.get_output_port(), dut.get_thrust_input_port())
    simulator = Simulator(builder.Build())
    configure_integrator(simulator, SEGMENT_S)
    return simulator, dut.GetMyMutableContextFromRoot(simulator.get_mutable_context())


def _outputs(dut: OrbitalPlant, context):
    return (
        dut.get_state_output_port().Eval(context),
        dut.get_target_inertial_state_output_port().Eval(context),
        dut.get_agent_inertial_state_output_port().Eval(context),
    )


def test_ports_and_sizes():
    dut = OrbitalPlant()
    assert dut.num_input_ports() == 1 and dut.num_output_ports() == 3
    assert (dut.get_thrust_input_port().get_name(), dut.get_thrust_input_port().size()) == ("thrust", 3)
    for port, name in [
        (dut.get_state_output_port(), "state"),
        (dut.get_target_inertial_state_output_port(), "target_inertial_state"),
        (dut.get_agent_inertial_state_output_port(), "agent_inertial_state"),
    ]:
        assert (port.get_name(), port.size()) == (name, 6)
    context = dut.CreateDefaultContext()
    assert context.num_continuous_states() == 12
    assert context.get_continuous_state().num_q() == 6 and context.get_continuous_state().num_v() == 6
    # Outputs depend on the state only, so the plant closes a loop through the controller.
    assert not dut.HasAnyDirectFeedthrough()
    assert dut.params == PlantParams(model="j2")


@pytest.mark.parametrize("gravity_model", ["two_body", "j2"])
def test_initial_state_is_placed_in_the_true_lvlh_frame(gravity_model):
    orbit = dataclasses.replace(ECCENTRIC, model=gravity_model)
    dut = OrbitalPlant(orbit, NMC)
    state, target, agent = _outputs(dut, dut.CreateDefaultContext())
    np.testing.assert_allclose(target, keplerian_to_inertial(orbit), rtol=0, atol=0)
    np.testing.assert_allclose(state, NMC, rtol=0, atol=1e-16)
    # The independent reference's LVLH frame and rate read the initial state back from the two ECI states.
    # Their rounding at 6778 km and 7.7 km/s (1e-12 km, 1e-15 km/s) bounds the agreement.
    expected = ref.relative_lvlh_state(target, agent, gravity_model == "j2")
    np.testing.assert_allclose(expected[:3], NMC[:3], rtol=0, atol=1e-11)
    np.testing.assert_allclose(expected[3:], NMC[3:], rtol=0, atol=1e-14)


def test_derivatives_are_the_force_model():
    dut = OrbitalPlant(ECCENTRIC, NMC)
    context = dut.CreateDefaultContext()
    thrust = np.array([0.3, -0.5, 0.2])
    dut.get_thrust_input_port().FixValue(context, thrust)
    _, target, agent = _outputs(dut, context)
    xdot = dut.EvalTimeDerivatives(context).CopyToVector()
    # State [R, rho, V, rho']: dR/dt = V, d rho/dt = rho', dV/dt = g(R), d rho'/dt = g(R + rho) - g(R) + C F / m.
    np.testing.assert_allclose(xdot[0:3], target[3:], rtol=0, atol=0)
    np.testing.assert_allclose(xdot[3:6], agent[3:] - target[3:], rtol=0, atol=1e-15)
    np.testing.assert_allclose(xdot[6:9], ref.gravity(*target[:3], j2=True), rtol=1e-15)
    axes = np.array(ref.lvlh_axes(target.tolist()))
    expected = np.array(ref.gravity(*agent[:3], j2=True)) - ref.gravity(*target[:3], j2=True)
    expected += axes.T @ thrust * 1e-3 / MASS
    # The reference's difference of two 8.7e-3 km/s^2 accelerations rounds at ~1e-18 km/s^2.
    np.testing.assert_allclose(xdot[9:12], expected, rtol=0, atol=1e-17)


def test_set_relative_state_keeps_the_target():
    dut = OrbitalPlant(ECCENTRIC, NMC)
    simulator, context = _simulator(dut)
    simulator.AdvanceTo(1000.0)
    _, target_before, _ = _outputs(dut, context)
    relative = np.array([0.3, -0.1, 0.05, 1e-4, -2e-4, 5e-5])
    dut.set_relative_state(context, relative)
    state, target, _ = _outputs(dut, context)
    np.testing.assert_allclose(target, target_before, rtol=0, atol=0)
    np.testing.assert_allclose(state, relative, rtol=0, atol=1e-16)
    with pytest.raises(ValueError, match="relative_state must have 6 entries"):
        dut.set_relative_state(context, [0.0] * 5)


def test_rejects_bad_parameters():
    with pytest.raises(ValueError, match=r"^plant\.eccentricity"):
        OrbitalPlant(PlantParams(model="j2", eccentricity=1.5))
    with pytest.raises(ValueError, match=r"^plant\.agent_mass_kg"):
        OrbitalPlant(PlantParams(model="j2", agent_mass_kg=0.0))
    with pytest.raises(ValueError, match=r"^plant\.model must be two_body or j2"):
        OrbitalPlant(PlantParams())
    with pytest.raises(ValueError, match="^initial_state"):
        OrbitalPlant(initial_state=[0.0, 1.0])


@pytest.mark.parametrize("gravity_model", ["two_body", "j2"])
def test_energy_and_angular_momentum_are_kept(gravity_model):
    # Natural motion in a static field keeps v^2/2 - U (with J2's potential for j2) and h_z; two-body also
    # |h|.  A step's local error is <= a = INTEGRATOR_ACCURACY per state component, so it changes E by at
    # most sqrt(3) a (|V| + |g|) and h by sqrt(3) a (|V| + |R|): N steps bound the drift (measured 1e6 below:
    # the local errors are far under the tolerance the step size is chosen for).  J2 leaking into two_body,
    # or a wrong J2 term, moves E by ~1e-2 km^2/s^2.
    j2 = gravity_model == "j2"
    orbit = dataclasses.replace(ECCENTRIC, model=gravity_model)
    dut = OrbitalPlant(orbit, NMC)
    simulator, context = _simulator(dut)
    _, target0, agent0 = _outputs(dut, context)
    simulator.AdvanceTo(orbit.orbital_period_s)
    _, target, agent = _outputs(dut, context)
    steps = simulator.get_integrator().get_num_steps_taken()
    bound = math.sqrt(3) * INTEGRATOR_ACCURACY * steps
    for before, after in ((target0, target), (agent0, agent)):
        speed, radius = np.linalg.norm(before[3:]), np.linalg.norm(before[:3])
        np.testing.assert_allclose(
            ref.energy(after, j2), ref.energy(before, j2), rtol=0, atol=bound * (speed + MU / radius**2)
        )
        h0, h = np.cross(before[:3], before[3:]), np.cross(after[:3], after[3:])
        np.testing.assert_allclose(h[2], h0[2], rtol=0, atol=bound * (speed + radius))
        if not j2:
            np.testing.assert_allclose(h, h0, rtol=0, atol=bound * (speed + radius))
    if j2:  # J2 turns the plane: |h| is not kept.
        assert np.linalg.norm(np.cross(target[:3], target[3:]) - np.cross(target0[:3], target0[3:])) > 1.0


def test_two_body_is_kepler():
    # J2 off: both spacecraft follow their own Kepler orbits (Lagrange's f and g, exact).  Bounds: the
    # target's ECI error from ~1900 steps of local error <= 1e-10 km, grown along-track by the energy error's
    # phase drift (3 n t / 2 times the summed local energy errors' share of |E|), <= 1e-5 km; measured 1e-8.
    # The relative state is integrated as rho with its own error ~|rho| / |R| = 1.5e-5 of that (2e-10 km)
    # plus the reference's rounding of two 6778 km orbits (~1e-11 km): atol 1e-9 km and 1e-12 km/s
    # (measured 7e-11 km, 1.4e-14 km/s).
    orbit = dataclasses.replace(ECCENTRIC, model="two_body")
    dut = OrbitalPlant(orbit, NMC)
    simulator, context = _simulator(dut)
    _, target0, agent0 = _outputs(dut, context)
    duration = 2 * orbit.orbital_period_s
    simulator.AdvanceTo(duration)
    state, target, agent = _outputs(dut, context)
    target_kepler, agent_kepler = ref.kepler_propagate(target0, duration), ref.kepler_propagate(agent0, duration)
    np.testing.assert_allclose(target[:3], target_kepler[:3], rtol=0, atol=1e-5)
    np.testing.assert_allclose(agent[:3], agent_kepler[:3], rtol=0, atol=1e-5)
    expected = ref.relative_lvlh_state(target_kepler, agent_kepler, j2=False)
    np.testing.assert_allclose(state[:3], expected[:3], rtol=0, atol=1e-9)
    np.testing.assert_allclose(state[3:], expected[3:], rtol=0, atol=1e-12)


def test_relative_motion_converges_to_hcw_at_second_order():
    # e = 0, two-body, tiny separations: HCW is the linearization, so |x - Phi x0| is second order in the
    # separation b: halving b halves the relative error.  Third-order terms change the ratio by O(b / R)
    # (measured 3e-5 at b = 0.2 km); the integrator's error (< 1e-10 km in one orbit, test_two_body_is_kepler)
    # is < 1e-5 of the smallest deviation (1.6e-5 km at b = 0.05 km).  rtol 1e-3 on the ratio.
    n, period = PLANT.mean_motion_rad_s, PLANT.orbital_period_s
    times = period * np.array([0.25, 0.5, 1.0])
    relative_errors = []
    for b in (0.2, 0.1, 0.05):
        x0 = natural_motion_circumnavigation(b, 0.3, n)
        dut = OrbitalPlant(PlantParams(model="two_body"), x0)
        simulator, context = _simulator(dut)
        errors = []
        for t in times:
            simulator.AdvanceTo(t)
            x = dut.get_state_output_port().Eval(context)
            errors.append(np.linalg.norm(x[:3] - (clohessy_wiltshire_stm(n, t) @ x0)[:3]))
        relative_errors.append(np.array(errors) / b)
    relative_errors = np.array(relative_errors)
    assert relative_errors.max() < 3e-3  # HCW is a good model at these separations...
    np.testing.assert_allclose(relative_errors[:-1] / relative_errors[1:], 2.0, rtol=1e-3)  # ...to second order


def _random_thrust(segments: int) -> np.ndarray:
    # Zero-mean thrust, 0.5 mN per axis, constant over each 60 s segment: the agent wanders ~1 km in 10 orbits.
    return np.random.default_rng(3).normal(scale=5e-4, size=(segments, 3))


@pytest.mark.slow
@pytest.mark.parametrize("with_thrust", [False, True], ids=["natural", "thrust"])
def test_ten_orbits_match_an_independent_propagation(with_thrust):
    # The J2 truth about an eccentric, inclined orbit against tests/orbit_reference.py: RK4 at 5 s on the two
    # plain ECI states (Kahan-summed).  The reference's own relative error, by halving its step (RK4: 15/16
    # of the 5 s error), is 2e-10 km and 5e-13 km/s; the plant's, against Kepler in test_two_body_is_kepler's
    # setting over ten orbits, <= 2e-10 km (that reference's floor) and 6e-15 km/s (measured here 2e-10 km,
    # 5e-13 km/s apart).  atol 2e-9 km and 5e-12 km/s: five times the sum, and 5e5 below issue 18's 1 m.
    segments = math.ceil(10 * ECCENTRIC.orbital_period_s / SEGMENT_S)
    thrust = _random_thrust(segments) if with_thrust else np.zeros((segments, 3))
    dut = OrbitalPlant(ECCENTRIC, NMC)
    simulator, context = _simulator(dut, thrust)
    _, target0, agent0 = _outputs(dut, context)
    simulator.AdvanceTo(segments * SEGMENT_S)
    state, target, agent = _outputs(dut, context)
    target_ref, agent_ref = ref.propagate(target0, agent0, True, thrust * 1e-3 / MASS, SEGMENT_S, 12)
    expected = ref.relative_lvlh_state(target_ref, agent_ref, j2=True)
    np.testing.assert_allclose(state[:3], expected[:3], rtol=0, atol=2e-9)
    np.testing.assert_allclose(state[3:], expected[3:], rtol=0, atol=5e-12)
    # The ECI states themselves: RK4's truncation at 5 s leaves 1.2e-5 km on the target (by halving).
    np.testing.assert_allclose(target, np.concatenate([target_ref[:3], target_ref[3:]]), rtol=0, atol=1e-4)
    assert np.linalg.norm(state[:3] - NMC[:3]) > 1e-3  # the agent did move off its HCW orbit
