"""The nonlinear orbital truth: the target and the agent integrated about Earth, seen in the target's LVLH frame."""

import dataclasses

import numpy as np
from pydrake.systems.framework import BasicVector, LeafSystem

from drake_inspect.dynamics.hcw import KM_PER_M
from drake_inspect.dynamics.orbit import (
    differential_gravity,
    gravity_acceleration,
    keplerian_to_inertial,
    lvlh_rotation,
    offset_from_relative,
    relative_from_offset,
)
from drake_inspect.dynamics.params import PlantParams
from drake_inspect.validation import require_vector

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

    g the gravity of ``params.model`` (two_body or j2, dynamics.orbit), rho = r_agent - R
    the agent's ECI offset (integrated itself, so the 50 m relative motion keeps
    its digits beside the 6778 km orbit), C the LVLH axes.  The LVLH state is
    r = C^T rho, v = C^T rho' - omega x r with the frame's true rotation and rate
    (omega from R, V and g(R); J2 turns the orbit normal).

    Continuous state (12): generalized positions [R, rho] (km), velocities
    [V, rho'] (km/s).  ``target_inertial_state`` is [R, V] and
    ``agent_inertial_state`` [R + rho, V + rho'] (6 each, km and km/s, ECI).
    The outputs depend on the state only (no direct feedthrough).

    Integrate it at the closed loop's setting,
    :func:`~drake_inspect.systems.integrator.configure_integrator` (Runge-Kutta 5 at an
    absolute 1e-10): after ten orbits the relative state is within 2e-10 km and 5e-13 km/s of
    an independent propagation (tests/test_orbital_plant.py); the error control is absolute,
    so the target's 6778 km orbit sets the step (see :mod:`drake_inspect.systems.integrator`).

    Double only (no AutoDiffXd or Expression): the MPC plans with HCW; this is
    the truth it is held against.

    Args:
        params: the scenario's ``plant`` section: the gravity model (``model``: two_body or j2),
            mu (km^3/s^2), the target's Keplerian elements at t = 0 (km, deg) and the agent's
            mass m (kg; the thrust's acceleration is F / m, F in N); the paper's circular 6778 km
            orbit at 51.6 deg under J2 if not given.
        initial_state: the agent's LVLH relative state at t = 0 [km, km/s]
            (the target at its elements); zeros if not given.
    """

    def __init__(self, params: PlantParams | None = None, initial_state=None):
        super().__init__()
        self._params = dataclasses.replace(params) if params is not None else PlantParams(model="j2")
        self._params.validate("plant")
        if not self._params.orbital:
            raise ValueError(f"plant.model must be two_body or j2 for an OrbitalPlant, got {self._params.model!r}")
        self._mu = float(self._params.gravitational_parameter_km3_s2)
        self._mass = float(self._params.agent_mass_kg)
        self._gravity_model = self._params.model
        self._initial_state = (
            np.zeros(6) if initial_state is None else require_vector("initial_state", initial_state, 6)
        )
        target = keplerian_to_inertial(self._params)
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
    def params(self) -> PlantParams:
        return dataclasses.replace(self._params)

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

    def relative_states(self, continuous_states) -> np.ndarray:
        """What ``state`` outputs, (..., 6) km and km/s, at continuous states (..., 12) [R, rho, V, rho'].

        For a trajectory of this plant's state, e.g. a Simulator's dense output.
        """
        x = np.asarray(continuous_states, dtype=float)
        target, offset = x[..., _TARGET_STATE], x[..., _OFFSET_STATE]
        return relative_from_offset(target, self._gravity(target[..., :3]), offset)

    def _gravity(self, position_km):
        return gravity_acceleration(position_km, self._mu, self._gravity_model)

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
        xdot[9:12] = differential_gravity(R, rho, self._mu, self._gravity_model) + lvlh_rotation(x[_TARGET_STATE]) @ (
            thrust * (KM_PER_M / self._mass)
        )
        derivatives.SetFromVector(xdot)
