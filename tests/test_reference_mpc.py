"""The literal transcription of eqs. 22-33 against the project's formulation: the paper's horizons, full blocks."""

import dataclasses

import numpy as np
import pytest
from smooth_propagation import numpy_propagation

from drake_inspect.mpc.literal import diagonal_storage_vector, solve_literal_transcription
from drake_inspect.mpc.params import MpcParams
from drake_inspect.mpc.program import InspectionMpcProgram
from drake_inspect.mpc.solution import SolverStatus
from drake_inspect.scenario import Scenario
from drake_inspect.sensing.model import MeasurementModel
from drake_inspect.sensing.params import SensorParams
from drake_inspect.sensing.target import cube_face_points
from drake_inspect.sim.reference_loop import ReferenceLoop, warm_started

#: First closed-loop steps compared: the approach from the NMC, where the optimum moves most.
_STEPS = 4
#: J* of two solves of one problem (two formulations, two solvers, or one optimum's plan solved again):
#: ten times the solvers' own tolerances (SNOPT's "Major optimality tolerance" and IPOPT's constr_viol_tol,
#: 1e-6), relative.  With IPOPT told the objective's unit (obj_scaling_factor) the literal optimum matched the
#: project's to ~1e-8 on one machine; another measured 3.4e-7 where a test asserted 1e-8.
_SOLVER_AGREEMENT = 1e-5
#: The thrust, weighted 1e-6 per N^2, is only weakly determined by the optimum, so it matches to 1e-4 N.
_THRUST_TOLERANCE_N = 1e-4
#: The literal problem takes IPOPT 100-200 iterations on these horizons, and a 1-ulp change
#: of its guess moves the count by tens; the test is about the optimum, not the count.
_LITERAL_MAX_ITERATIONS = 1000


@pytest.fixture(scope="module")
def paper_horizons():
    """(scenario, project program, [(state, covariance blocks, project SNOPT solution)] per step of the loop)."""
    scenario = Scenario()
    program = InspectionMpcProgram.from_scenario(scenario)
    blocks = np.repeat(np.array(scenario.estimator.initial_covariance_km2)[None], 8, axis=0)
    steps = ReferenceLoop.from_scenario(scenario).run(
        scenario.initial_state, blocks, _STEPS, warm_started(program), scenario.time_step_s
    )
    assert all(step.solution.status == SolverStatus.CONVERGED for step in steps)
    return scenario, program, [(step.state, step.covariance_blocks, step.solution) for step in steps]


@pytest.mark.parametrize("step", range(_STEPS))
def test_literal_ipopt_reaches_the_project_optimum(paper_horizons, step):
    scenario, program, horizons = paper_horizons
    state, blocks, project = horizons[step]
    params = dataclasses.replace(scenario.mpc, solver="ipopt", max_iterations=_LITERAL_MAX_ITERATIONS)
    literal = solve_literal_transcription(state, blocks, scenario, params)
    assert literal.status == SolverStatus.CONVERGED
    assert literal.solver == "ipopt" and literal.iterations > 0
    assert abs(literal.value - project.value) <= _SOLVER_AGREEMENT * abs(project.value)
    np.testing.assert_allclose(literal.plan.thrust_N[0], project.plan.thrust_N[0], atol=_THRUST_TOLERANCE_N)
    # The literal program's covariance is the full Kalman map's along its own plan, to IPOPT's tol on
    # the unscaled equality rows.
    np.testing.assert_allclose(
        literal.covariance_trace_km2, program.check.covariance_trace(blocks, literal.plan), rtol=1e-5
    )
    violations = program.check.violations(state, blocks, literal.plan)
    assert max(violations.values()) < 1e-6, violations


def test_diagonal_storage_vector_is_the_papers_gamma():
    blocks = np.stack([np.diag([1.0, 2.0, 3.0]), np.diag([4.0, 5.0, 6.0])])
    np.testing.assert_array_equal(diagonal_storage_vector(blocks), [1, 2, 3, 4, 5, 6])
    blocks[1, 0, 2] = blocks[1, 2, 0] = 0.5
    with pytest.raises(ValueError, match="diagonal"):
        diagonal_storage_vector(blocks)


@pytest.mark.parametrize("count", [8, 64, 512])
def test_cube_face_points_lie_on_every_face(count):
    points = cube_face_points(2.0, count)
    assert points.shape == (count, 3)
    np.testing.assert_allclose(np.abs(points).max(axis=1), 1.0)
    axis = np.argmax(np.abs(points), axis=1)
    faces = 2 * axis + (points[np.arange(count), axis] > 0)
    assert set(faces) == set(range(6))
    assert len(np.unique(points.round(12), axis=0)) == count


@pytest.mark.parametrize("solver", ["snopt", "ipopt"])
def test_iteration_count_is_read_from_the_print_file(paper_horizons, solver):
    scenario, program, horizons = paper_horizons
    state, blocks, _ = horizons[0]
    literal = solve_literal_transcription(
        state, blocks, scenario, dataclasses.replace(scenario.mpc, solver=solver, max_iterations=3)
    )
    assert literal.status == SolverStatus.ITERATION_LIMIT
    assert literal.iterations == 3
    # Stopped short, the raw gamma rows need not follow the plan: value and traces are the plan's own.
    np.testing.assert_allclose(literal.value, program.check.cost(blocks, literal.plan), rtol=1e-12)
    np.testing.assert_allclose(
        literal.covariance_trace_km2, program.check.covariance_trace(blocks, literal.plan), rtol=1e-12
    )


def test_the_literal_transcription_refuses_inputs_it_cannot_state():
    scenario = Scenario()
    scenario.sensor.self_occlusion = True
    state = np.array(scenario.initial_state)
    with pytest.raises(ValueError, match="covariance has 7 blocks, the model 8 points"):
        solve_literal_transcription(state, np.tile(np.eye(3), (7, 1, 1)), scenario)
    with pytest.raises(ValueError, match="time_s must be finite"):
        solve_literal_transcription(state, np.tile(np.eye(3), (8, 1, 1)), scenario, time_s=np.nan)


# ------------------------------------------------------------------- full blocks
#: Sunlit side at t = 600 s (s = [0.78, -0.63, 0]): lit faces in view, the sun behind the camera.
_GEOMETRY_STATE = np.array([0.06, -0.05, 0.01, 0.0, 0.0, 0.0])
_GEOMETRY_TIME_S = 600.0
_GEOMETRY_BLOCKS = np.tile(1e-6 * np.diag([2.0, 1.0, 3.0]), (8, 1, 1))
_SUNLIT_GATES = dict(illumination=True, field_of_view=True, sun_exclusion=True)


def geometry_scenario(name: str, solver: str, update: str = "weighted") -> Scenario:
    """camera.yaml's or sunlit.yaml's sensor, N = 4 (3), the soft bound and the literal's eqs. 23-33 only (K = 0)."""
    scenario = Scenario()
    gates = _SUNLIT_GATES if name == "sunlit" else {}
    scenario.sensor = SensorParams(noise_model="range_bearing", self_occlusion=True, **gates)
    # Sunlit's literal IPOPT at N = 4 needs from 350 to over 1000 iterations from this guess (an ulp
    # change of the model's arithmetic moved it from one to the other); at N = 3 it takes about 120.
    horizon = 3 if (name, solver) == ("sunlit", "ipopt") else 4
    scenario.mpc = MpcParams(
        horizon_steps=horizon,
        terminal_covariance_bound="soft",
        solver=solver,
        max_iterations=_LITERAL_MAX_ITERATIONS,
        visibility_update=update,
    )
    return scenario


@pytest.fixture(scope="module")
def literal_geometry():
    """(scenario, model, literal solution) per (name, solver, smooth update), each solved once."""
    cache = {}

    def solve(name: str, solver: str, update: str = "weighted"):
        if (name, solver, update) not in cache:
            scenario = geometry_scenario(name, solver, update)
            literal = solve_literal_transcription(_GEOMETRY_STATE, _GEOMETRY_BLOCKS, scenario, time_s=_GEOMETRY_TIME_S)
            cache[name, solver, update] = scenario, MeasurementModel.from_scenario(scenario), literal
        return cache[name, solver, update]

    return solve


@pytest.mark.parametrize(
    "name, solver, update",
    [
        ("camera", "snopt", "weighted"),
        ("sunlit", "snopt", "weighted"),
        ("sunlit", "ipopt", "weighted"),
        ("sunlit", "snopt", "expected"),
    ],
)
def test_the_literal_full_block_plan_covariance_is_the_independent_propagation(literal_geometry, name, solver, update):
    scenario, model, dut = literal_geometry(name, solver, update)
    assert dut.status == SolverStatus.CONVERGED and dut.solver == solver
    assert dut.plan.start_time_s == _GEOMETRY_TIME_S
    positions = dut.plan.states[1:, :3]
    expected = numpy_propagation(
        model, _GEOMETRY_BLOCKS, positions, _GEOMETRY_TIME_S, 60.0, 1e-6, scenario.mpc.smoothing, update
    )
    # The literal's raw km^2 rows meet their equality to the solver's tolerance on the unscaled rows:
    # 4e-8 relative at worst (SNOPT), 1e-11 (IPOPT); ten times the solvers' 1e-6 is allowed.
    np.testing.assert_allclose(dut.covariance_trace_km2, expected, rtol=_SOLVER_AGREEMENT)
    program = InspectionMpcProgram(scenario.plant, model, 1e-6, scenario.mpc, 60.0)
    # J* is eq. 22 plus the soft bound's S Gamma_f rho_s sigma at its own plan.
    np.testing.assert_allclose(dut.value, program.check.cost(_GEOMETRY_BLOCKS, dut.plan), rtol=_SOLVER_AGREEMENT)
    violations = program.check.violations(_GEOMETRY_STATE, _GEOMETRY_BLOCKS, dut.plan)
    assert max(v for group, v in violations.items() if group != "terminal_covariance") < 1e-6, violations


def test_the_literal_full_block_and_the_project_share_the_optimum(literal_geometry):
    # The gates make the problem non-convex: from the same zero-thrust guess the two formulations can
    # reach different local optima (on camera at N = 4 the project's cold IPOPT stopped 2% dearer than
    # the literal's), and the literal's SNOPT, on the unscaled problem, can stop short of an optimum.
    # So J* is compared at one optimum: the project's program (both solvers) started at the plan of
    # the literal's IPOPT reaches the literal's J*.  Sunlit at N = 3, where the literal IPOPT converges in
    # about 120 iterations (camera at N = 4 takes about 300: 20 s of CI).  Both stop at optimality
    # tolerances of 1e-6 on scaled problems, so J* agrees to about that, relative (measured on camera:
    # 1e-11 on one 2-core machine, 3.4e-7 with SNOPT on another); the test allows ten times the
    # solvers' tolerance.
    scenario, model, literal = literal_geometry("sunlit", "ipopt")
    assert literal.status == SolverStatus.CONVERGED
    for solver in ("snopt", "ipopt"):
        params = dataclasses.replace(scenario.mpc, solver=solver)
        program = InspectionMpcProgram(scenario.plant, model, 1e-6, params, 60.0)
        dut = program.solve(_GEOMETRY_STATE, _GEOMETRY_BLOCKS, literal.plan, time_s=_GEOMETRY_TIME_S)
        assert dut.status == SolverStatus.CONVERGED, solver
        assert abs(dut.value - literal.value) <= _SOLVER_AGREEMENT * abs(literal.value), solver
        np.testing.assert_allclose(dut.plan.thrust_N[0], literal.plan.thrust_N[0], atol=_THRUST_TOLERANCE_N)


def test_the_paper_literal_takes_any_number_of_points_like_the_project():
    # The paper's point series (benchmarks/mpc_solve.py): 64 points on the default 8-corner model.
    scenario = Scenario()
    # Gamma_f scaled by a/8, as in the series; 60 m out at rest, so two steps can meet it.
    params = dataclasses.replace(scenario.mpc, solver="ipopt", horizon_steps=2, terminal_covariance_trace_km2=4e-5)
    state, blocks = np.array([0.06, 0.0, 0.0, 0.0, 0.0, 0.0]), np.tile(1e-6 * np.eye(3), (64, 1, 1))
    literal = solve_literal_transcription(state, blocks, scenario, params)
    project = InspectionMpcProgram(
        scenario.plant,
        MeasurementModel.from_scenario(scenario),
        scenario.estimator.process_noise_km2,
        dataclasses.replace(params, solver="snopt"),
        scenario.time_step_s,
    ).solve(state, blocks)
    assert literal.status == project.status == SolverStatus.CONVERGED
    assert abs(literal.value - project.value) <= _SOLVER_AGREEMENT * abs(project.value)


def test_the_literal_check_judges_the_measured_state_against_the_true_r_min():
    # As the project program's check: 55 m out is inside r_min + margin but outside r_min, safe, and no
    # plan can move it (a few iterations suffice: the verdict is on the state alone).
    scenario = Scenario()
    params = dataclasses.replace(scenario.mpc, solver="ipopt", keep_out_margin_km=0.01, max_iterations=3)
    blocks = np.tile(np.eye(3), (8, 1, 1))
    for state, expected_km in (([0.055, 0, 0, 0, 0, 0], 0.0), ([0.045, 0, 0, 0, 0, 0], 0.005)):
        dut = solve_literal_transcription(np.array(state, float), blocks, scenario, params)
        np.testing.assert_allclose(dut.violations["initial_distance"], expected_km, atol=1e-15)
