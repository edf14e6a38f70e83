import dataclasses

import numpy as np
import pytest
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.primitives import ConstantVectorSource
from support import table1_model

from drake_inspect.dynamics.hcw import HcwPlantParams, natural_motion_circumnavigation
from drake_inspect.estimation.kalman import blocks_to_vector, vector_to_blocks
from drake_inspect.mpc.objectives import SOFT_GROUPS
from drake_inspect.mpc.params import MpcParams
from drake_inspect.mpc.program import InspectionMpcProgram
from drake_inspect.mpc.safety import PlanSource
from drake_inspect.mpc.solution import MpcPlan, SolverStatus
from drake_inspect.scenario import Scenario
from drake_inspect.sim.closed_loop import run_closed_loop
from drake_inspect.sim.reference_loop import ReferenceLoop
from drake_inspect.systems.mpc_controller import InspectionMpcController

IDENTITY = np.tile(np.eye(3), (8, 1, 1)).reshape(-1)


def test_ports_and_sizes():
    dut = table1_controller()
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
        "plan_source": 1,
        "certificate": 4,
    }
    for name, size in sizes.items():
        port = getattr(dut, f"get_{name}_output_port")()
        assert port.get_name() == name and port.size() == size
    # Outputs come from state only, so the controller never closes an algebraic loop.
    assert not dut.HasAnyDirectFeedthrough()


def test_update_solves_and_holds_first_thrust():
    dut = table1_controller()
    context = dut.CreateDefaultContext()
    state = natural_motion_circumnavigation(0.5, 0.0, HcwPlantParams().mean_motion_rad_s)
    dut.get_state_input_port().FixValue(context, state)
    dut.get_covariance_input_port().FixValue(context, IDENTITY)
    np.testing.assert_array_equal(dut.get_thrust_output_port().Eval(context), np.zeros(3))
    assert np.isnan(dut.get_solver_status_output_port().Eval(context)[0])
    assert np.isnan(dut.get_plan_source_output_port().Eval(context)[0])
    updated = dut.EvalUniquePeriodicDiscreteUpdate(context)
    context.SetDiscreteState(updated)
    expected = dut.program.solve(state, IDENTITY.reshape(8, 3, 3))
    assert dut.get_solver_status_output_port().Eval(context)[0] == SolverStatus.CONVERGED
    assert dut.get_plan_source_output_port().Eval(context)[0] == PlanSource.SOLVED
    np.testing.assert_allclose(dut.get_thrust_output_port().Eval(context), expected.plan.thrust_N[0], atol=1e-9)
    np.testing.assert_allclose(dut.get_value_output_port().Eval(context), [expected.value], rtol=1e-9)
    plan = dut.get_planned_states_output_port().Eval(context).reshape(-1, 6)
    np.testing.assert_allclose(plan[0], state, atol=1e-12)
    assert dut.get_iterations_output_port().Eval(context)[0] > 0
    assert dut.get_solve_time_output_port().Eval(context)[0] > 0


def _diagram():
    builder = DiagramBuilder()
    dut = builder.AddSystem(table1_controller())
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


def table1_controller() -> InspectionMpcController:
    """The controller of Table 1's scenario, both programs built from it."""
    return InspectionMpcController.from_scenario(Scenario())


def _step(controller, context, state, covariance):
    controller.get_state_input_port().FixValue(context, state)
    controller.get_covariance_input_port().FixValue(context, covariance)
    context.SetDiscreteState(controller.EvalUniquePeriodicDiscreteUpdate(context))


def _followed(controller, context):
    return MpcPlan(
        states=controller.get_planned_states_output_port().Eval(context).reshape(-1, 6).copy(),
        thrust_N=controller.get_planned_thrust_output_port().Eval(context).reshape(-1, 3).copy(),
    )


@pytest.fixture(scope="module")
def nominal_steps():
    """The paper's first three steps with the unmodified controller: (state, covariance, discrete state) before each."""
    normal = table1_controller()
    context = normal.CreateDefaultContext()
    reference = ReferenceLoop.from_scenario(Scenario())
    state, blocks = (
        natural_motion_circumnavigation(0.5, 0.0, HcwPlantParams().mean_motion_rad_s),
        vector_to_blocks(IDENTITY),
    )
    steps = []
    for _ in range(3):
        steps.append((state, blocks_to_vector(blocks), context.get_discrete_state().Clone()))
        _step(normal, context, state, blocks_to_vector(blocks))
        state, blocks = reference.step(state, blocks, normal.get_thrust_output_port().Eval(context))
    return steps


def _controller_at(step, solve=None, recovery_solve=None):
    """A fresh controller holding ``step``'s discrete state (the plan followed before it); solves may be replaced."""
    dut = table1_controller()
    if solve is not None:
        dut.program.solve = solve(dut.program.solve)
    if recovery_solve is not None:
        dut.recovery_program.solve = recovery_solve(dut.recovery_program.solve)
    context = dut.CreateDefaultContext()
    context.SetDiscreteState(step[2].Clone())
    return dut, context


def _infeasible(solve):
    def failing_solve(*args):
        solution = solve(*args)
        return dataclasses.replace(
            solution,
            status=SolverStatus.INFEASIBLE,
            violations={**solution.violations, "min_distance": 0.01},
            holds={**solution.holds, "min_distance": False},
        )

    return failing_solve


def _previous_plan(step):
    dut = table1_controller()
    context = dut.CreateDefaultContext()
    context.SetDiscreteState(step[2].Clone())
    return _followed(dut, context)


def test_failed_solve_falls_back_to_the_shifted_plan_while_it_passes(nominal_steps):
    # From step 1's plan the shifted plan at step 2 passes every constraint from the new state.
    step = nominal_steps[2]
    state, covariance = step[0], step[1]
    dut, context = _controller_at(step, solve=_infeasible)
    fallback = dut.program.guesses.shifted(_previous_plan(step), state)
    assert all(
        dut.program.check.holds(dut.program.check.violations(state, vector_to_blocks(covariance), fallback)).values()
    )
    _step(dut, context, state, covariance)
    assert dut.get_solver_status_output_port().Eval(context)[0] == SolverStatus.INFEASIBLE
    assert dut.get_plan_source_output_port().Eval(context)[0] == PlanSource.FALLBACK
    np.testing.assert_allclose(dut.get_thrust_output_port().Eval(context), fallback.thrust_N[0], atol=1e-12)
    followed = _followed(dut, context)
    np.testing.assert_allclose(followed.thrust_N, fallback.thrust_N, atol=1e-12)
    # value is the cost of the plan followed, not the rejected solve's J*.
    blocks = vector_to_blocks(covariance)
    np.testing.assert_allclose(
        dut.get_value_output_port().Eval(context)[0], dut.program.check.cost(blocks, followed), rtol=1e-12
    )
    np.testing.assert_allclose(
        dut.get_planned_covariance_trace_output_port().Eval(context),
        dut.program.check.covariance_trace(blocks, followed),
        rtol=1e-12,
    )


def test_a_fallback_that_no_longer_passes_is_not_followed(nominal_steps):
    # From step 0's plan the shifted plan at step 1 dips inside r_min (its appended zero-thrust stage).
    step = nominal_steps[1]
    state, covariance = step[0], step[1]
    dut, context = _controller_at(step, solve=_infeasible)
    blocks = vector_to_blocks(covariance)
    fallback = dut.program.guesses.shifted(_previous_plan(step), state)
    assert dut.program.check.violations(state, blocks, fallback)["min_distance"] > 1e-3
    _step(dut, context, state, covariance)
    assert dut.get_plan_source_output_port().Eval(context)[0] == PlanSource.RECOVERY
    followed = _followed(dut, context)
    assert np.abs(followed.thrust_N[0] - fallback.thrust_N[0]).max() > 1e-3
    # Recovery's plan passes every hard row from the current state, and here every soft one too.
    holds = dut.program.check.holds(dut.program.check.violations(state, blocks, followed))
    assert all(holds.values()), holds
    np.testing.assert_allclose(
        dut.get_value_output_port().Eval(context)[0], dut.program.check.cost(blocks, followed), rtol=1e-12
    )


def test_the_cheaper_of_two_passing_candidates_is_followed(nominal_steps):
    step = nominal_steps[2]
    state, covariance = step[0], step[1]
    blocks = vector_to_blocks(covariance)
    # Unchanged, the new solve is cheaper than the passing fallback: it is followed.
    dut, context = _controller_at(step)
    fallback = dut.program.guesses.shifted(_previous_plan(step), state)
    fallback_cost = dut.program.check.cost(blocks, fallback)
    _step(dut, context, state, covariance)
    assert dut.get_plan_source_output_port().Eval(context)[0] == PlanSource.SOLVED
    assert dut.get_value_output_port().Eval(context)[0] < fallback_cost

    # A solve stopped at the iteration limit on a feasible but dearer plan (that of a thrust weight 1e3
    # times larger): the fallback passes too and is cheaper, so it is followed, as IPOPT's limits need.
    frugal = InspectionMpcProgram(
        HcwPlantParams(), table1_model(), 1e-6, MpcParams(control_weight_per_kN2=1e3), 60.0
    ).solve(state, blocks)

    def dearer(solve):
        def solve_stopped_short(state, blocks, guess, time_s=0.0):
            solution = solve(state, blocks, guess, time_s)
            program = dut.program
            violations, holds, _ = program.check.assess(state, blocks, frugal.plan, SolverStatus.ITERATION_LIMIT)
            value, trace = program.check.cost_and_trace(blocks, frugal.plan)
            return dataclasses.replace(
                solution,
                plan=frugal.plan,
                status=SolverStatus.ITERATION_LIMIT,
                value=value,
                covariance_trace_km2=trace,
                violations=violations,
                holds=holds,
            )

        return solve_stopped_short

    dut, context = _controller_at(step, solve=dearer)
    assert all(dut.program.check.holds(dut.program.check.violations(state, blocks, frugal.plan)).values())
    assert dut.program.check.cost(blocks, frugal.plan) > fallback_cost
    _step(dut, context, state, covariance)
    assert dut.get_solver_status_output_port().Eval(context)[0] == SolverStatus.ITERATION_LIMIT
    assert dut.get_plan_source_output_port().Eval(context)[0] == PlanSource.FALLBACK
    np.testing.assert_allclose(dut.get_value_output_port().Eval(context)[0], fallback_cost, rtol=1e-12)


FAR_STATE = np.array([20.0, 0.0, 0.0, 0.0, 0.0, 0.0])


def test_recovery_when_the_new_solve_is_infeasible():
    dut = table1_controller()
    context = dut.CreateDefaultContext()
    # 20 km out at rest: no plan of N = 8 steps reaches r_max, so the solve is infeasible.
    _step(dut, context, FAR_STATE, IDENTITY)
    assert dut.get_solver_status_output_port().Eval(context)[0] != SolverStatus.CONVERGED
    assert dut.get_plan_source_output_port().Eval(context)[0] == PlanSource.RECOVERY
    followed = _followed(dut, context)
    check = dut.program.check
    violations = check.violations(FAR_STATE, vector_to_blocks(IDENTITY), followed)
    hard = check.holds(violations, SOFT_GROUPS)
    assert all(hard.values()) and violations["terminal_distance"] > 1.0
    np.testing.assert_allclose(dut.get_thrust_output_port().Eval(context), followed.thrust_N[0], atol=1e-12)
    np.testing.assert_allclose(
        dut.get_value_output_port().Eval(context)[0], check.cost(vector_to_blocks(IDENTITY), followed), rtol=1e-12
    )


@pytest.mark.slow
def test_recovery_from_a_far_start_closes_in():
    """From 20 km at rest HCW's tidal acceleration (0.077 m/s^2) beats the thrust (0.02 m/s^2): the
    agent first moves out whatever it does; recovery kills the drift and brings it back inside r_max."""
    scenario = Scenario(initial_state=FAR_STATE.tolist())
    scenario.duration_orbits = 2.5
    run = run_closed_loop(scenario)
    distances = np.linalg.norm(run.states[:, :3], axis=1)
    assert run.plan_source[0] == "recovery" and "solved" in set(run.plan_source)
    assert distances[-1] <= scenario.mpc.max_terminal_distance_km
    assert distances.min() >= scenario.mpc.min_distance_km * (1 - 1e-5)


def test_last_resort_follows_the_least_keep_out_violation(nominal_steps):
    step = nominal_steps[1]
    state, covariance = step[0], step[1]

    def broken(solve):
        def recovery_fails(*args):
            solution = solve(*args)
            return dataclasses.replace(
                solution, status=SolverStatus.FAILED, holds={**solution.holds, "dynamics_position": False}
            )

        return recovery_fails

    dut, context = _controller_at(step, solve=_infeasible, recovery_solve=broken)
    _step(dut, context, state, covariance)
    assert dut.get_plan_source_output_port().Eval(context)[0] == PlanSource.LAST_RESORT
    followed = _followed(dut, context)
    # The plan followed is its thrust re-propagated from the current state, within the bound.
    np.testing.assert_allclose(
        followed.states, dut.program.guesses.from_thrust(state, followed.thrust_N).states, atol=1e-12
    )
    assert np.abs(followed.thrust_N).max() <= dut.program.params.max_thrust_N
    r_min = dut.program.params.min_distance_km
    fallback = dut.program.guesses.shifted(_previous_plan(step), state)
    # The fallback dips inside r_min; the plan followed does less (here: not at all).
    assert np.linalg.norm(fallback.states[1:, :3], axis=1).min() < r_min
    assert np.linalg.norm(followed.states[1:, :3], axis=1).min() >= r_min * (1 - 1e-6)
