"""The nonlinear orbital truth: the target and the agent integrated about Earth, seen in the target's LVLH frame."""

import dataclasses

import numpy as np
from pydrake.systems.framework import BasicVector, LeafSystem

from drake_inspect.dynamics.hcw import KM_PER_M, HcwPlantParams
from drake_inspect.dynamics.orbit import (
    OrbitParams,
    differential_gravity,
    gravity_acceleration,
    keplerian_to_inertial,
    lvlh_rotation,
    offset_from_relative,
    relative_from_offset,
)
from drake_inspect.validation import require_positive, require_vector

#: The integrator a run with an OrbitalPlant must use (a Simulator flag for ResetIntegratorFromFlags) and its
#: target accuracy: the closed loop's setting.  Drake 1.51's error control (IntegratorBase::CalcStateChangeNorm,
#: systems/analysis/integrator_base.cc) takes the infinity norm of the local error estimate with every weight
#: 1 (q and z; v times a characteristic time of 1 s) and no scaling by the state's size, whatever the class
#: doc says of relative accuracy.  So the accuracy is absolute, in km and km/s per step, and the target's
#: 6778 km position sets the step (~6 s, 9300 steps in ten orbits): 1e-10 km is 1.5e-14 of |R|.  The offset
#: rho, whose errors scale with |rho| / |R|, is then integrated far beyond need.  Measured over ten orbits
#: (two-body, e = 0.01, the 100 m NMC) against Lagrange's f and g for both spacecraft: at 1e-10, relative
#: state 2e-10 km (the reference's own rounding floor) and 6e-15 km/s, target 1.5e-7 km; at 1e-8 (half the
#: steps) 3e-10 km, 4e-13 km/s, target 1e-5 km; at 1e-6 (a fifth) 1.3e-8 km, 3e-11 km/s, target 7e-4 km.
#: Below ~1e-11 the tolerance nears the rounding of |R| (1.5e-12 km) and buys nothing.
INTEGRATOR_SCHEME = "runge_kutta5"
INTEGRATOR_ACCURACY = 1e-10
#: Where [R, V] and [rho, rho'] sit in the continuous state [R, rho, V, rho'].
_TARGET_STATE = np.r_[0:3, 6:9]
_OFFSET_STATE = np.r_[3:6, 9:12]


class OrbitalPlant(LeafSystem):
    """The agent's motion relative to the target under Earth's gravity (two-body or J2), in the target's LVLH frame.

    .. pydrake_system::

        name: OrbitalPlant
        input_ports:
        - thrust
        output_ports:
        - state
        - target_inertial_state
        - agent_inertial_state

    A drop-in truth for :class:`~drake_inspect.systems.hcw_plant.HcwPlant`: the same
    ``thrust`` input [F_x F_y F_z] in N along the target's LVLH axes and the
    same ``state`` output [r_x r_y r_z v_x v_y v_z] in km and km/s (x radial,
    y along-track, z orbit normal; v as seen in the rotating frame), but from
    the target's and the agent's motion in an Earth-centred inertial frame:

        R'' = g(R),   rho'' = g(R + rho) - g(R) + C(R, V) F / (1000 m),

    g the gravity of ``orbit.gravity_model`` (dynamics.orbit), rho = r_agent - R
    the agent's ECI offset (integrated itself, so the 50 m relative motion keeps
    its digits beside the 6778 km orbit), C the LVLH axes.  The LVLH state is
    r = C^T rho, v = C^T rho' - omega x r with the frame's true rotation and rate
    (omega from R, V and g(R); J2 turns the orbit normal).

    Continuous state (12): generalized positions [R, rho] (km), velocities
    [V, rho'] (km/s).  ``target_inertial_state`` is [R, V] and
    ``agent_inertial_state`` [R + rho, V + rho'] (6 each, km and km/s, ECI).
    The outputs depend on the state only (no direct feedthrough).

    Integrate it with :data:`INTEGRATOR_SCHEME` at :data:`INTEGRATOR_ACCURACY`
    (``ResetIntegratorFromFlags(simulator, INTEGRATOR_SCHEME, max_step)`` then
    ``set_target_accuracy``), the closed loop's setting: after ten orbits the
    relative state is within 2e-10 km and 5e-13 km/s of an independent
    propagation (tests/test_orbital_plant.py), and the error control is
    absolute, so the target's 6778 km orbit sets the step (see the module's
    notes above :data:`INTEGRATOR_SCHEME`).

    Double only (no AutoDiffXd or Expression): the MPC plans with HCW; this is
    the truth it is held against.

    Args:
        orbit: the target's Keplerian elements at t = 0 (km, deg) and gravity
            model; the paper's circular 6778 km orbit under J2 if not given.
        gravitational_parameter_km3_s2: mu, km^3/s^2 (the scenario's
            ``plant.gravitational_parameter_km3_s2``).
        agent_mass_kg: m, kg: the thrust's acceleration is F / m (F in N).
        initial_state: the agent's LVLH relative state at t = 0 [km, km/s]
            (the target at its elements); zeros if not given.
    """

    def __init__(
        self,
        orbit: OrbitParams | None = None,
        gravitational_parameter_km3_s2: float = HcwPlantParams.gravitational_parameter_km3_s2,
        agent_mass_kg: float = HcwPlantParams.agent_mass_kg,
        initial_state=None,
    ):
        super().__init__()
        self._orbit = dataclasses.replace(orbit) if orbit is not None else OrbitParams()
        self._orbit.validate("orbit")
        require_positive("gravitational_parameter_km3_s2", gravitational_parameter_km3_s2)
        require_positive("agent_mass_kg", agent_mass_kg)
        self._mu = float(gravitational_parameter_km3_s2)
        self._mass = float(agent_mass_kg)
        self._initial_state = (
            np.zeros(6) if initial_state is None else require_vector("initial_state", initial_state, 6)
        )
        target = keplerian_to_inertial(self._orbit, self._mu)
        offset = offset_from_relative(target, self._gravity(target[:3]), self._initial_state)
        self.DeclareContinuousState(BasicVector(self._pack(target, offset)), 6, 6, 0)
        self._thrust_port = self.DeclareVectorInputPort(name="thrust", size=3)
        state_ticket = {self.all_state_ticket()}
        self._state_port = self.DeclareVectorOutputPort(
            name="state", size=6, calc=self._calc_state, prerequisites_of_calc=state_ticket
        )
        self._target_port = self.DeclareVectorOutputPort(
            name="target_inertial_state", size=6, calc=self._calc_target, prerequisites_of_calc=state_ticket
        )
        self._agent_port = self.DeclareVectorOutputPort(
            name="agent_inertial_state", size=6, calc=self._calc_agent, prerequisites_of_calc=state_ticket
        )

    @property
    def orbit(self) -> OrbitParams:
        return dataclasses.replace(self._orbit)

    @property
    def gravitational_parameter_km3_s2(self) -> float:
        return self._mu

    @property
    def agent_mass_kg(self) -> float:
        return self._mass

    def get_thrust_input_port(self):
        return self._thrust_port

    def get_state_output_port(self):
        return self._state_port

    def get_target_inertial_state_output_port(self):
        return self._target_port

    def get_agent_inertial_state_output_port(self):
        return self._agent_port

    def set_relative_state(self, context, relative_state) -> None:
        """Places the agent at LVLH relative state [km, km/s] about the target's state in ``context``."""
        relative_state = require_vector("relative_state", relative_state, 6)
        target, _ = self._unpack(context)
        offset = offset_from_relative(target, self._gravity(target[:3]), relative_state)
        context.SetContinuousState(self._pack(target, offset))

    def _gravity(self, position_km):
        return gravity_acceleration(position_km, self._mu, self._orbit.gravity_model)

    @staticmethod
    def _pack(target, offset):
        return np.concatenate([target[:3], offset[:3], target[3:], offset[3:]])

    @staticmethod
    def _unpack(context):
        x = context.get_continuous_state_vector().CopyToVector()
        return x[_TARGET_STATE], x[_OFFSET_STATE]

    def _calc_state(self, context, output):
        target, offset = self._unpack(context)
        output.SetFromVector(relative_from_offset(target, self._gravity(target[:3]), offset))

    def _calc_target(self, context, output):
        target, _ = self._unpack(context)
        output.SetFromVector(target)

    def _calc_agent(self, context, output):
        target, offset = self._unpack(context)
        output.SetFromVector(target + offset)

    def DoCalcTimeDerivatives(self, context, derivatives):
        x = context.get_continuous_state_vector().CopyToVector()
        thrust = self._thrust_port.Eval(context)
        R, rho = x[0:3], x[3:6]
        xdot = np.empty(12)
        xdot[0:6] = x[6:12]
        xdot[6:9] = self._gravity(R)
        xdot[9:12] = differential_gravity(R, rho, self._mu, self._orbit.gravity_model) + lvlh_rotation(
            x[_TARGET_STATE]
        ) @ (thrust * (KM_PER_M / self._mass))
        derivatives.SetFromVector(xdot)
