import dataclasses

import numpy as np
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.primitives import ConstantVectorSource

from drake_inspect.hcw_plant import HcwPlantParams, natural_motion_circumnavigation
from drake_inspect.kalman import vector_to_blocks
from drake_inspect.mpc_controller import InspectionMpcController
from drake_inspect.mpc_program import MpcPlan, SolverStatus

IDENTITY = np.tile(np.eye(3), (8, 1, 1)).reshape(-1)


def test_ports_and_sizes():
    dut = InspectionMpcController()
    N = dut.program.horizon_steps
    assert dut.get_state_input_port().size() == 6
    assert dut.get_covariance_input_port().size() == 72
    sizes = {
        "thrust": 3,
        "value": 1,
        "solver_status": 1,
        "solve_time": 1,
        "iterations": 1,
        "planned_states": (N + 1) * 6,
        "planned_thrust": N * 3,
        "planned_covariance_trace": N + 1,
    }
    for name, size in sizes.items():
        port = getattr(dut, f"get_{name}_output_port")()
        assert port.get_name() == name and port.size() == size
    # Outputs come from state only, so the controller never closes an algebraic loop.
    assert not dut.HasAnyDirectFeedthrough()


def test_update_solves_and_holds_first_thrust():
    dut = InspectionMpcController()
    context = dut.CreateDefaultContext()
    state = natural_motion_circumnavigation(0.5, 0.0, HcwPlantParams().mean_motion_rad_s)
    dut.get_state_input_port().FixValue(context, state)
    dut.get_covariance_input_port().FixValue(context, IDENTITY)
    np.testing.assert_array_equal(dut.get_thrust_output_port().Eval(context), np.zeros(3))
    assert np.isnan(dut.get_solver_status_output_port().Eval(context)[0])
    updated = dut.EvalUniquePeriodicDiscreteUpdate(context)
    context.SetDiscreteState(updated)
    expected = dut.program.solve(state, IDENTITY.reshape(8, 3, 3))
    assert dut.get_solver_status_output_port().Eval(context)[0] == SolverStatus.CONVERGED
    np.testing.assert_allclose(dut.get_thrust_output_port().Eval(context), expected.plan.thrust_N[0], atol=1e-9)
    np.testing.assert_allclose(dut.get_value_output_port().Eval(context), [expected.value], rtol=1e-9)
    plan = dut.get_planned_states_output_port().Eval(context).reshape(-1, 6)
    np.testing.assert_allclose(plan[0], state, atol=1e-12)
    assert dut.get_iterations_output_port().Eval(context)[0] > 0
    assert dut.get_solve_time_output_port().Eval(context)[0] > 0


def _diagram():
    builder = DiagramBuilder()
    dut = builder.AddSystem(InspectionMpcController())
    state = natural_motion_circumnavigation(0.5, 0.0, HcwPlantParams().mean_motion_rad_s)
    builder.Connect(builder.AddSystem(ConstantVectorSource(state)).get_output_port(), dut.get_state_input_port())
    builder.Connect(
        builder.AddSystem(ConstantVectorSource(IDENTITY)).get_output_port(), dut.get_covariance_input_port()
    )
    return builder.Build(), dut


def test_warm_start_lives_in_the_context_so_reruns_repeat():
    diagram, dut = _diagram()
    runs = []
    for _ in range(2):
        simulator = Simulator(diagram)
        simulator.AdvanceTo(130.0)
        context = dut.GetMyContextFromRoot(simulator.get_context())
        runs.append(
            (dut.get_thrust_output_port().Eval(context).copy(), dut.get_value_output_port().Eval(context).copy())
        )
    np.testing.assert_array_equal(runs[0][0], runs[1][0])
    np.testing.assert_array_equal(runs[0][1], runs[1][1])


def test_failed_solve_falls_back_to_the_shifted_feasible_plan():
    state = natural_motion_circumnavigation(0.5, 0.0, HcwPlantParams().mean_motion_rad_s)
    normal = InspectionMpcController()
    context = normal.CreateDefaultContext()
    normal.get_state_input_port().FixValue(context, state)
    normal.get_covariance_input_port().FixValue(context, IDENTITY)
    context.SetDiscreteState(normal.EvalUniquePeriodicDiscreteUpdate(context))
    first_plan = normal.get_planned_thrust_output_port().Eval(context).reshape(-1, 3).copy()
    A, B = normal.program.dynamics_matrices
    next_state = A @ state + B @ first_plan[0]

    # A solve whose plan breaks a constraint: the shifted first plan is what the controller follows.
    dut = InspectionMpcController()
    solve = dut.program.solve

    def failing_solve(*args):
        solution = solve(*args)
        return dataclasses.replace(
            solution,
            status=SolverStatus.INFEASIBLE,
            violations={**solution.violations, "min_distance": 0.01},
            holds={**solution.holds, "min_distance": False},
        )

    dut.program.solve = failing_solve
    dut_context = dut.CreateDefaultContext()
    dut_context.SetDiscreteState(context.get_discrete_state().Clone())
    dut.get_state_input_port().FixValue(dut_context, next_state)
    dut.get_covariance_input_port().FixValue(dut_context, IDENTITY)
    dut_context.SetDiscreteState(dut.EvalUniquePeriodicDiscreteUpdate(dut_context))
    assert dut.get_solver_status_output_port().Eval(dut_context)[0] != SolverStatus.CONVERGED
    np.testing.assert_allclose(dut.get_thrust_output_port().Eval(dut_context), first_plan[1], atol=1e-12)
    np.testing.assert_allclose(
        dut.get_planned_thrust_output_port().Eval(dut_context).reshape(-1, 3)[:-1], first_plan[1:], atol=1e-12
    )
    # value is the cost of the plan followed, not the rejected solve's J*.
    followed = MpcPlan(
        states=dut.get_planned_states_output_port().Eval(dut_context).reshape(-1, 6),
        thrust_N=dut.get_planned_thrust_output_port().Eval(dut_context).reshape(-1, 3),
    )
    followed_cost = dut.program.check.cost(vector_to_blocks(IDENTITY), followed)
    np.testing.assert_allclose(dut.get_value_output_port().Eval(dut_context)[0], followed_cost, rtol=1e-12)
    np.testing.assert_allclose(
        dut.get_planned_covariance_trace_output_port().Eval(dut_context),
        dut.program.check.covariance_trace(vector_to_blocks(IDENTITY), followed),
        rtol=1e-12,
    )
