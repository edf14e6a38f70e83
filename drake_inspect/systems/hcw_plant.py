"""The HCW plant: the agent's relative motion in the target's LVLH frame as a Drake system."""

import dataclasses

import numpy as np
from pydrake.systems.framework import BasicVector_, LeafSystem_
from pydrake.systems.scalar_conversion import TemplateSystem

from drake_inspect.dynamics.hcw import HcwPlantParams, hcw_continuous_matrices
from drake_inspect.validation import require_vector


@TemplateSystem.define("HcwPlant_")
def HcwPlant_(T):
    class Impl(LeafSystem_[T]):
        """Continuous-time HCW relative motion of the agent in the target's LVLH frame.

        .. pydrake_system::

            name: HcwPlant
            input_ports:
            - thrust
            output_ports:
            - state

        The state is [r_x r_y r_z v_x v_y v_z] in km and km/s (x radial, y
        along-track, z cross-track); thrust is [F_x F_y F_z] in N:

            d/dt x = A_c x + B_c F,   B_c = [0; I_3] / (1000 m)

        Supports scalar conversion to AutoDiffXd and Expression, so Drake's
        Linearize and symbolic tools apply.

        Args:
            params: orbit (km^3/s^2, km) and agent mass (kg).
            initial_state: the default context's state [km, km/s]; zeros if
                not given.
        """

        def _construct(self, params: HcwPlantParams | None = None, initial_state=None, converter=None):
            LeafSystem_[T].__init__(self, converter)
            self._params = dataclasses.replace(params) if params is not None else HcwPlantParams()
            self._params.validate()
            self._initial_state = (
                np.zeros(6) if initial_state is None else require_vector("initial_state", initial_state, 6)
            )
            self._A, self._B = hcw_continuous_matrices(self._params)
            self.DeclareContinuousState(BasicVector_[T](self._initial_state.tolist()), 3, 3, 0)
            self._thrust_port = self.DeclareVectorInputPort(name="thrust", size=3)
            self._state_port = self.DeclareVectorOutputPort(
                name="state", size=6, calc=self._calc_state, prerequisites_of_calc={self.all_state_ticket()}
            )

        def _construct_copy(self, other, converter=None):
            Impl._construct(self, other._params, other._initial_state, converter=converter)

        @property
        def params(self) -> HcwPlantParams:
            return dataclasses.replace(self._params)

        def get_thrust_input_port(self):
            return self._thrust_port

        def get_state_output_port(self):
            return self._state_port

        def _calc_state(self, context, output):
            output.SetFromVector(context.get_continuous_state_vector().CopyToVector())

        def DoCalcTimeDerivatives(self, context, derivatives):
            x = context.get_continuous_state_vector().CopyToVector()
            derivatives.SetFromVector(self._A @ x + self._B @ self._thrust_port.Eval(context))

    return Impl


HcwPlant = HcwPlant_[None]
