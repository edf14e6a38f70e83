"""Faults a run can be given (scenario section ``faults``), and the navigation error between plant and controller.

Every default is "no fault", the paper's run.  AddInspectionLoop wires each
fault into the diagram: dropout in the sensor's ``visible`` flags, thruster
efficiency and dead axes as a gain between controller.thrust and plant.thrust,
navigation error as :class:`NavigationError` between plant.state and
controller.state, the solver iteration cap as ``mpc.max_iterations``.
"""

import dataclasses

import numpy as np
from pydrake.systems.framework import LeafSystem

from drake_inspect.sampling import Stream, sample_generator, sample_index
from drake_inspect.validation import (
    require_non_negative,
    require_non_negative_int,
    require_positive,
    require_probability,
)

#: Thruster axes by name, in LVLH order.
AXES = ("x", "y", "z")


@dataclasses.dataclass
class FaultParams:
    """Measurement, thruster and navigation faults; every default is "no fault"."""

    # p, probability that a whole sample (every point) is lost; the filter then
    # only propagates, P+ = P + W.  Drawn per sample index from ``seed``.
    measurement_dropout_probability: float = 0.0
    # eta, dimensionless: applied thrust = eta u, unknown to the controller (1 = nominal).
    thruster_efficiency: float = 1.0
    # Axes ("x", "y", "z") whose thruster gives no thrust at all (unknown to the controller).
    dead_thruster_axes: list[str] = dataclasses.field(default_factory=list)
    # sigma_r, km: standard deviation of the navigation error on each position
    # component the controller sees, x_nav = x + e, e ~ N(0, diag(sigma_r^2 I, sigma_v^2 I)).
    navigation_position_sigma_km: float = 0.0
    # sigma_v, km/s: same, on each velocity component.
    navigation_velocity_sigma_km_s: float = 0.0
    # Seed of the dropout and navigation draws; sample i uses a generator seeded by (seed, i, stream).
    seed: int = 0

    def validate(self, prefix: str = "faults") -> None:
        require_probability(f"{prefix}.measurement_dropout_probability", self.measurement_dropout_probability)
        require_positive(f"{prefix}.thruster_efficiency", self.thruster_efficiency)
        axes = list(self.dead_thruster_axes)
        for axis in axes:
            if axis not in AXES:
                raise ValueError(f"{prefix}.dead_thruster_axes entries must be one of {list(AXES)}, got {axis!r}")
        if len(set(axes)) != len(axes):
            raise ValueError(f"{prefix}.dead_thruster_axes must not repeat an axis, got {axes}")
        require_non_negative(f"{prefix}.navigation_position_sigma_km", self.navigation_position_sigma_km)
        require_non_negative(f"{prefix}.navigation_velocity_sigma_km_s", self.navigation_velocity_sigma_km_s)
        require_non_negative_int(f"{prefix}.seed", self.seed)

    def thruster_gain(self) -> np.ndarray:
        """The 3x3 map from commanded to applied thrust: eta on live axes, 0 on dead ones."""
        alive = np.array([0.0 if axis in self.dead_thruster_axes else 1.0 for axis in AXES])
        return np.diag(self.thruster_efficiency * alive)

    @property
    def navigation_sigma(self) -> np.ndarray:
        """Standard deviations of the navigation error per state component, (6,) km and km/s."""
        return np.repeat([self.navigation_position_sigma_km, self.navigation_velocity_sigma_km_s], 3)


class NavigationError(LeafSystem):
    """The agent's state as navigation reports it: the true state plus seeded Gaussian error.

    .. pydrake_system::

        name: NavigationError
        input_ports:
        - true_state
        output_ports:
        - state

    x_nav(t) = x(t) + e_i,  e_i ~ N(0, diag(sigma_r^2 I_3, sigma_v^2 I_3)),
    i = floor(t / dt); e_i comes from a generator seeded with (seed, i), held
    over the sample period.  The output is direct feedthrough of the input, so
    a controller updating at t_i reads x(t_i) + e_i, the state at that very
    instant (not the one before it).

    Args:
        params: sigma_r (km), sigma_v (km/s) and seed; the other faults are ignored.
        sample_period_s: dt, s.
    """

    def __init__(self, params: FaultParams | None = None, sample_period_s: float = 60.0):
        super().__init__()
        self._params = dataclasses.replace(params) if params is not None else FaultParams()
        self._params.validate()
        require_positive("sample_period_s", sample_period_s)
        self._period = float(sample_period_s)
        self._sigma = self._params.navigation_sigma
        self._true_state_port = self.DeclareVectorInputPort(name="true_state", size=6)
        self._state_port = self.DeclareVectorOutputPort(name="state", size=6, calc=self._calc_state)

    def get_true_state_input_port(self):
        return self._true_state_port

    def get_state_output_port(self):
        return self._state_port

    def error(self, index: int) -> np.ndarray:
        """e_i of sample ``index``, (6,) km and km/s."""
        if not self._sigma.any():
            return np.zeros(6)
        generator = sample_generator(self._params.seed, index, Stream.NAVIGATION_NOISE)
        return self._sigma * generator.standard_normal(6)

    def _calc_state(self, context, output):
        index = sample_index(context.get_time(), self._period)
        output.SetFromVector(self._true_state_port.Eval(context) + self.error(index))
