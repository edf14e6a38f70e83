"""Wires plant, sensor, estimator and controller into the paper's closed loop, and its loggers."""

from __future__ import annotations

import dataclasses
from collections.abc import Callable

from pydrake.systems.framework import Diagram, DiagramBuilder
from pydrake.systems.primitives import LogVectorOutput, MatrixGain, VectorLogSink

from drake_inspect.scenario import Scenario
from drake_inspect.sensing.model import MeasurementModel
from drake_inspect.systems.covariance_estimator import CovarianceEstimator
from drake_inspect.systems.faults import NavigationError
from drake_inspect.systems.hcw_plant import HcwPlant
from drake_inspect.systems.mpc_controller import InspectionMpcController
from drake_inspect.systems.orbital_plant import OrbitalPlant
from drake_inspect.systems.target_sensor import TargetPointSensor

#: Loggers of the controller's outputs and of the thrust it commands: a sample at t_i holds what the
#: controller decided at t_{i-1} (its outputs are its discrete state, and Drake's loggers sample before
#: that instant's updates).  Every other logger's sample at t_i holds what the controller used at t_i.
DECIDED_BEFORE_SAMPLE = (
    "thrust",
    "applied_thrust",
    "value",
    "solver_status",
    "solve_time",
    "iterations",
    "planned_states",
    "planned_thrust",
    "planned_covariance_trace",
    "plan_source",
    "certificate",
)


@dataclasses.dataclass
class InspectionLoop:
    """The systems :func:`AddInspectionLoop` added."""

    # The truth (scenario.plant.model): HcwPlant, or OrbitalPlant for two_body and j2.
    plant: HcwPlant | OrbitalPlant
    sensor: TargetPointSensor
    estimator: CovarianceEstimator
    controller: InspectionMpcController
    # Applied thrust = gain * commanded thrust (faults.thruster_efficiency, dead_thruster_axes); identity nominally.
    thruster: MatrixGain
    # The state the controller sees (faults.navigation_*); the true state nominally.
    navigation: NavigationError


def AddInspectionLoop(builder: DiagramBuilder, scenario: Scenario) -> InspectionLoop:
    """Adds and connects the systems of the paper's loop and its faults; returns them.

    The plant is the truth ``scenario.plant.model`` selects: HcwPlant (hcw) or OrbitalPlant (two_body,
    j2), the same ``thrust`` and ``state`` ports; the MPC plans with HCW either way.
    plant.state -> sensor, navigation -> controller.state; sensor.measurement,
    noise_covariance, visible -> estimator; one MeasurementModel (noise, gates,
    target) for the sensor, the estimator's A_theta and the controller; estimator.covariance ->
    controller; controller.thrust -> thruster -> plant.thrust.  The faults
    (scenario.faults) live in the sensor's dropout, the thruster gain and the
    navigation error; with none they pass everything through unchanged.  The
    dispersion (scenario.dispersion) sets the plant's x(t_0) and the filter's
    initial estimate.  Every port stays available for further connections or
    logging.
    """
    scenario.validate()
    dt = scenario.time_step_s
    faults = scenario.faults
    initial_state = scenario.dispersion.initial_state(scenario.initial_state)
    truth = OrbitalPlant if scenario.plant.orbital else HcwPlant
    plant = builder.AddNamedSystem("plant", truth(scenario.plant, initial_state))
    # One model of the measurement and the target, shared by the sensor, the estimator and the controller.
    model = MeasurementModel.from_scenario(scenario)
    sensor = builder.AddNamedSystem(
        "sensor",
        TargetPointSensor(
            model,
            dt,
            dropout_probability=faults.measurement_dropout_probability,
            dropout_seed=faults.seed,
        ),
    )
    initial_estimate = scenario.dispersion.initial_estimate(sensor.points_km, scenario.estimator.initial_covariance_km2)
    estimator = builder.AddNamedSystem(
        "estimator",
        CovarianceEstimator(scenario.estimator, dt, initial_estimate, target=model.target),
    )
    thruster = builder.AddNamedSystem("thruster", MatrixGain(faults.thruster_gain()))
    navigation = builder.AddNamedSystem("navigation", NavigationError(faults, dt))
    controller = builder.AddNamedSystem("controller", InspectionMpcController.from_scenario(scenario, model))
    builder.Connect(controller.get_thrust_output_port(), thruster.get_input_port())
    builder.Connect(thruster.get_output_port(), plant.get_thrust_input_port())
    builder.Connect(plant.get_state_output_port(), sensor.get_agent_state_input_port())
    builder.Connect(plant.get_state_output_port(), navigation.get_true_state_input_port())
    builder.Connect(navigation.get_state_output_port(), controller.get_state_input_port())
    builder.Connect(sensor.get_measurement_output_port(), estimator.get_measurement_input_port())
    builder.Connect(sensor.get_noise_covariance_output_port(), estimator.get_noise_covariance_input_port())
    builder.Connect(sensor.get_visible_output_port(), estimator.get_visible_input_port())
    builder.Connect(estimator.get_covariance_output_port(), controller.get_covariance_input_port())
    return InspectionLoop(plant, sensor, estimator, controller, thruster, navigation)


def BuildInspectionDiagram(
    scenario: Scenario, prebuild: Callable[[DiagramBuilder, InspectionLoop], None] | None = None
) -> tuple[Diagram, InspectionLoop, dict[str, VectorLogSink]]:
    """The closed loop plus loggers sampling every dt; returns (diagram, loop, loggers).

    ``prebuild(builder, loop)``, if given, runs before the diagram is built: it may add and connect more
    systems (a viewer, e.g. ``drake_inspect.viz.meshcat_live.AddLiveInspectionScene``).

    Loggers (Drake's LogVectorOutput, publish period dt) by name: state (the
    plant's, true), navigation_state (what the controller sees), covariance,
    covariance_trace, estimate, noise_covariance (the sensor's V_j(x(t)), 9a),
    visible and true_points (the sensor's), thrust (commanded), applied_thrust
    (the thruster's output, what the plant receives), value, solver_status,
    solve_time, iterations, planned_states, planned_thrust, planned_covariance_trace, plan_source,
    certificate (:class:`~drake_inspect.mpc.certificate.Certificate`); with an OrbitalPlant also
    target_inertial_state and agent_inertial_state (ECI, km and km/s).
    A sample at t_i holds the values before the updates at t_i: the plant state, the navigation state
    and the estimator's posterior at t_i are what the controller used at t_i; the loggers of
    :data:`DECIDED_BEFORE_SAMPLE` hold the controller's step at t_{i-1}.
    """
    builder = DiagramBuilder()
    loop = AddInspectionLoop(builder, scenario)
    dt = scenario.time_step_s
    ports = {
        "state": loop.plant.get_state_output_port(),
        "navigation_state": loop.navigation.get_state_output_port(),
        "covariance": loop.estimator.get_covariance_output_port(),
        "covariance_trace": loop.estimator.get_covariance_trace_output_port(),
        "estimate": loop.estimator.get_estimate_output_port(),
        "noise_covariance": loop.sensor.get_noise_covariance_output_port(),
        "visible": loop.sensor.get_visible_output_port(),
        "true_points": loop.sensor.get_true_points_output_port(),
        "thrust": loop.controller.get_thrust_output_port(),
        "applied_thrust": loop.thruster.get_output_port(),
        "value": loop.controller.get_value_output_port(),
        "solver_status": loop.controller.get_solver_status_output_port(),
        "solve_time": loop.controller.get_solve_time_output_port(),
        "iterations": loop.controller.get_iterations_output_port(),
        "planned_states": loop.controller.get_planned_states_output_port(),
        "planned_covariance_trace": loop.controller.get_planned_covariance_trace_output_port(),
        "planned_thrust": loop.controller.get_planned_thrust_output_port(),
        "plan_source": loop.controller.get_plan_source_output_port(),
        "certificate": loop.controller.get_certificate_output_port(),
    }
    if isinstance(loop.plant, OrbitalPlant):
        ports["target_inertial_state"] = loop.plant.get_target_inertial_state_output_port()
        ports["agent_inertial_state"] = loop.plant.get_agent_inertial_state_output_port()
    loggers = {}
    for name, port in ports.items():
        loggers[name] = LogVectorOutput(port, builder, dt)
        loggers[name].set_name(f"{name}_logger")
    if prebuild is not None:
        prebuild(builder, loop)
    diagram = builder.Build()
    diagram.set_name("inspection_loop")
    return diagram, loop, loggers
