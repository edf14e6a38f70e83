"""The inspection scene drawn in Meshcat while the simulation runs."""

from __future__ import annotations

import numpy as np
from pydrake.geometry import Meshcat
from pydrake.math import RigidTransform
from pydrake.systems.framework import EventStatus, LeafSystem

from drake_inspect.animation import (
    HORIZON_RGBA,
    M_PER_KM,
    PATH_RGBA,
    AnimationParams,
    SceneGeometry,
    apply_updates,
    draw_static_scene,
    set_line,
    step_updates,
)
from drake_inspect.closed_loop import dense_trajectory
from drake_inspect.scenario import Scenario


class LiveInspectionScene(LeafSystem):
    """Draws the agent, its path, the plan and the points' covariance in a Meshcat every dt.

    .. pydrake_system::

        name: LiveInspectionScene
        input_ports:
        - agent_state
        - covariance
        - planned_states
        - thrust

    Publishes every dt from t_0 (and on a forced publish).  Drake publishes
    before that instant's updates, so at t_i the inputs hold x(t_i), P(t_i) and
    the controller's outputs of its solve at t_{i-1}: the scene shows the agent
    at x(t_i), the ellipsoids and colours of P(t_i), the arc just flown,
    [t_{i-1}, t_i] (propagated from that plan's alpha_0 = x(t_{i-1}) under the
    thrust held on it), and that plan, the one being followed.  The scene is
    the one :func:`~drake_inspect.animation.record_animation` draws, with the
    same drawing functions; a recording replaces it after the run.

    Args:
        meshcat: where to draw.
        scenario: the run's scenario (dt in s, limits in km, the plant for the arcs).
        points_km: (a, 3) the points of interest, km.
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
        self._agent_state_port = self.DeclareVectorInputPort(name="agent_state", size=6)
        self._covariance_port = self.DeclareVectorInputPort(name="covariance", size=9 * a)
        self._planned_states_port = self.DeclareVectorInputPort(name="planned_states", size=(N + 1) * 6)
        self._thrust_port = self.DeclareVectorInputPort(name="thrust", size=3)
        self.DeclarePeriodicPublishEvent(scenario.time_step_s, 0.0, self._publish)
        self.DeclareForcedPublishEvent(self._publish)
        draw_static_scene(meshcat, self._geometry, self._params, has_sun=False)

    @property
    def geometry(self) -> SceneGeometry:
        return self._geometry

    def get_agent_state_input_port(self):
        return self._agent_state_port

    def get_covariance_input_port(self):
        return self._covariance_port

    def get_planned_states_input_port(self):
        return self._planned_states_port

    def get_thrust_input_port(self):
        return self._thrust_port

    def _publish(self, context) -> EventStatus:
        time_s = context.get_time()
        state = self._agent_state_port.Eval(context)
        covariance = self._covariance_port.Eval(context)
        apply_updates(self._meshcat, step_updates(self._geometry, self._params, covariance, np.eye(3), None))
        self._meshcat.SetTransform("/drake/agent", RigidTransform(M_PER_KM * np.asarray(state[:3])))
        plan = self._planned_states_port.Eval(context).reshape(-1, 6)
        if np.all(np.isfinite(plan)):  # NaN until the first solve
            dt = self._scenario.time_step_s
            step = int(np.ceil(time_s / dt - 1e-9)) - 1  # the step whose plan and thrust these are
            start_s = step * dt
            _, arc = dense_trajectory(
                self._scenario, np.array([start_s]), plan[:1], self._thrust_port.Eval(context)[None], time_s
            )
            set_line(self._meshcat, f"/drake/path/{step}", arc, PATH_RGBA)
            set_line(self._meshcat, "/drake/horizon/live", plan[:, :3], HORIZON_RGBA, width=3.0)
        self._meshcat.SetSimulationTime(time_s)
        return EventStatus.Succeeded()
