"""The inspection scene drawn in Meshcat while the simulation runs."""

from __future__ import annotations

import numpy as np
from pydrake.geometry import Meshcat
from pydrake.math import RigidTransform
from pydrake.systems.framework import BasicVector, DiagramBuilder, EventStatus, LeafSystem

from drake_inspect.dynamics.zoh import dense_trajectory
from drake_inspect.scenario import Scenario
from drake_inspect.sim.diagram import InspectionLoop
from drake_inspect.viz.animation import (
    HORIZON_RGBA,
    M_PER_KM,
    PATH_RGBA,
    apply_updates,
    draw_static_scene,
    drawn_km,
    set_line,
    set_sight_lines,
    step_updates,
)
from drake_inspect.viz.scene import AnimationParams, SceneGeometry, plan_positions_km


class LiveInspectionScene(LeafSystem):
    """Draws the agent, its path, the plan and the points' covariance in a Meshcat every dt.

    .. pydrake_system::

        name: LiveInspectionScene
        input_ports:
        - agent_state
        - covariance
        - estimate
        - true_points
        - visible
        - planned_states
        - planned_thrust
        - thrust

    Publishes every dt from t_0 (and on a forced publish).  Drake publishes
    before that instant's updates, so at t_i the inputs hold x(t_i), P(t_i),
    the estimates, the true points and the flags of the measurement absorbed
    at t_i, and the controller's outputs of its solve at t_{i-1}: the scene
    shows the agent at x(t_i), the ellipsoids and colours of P(t_i), the lines
    of sight of that measurement (none at t_0: the prior absorbed nothing), the
    arc just flown, [t_{i-1}, t_i] (propagated from x(t_{i-1}), which the
    system's one state holds from its update at t_{i-1}, under the thrust the
    plant received on it), and the plan made at t_{i-1}, the one being
    followed (its ZOH trajectory through planned_states under planned_thrust).  The scene is the one
    :func:`~drake_inspect.viz.animation.record_animation` draws, with the same
    drawing functions; a recording replaces it after the run.

    Args:
        meshcat: where to draw.
        scenario: the run's scenario (dt in s, limits in km, the plant for the arcs).
        points_km: (a, 3) the points of interest at t_0, km.
        params: how to draw (scales, units as in AnimationParams).
    """

    def __init__(
        self, meshcat: Meshcat, scenario: Scenario, points_km: np.ndarray, params: AnimationParams | None = None
    ):
        super().__init__()
        self._meshcat = meshcat
        self._scenario = scenario
        self._params = params or AnimationParams()
        self._geometry = SceneGeometry.from_scenario(scenario, points_km)
        a = len(self._geometry.points_km)
        N = scenario.mpc.horizon_steps
        dt = scenario.time_step_s
        self._agent_state_port = self.DeclareVectorInputPort(name="agent_state", size=6)
        self._covariance_port = self.DeclareVectorInputPort(name="covariance", size=9 * a)
        self._estimate_port = self.DeclareVectorInputPort(name="estimate", size=3 * a)
        self._true_points_port = self.DeclareVectorInputPort(name="true_points", size=3 * a)
        self._visible_port = self.DeclareVectorInputPort(name="visible", size=a)
        self._planned_states_port = self.DeclareVectorInputPort(name="planned_states", size=(N + 1) * 6)
        self._planned_thrust_port = self.DeclareVectorInputPort(name="planned_thrust", size=N * 3)
        self._thrust_port = self.DeclareVectorInputPort(name="thrust", size=3)
        # x(t_{i-1}) for the arc drawn at t_i; NaN until the first update.
        self._previous_state_index = self.DeclareDiscreteState(BasicVector(np.full(6, np.nan)))
        self.DeclarePeriodicDiscreteUpdateEvent(dt, 0.0, self._remember_state)
        self.DeclarePeriodicPublishEvent(dt, 0.0, self._publish)
        self.DeclareForcedPublishEvent(self._publish)
        draw_static_scene(meshcat, self._geometry, self._params, has_sun=False)

    @property
    def geometry(self) -> SceneGeometry:
        return self._geometry

    def get_agent_state_input_port(self):
        return self._agent_state_port

    def get_covariance_input_port(self):
        return self._covariance_port

    def get_estimate_input_port(self):
        return self._estimate_port

    def get_true_points_input_port(self):
        return self._true_points_port

    def get_visible_input_port(self):
        return self._visible_port

    def get_planned_states_input_port(self):
        return self._planned_states_port

    def get_planned_thrust_input_port(self):
        return self._planned_thrust_port

    def get_thrust_input_port(self):
        return self._thrust_port

    def _remember_state(self, context, discrete_state) -> EventStatus:
        discrete_state.set_value(self._previous_state_index, self._agent_state_port.Eval(context))
        return EventStatus.Succeeded()

    def _publish(self, context) -> EventStatus:
        time_s = context.get_time()
        state = self._agent_state_port.Eval(context)
        points_km = self._true_points_port.Eval(context).reshape(-1, 3)
        updates = step_updates(
            self._geometry,
            self._params,
            self._covariance_port.Eval(context),
            np.eye(3),
            points_km,
            self._estimate_port.Eval(context).reshape(-1, 3),
            None,
        )
        apply_updates(self._meshcat, updates)
        self._meshcat.SetTransform("/drake/agent", RigidTransform(M_PER_KM * np.asarray(state[:3])))
        dt = self._scenario.time_step_s
        step = int(np.ceil(time_s / dt - 1e-9)) - 1  # the step just flown, whose plan the inputs hold
        previous = context.get_discrete_state(self._previous_state_index).get_value()
        if step >= 0 and np.all(np.isfinite(previous)):
            _, arc = dense_trajectory(
                self._scenario.plant,
                dt,
                np.array([step * dt]),
                previous[None],
                self._thrust_port.Eval(context)[None],
                time_s,
            )
            set_line(self._meshcat, f"/drake/path/{step}", arc, PATH_RGBA)
            seen = self._visible_port.Eval(context) > 0.5
            if np.any(seen):
                set_sight_lines(self._meshcat, "/drake/sight/live", state[:3], drawn_km(self._params, points_km)[seen])
            else:
                self._meshcat.Delete("/drake/sight/live")
        plan = self._planned_states_port.Eval(context)
        if step >= 0 and np.all(np.isfinite(plan)):  # NaN until the first solve
            positions = plan_positions_km(self._scenario, step * dt, plan, self._planned_thrust_port.Eval(context))
            set_line(self._meshcat, "/drake/horizon/live", positions, HORIZON_RGBA, width=3.0)
        self._meshcat.SetSimulationTime(time_s)
        return EventStatus.Succeeded()


def AddLiveInspectionScene(
    builder: DiagramBuilder,
    loop: InspectionLoop,
    meshcat: Meshcat,
    scenario: Scenario,
    params: AnimationParams | None = None,
) -> LiveInspectionScene:
    """Adds a LiveInspectionScene named "live_scene" fed by ``loop``'s systems; returns it.

    The prebuild hook of :func:`~drake_inspect.sim.diagram.BuildInspectionDiagram`, e.g.
    ``run_closed_loop(scenario, prebuild=lambda b, loop: AddLiveInspectionScene(b, loop, meshcat, scenario))``.
    """
    live = builder.AddNamedSystem("live_scene", LiveInspectionScene(meshcat, scenario, loop.sensor.points_km, params))
    builder.Connect(loop.plant.get_state_output_port(), live.get_agent_state_input_port())
    builder.Connect(loop.estimator.get_covariance_output_port(), live.get_covariance_input_port())
    builder.Connect(loop.estimator.get_estimate_output_port(), live.get_estimate_input_port())
    builder.Connect(loop.sensor.get_true_points_output_port(), live.get_true_points_input_port())
    builder.Connect(loop.sensor.get_visible_output_port(), live.get_visible_input_port())
    builder.Connect(loop.controller.get_planned_states_output_port(), live.get_planned_states_input_port())
    builder.Connect(loop.controller.get_planned_thrust_output_port(), live.get_planned_thrust_input_port())
    builder.Connect(loop.thruster.get_output_port(), live.get_thrust_input_port())
    return live
