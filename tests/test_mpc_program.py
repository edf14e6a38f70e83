import dataclasses

import numpy as np
import pytest
from pydrake.solvers import SolutionResult
from support import table1_model

import drake_inspect.mpc.solvers as solvers
import drake_inspect.mpc.solvers.snopt as snopt_module
from drake_inspect.dynamics.hcw import HcwPlantParams, clohessy_wiltshire_stm, natural_motion_circumnavigation
from drake_inspect.dynamics.zoh import dense_trajectory
from drake_inspect.mpc.channels import channels_needed, covariance_channels
from drake_inspect.mpc.params import MpcParams
from drake_inspect.mpc.program import InspectionMpcProgram
from drake_inspect.mpc.solution import SolverStatus
from drake_inspect.mpc.solvers import backend
from drake_inspect.mpc.solvers.base import ProgramHints, SolverPrintFile, map_solution_result
from drake_inspect.mpc.solvers.snopt import FULL_MEMORY_MAX_VARIABLES
from drake_inspect.mpc.solvers.snopt import options as snopt_options
from drake_inspect.scenario import Scenario
from drake_inspect.sensing.params import SensorParams
from drake_inspect.sim.reference_loop import ReferenceLoop, warm_started

IDENTITY_BLOCKS = np.tile(np.eye(3), (8, 1, 1))
#: Two solves' J* (or a solve's J* against eq. 22 at its plan) agree to ten times the solvers' optimality and
#: feasibility tolerances (1e-6, Table 1), relative.
SOLVER_AGREEMENT = 1e-5


def make_program(solver="snopt", channels=1, **mpc):
    return InspectionMpcProgram(HcwPlantParams(), table1_model(), 1e-6, MpcParams(solver=solver, **mpc), 60.0, channels)


def table1_state():
    return natural_motion_circumnavigation(0.5, 0.0, HcwPlantParams().mean_motion_rad_s)


def test_channels_group_equal_eigenvalues():
    variances, multiplicities = covariance_channels(IDENTITY_BLOCKS, 2)
    np.testing.assert_allclose(variances, [1.0, 1.0])
    np.testing.assert_array_equal(multiplicities, [24, 0])
    blocks = np.tile(np.diag([1.0, 2.0, 2.0]), (4, 1, 1))
    variances, multiplicities = covariance_channels(blocks, 2)
    np.testing.assert_allclose(variances, [1.0, 2.0])
    np.testing.assert_array_equal(multiplicities, [4, 8])
    assert channels_needed(IDENTITY_BLOCKS) == 1 and channels_needed(blocks) == 2
    with pytest.raises(ValueError, match="3 distinct eigenvalues but the MPC program was built for 2"):
        covariance_channels(np.tile(np.diag([1.0, 2.0, 3.0]), (2, 1, 1)), 2)


def test_status_mapping_follows_fmincon_flags():
    assert map_solution_result(SolutionResult.kSolutionFound) == 1
    assert map_solution_result(SolutionResult.kIterationLimit) == 0
    assert map_solution_result(SolutionResult.kInfeasibleConstraints) == -2
    assert map_solution_result(SolutionResult.kUnbounded) == -3
    assert map_solution_result(SolutionResult.kSolverSpecificError) == SolverStatus.FAILED
    assert len({int(s) for s in SolverStatus}) == len(SolverStatus)


@pytest.mark.parametrize("solver", ["snopt", "ipopt"])
def test_each_solve_reports_its_own_iteration_count(solver, monkeypatch):
    dut = make_program(solver)
    state = table1_state()

    def cold_then_from_its_optimum():
        cold = dut.solve(state, IDENTITY_BLOCKS)
        return [cold.iterations, dut.solve(state, IDENTITY_BLOCKS, cold.plan).iterations]

    counts = cold_then_from_its_optimum()
    assert 0 <= counts[1] < counts[0] < 200
    # Restarting the print file after every solve, as after a long sweep, reads the same counts.
    monkeypatch.setattr(SolverPrintFile, "_MAX_BYTES", 1)
    assert cold_then_from_its_optimum() == counts
    limited = make_program(solver, max_iterations=3).solve(state, IDENTITY_BLOCKS)
    assert limited.status == SolverStatus.ITERATION_LIMIT and limited.iterations == 3


@pytest.mark.parametrize(
    "solver, summary", [("snopt", " No. of major iterations  {}\n"), ("ipopt", "Number of Iterations....: {}\n")]
)
def test_a_solve_that_writes_no_summary_reads_as_unknown(solver, summary, tmp_path):
    dut = SolverPrintFile(str(tmp_path / "solver.out"), backend(solver))
    assert dut.read_iterations() == -1  # no file yet
    for count in (7, 12):
        with open(dut.path, "a" if solver == "snopt" else "w") as stream:
            stream.write("banner\n" + summary.format(count))
        assert dut.read_iterations() == count
        assert dut.read_iterations() == -1  # nothing new since


@pytest.mark.parametrize("solver", ["snopt", "ipopt"])
def test_first_horizon_solution_satisfies_every_constraint(solver):
    dut = make_program(solver)
    state = table1_state()
    solution = dut.solve(state, IDENTITY_BLOCKS)
    assert solution.status == SolverStatus.CONVERGED
    assert solution.iterations > 0
    violations = dut.check.violations(state, IDENTITY_BLOCKS, solution.plan)
    assert max(violations.values()) < 1e-6, violations
    # The plan's covariance, carried as log-eigenvalue channels, matches a numpy
    # propagation of the Kalman map of every block along the plan.
    np.testing.assert_allclose(
        solution.covariance_trace_km2, dut.check.covariance_trace(IDENTITY_BLOCKS, solution.plan), rtol=1e-5
    )
    # J* equals eq. 22 re-evaluated at the plan, by hand from the plan's own traces and by Kalman propagation.
    p = dut.params
    thrust_cost = 1e-6 * p.control_weight_per_kN2 * np.sum(solution.plan.thrust_N**2)
    expected = thrust_cost + p.covariance_weight_per_km2 * solution.covariance_trace_km2.sum()
    np.testing.assert_allclose(solution.value, expected, rtol=1e-9)
    constant = p.covariance_weight_per_km2 * 24.0  # S tr Gamma_0, which no plan changes
    # The program's covariance rows hold to SNOPT's feasibility tolerance (1e-6, scaled): ten times that.
    np.testing.assert_allclose(
        solution.value - constant, dut.check.cost(IDENTITY_BLOCKS, solution.plan) - constant, rtol=SOLVER_AGREEMENT
    )
    assert np.abs(solution.plan.thrust_N).max() <= p.max_thrust_N + 1e-6


def test_solvers_agree_on_the_first_horizon():
    state = table1_state()
    snopt = make_program("snopt").solve(state, IDENTITY_BLOCKS)
    ipopt = make_program("ipopt").solve(state, IDENTITY_BLOCKS)
    # Each stops at its own optimality tolerance (1e-6, scaled): J* agrees to ten times that.
    np.testing.assert_allclose(snopt.value, ipopt.value, rtol=SOLVER_AGREEMENT)
    np.testing.assert_allclose(snopt.plan.thrust_N, ipopt.plan.thrust_N, atol=1e-3)


def test_anisotropic_covariance_uses_several_channels():
    prior = np.diag([1.0, 0.5, 0.25])
    blocks = np.tile(prior, (8, 1, 1))
    # The cold first horizon takes SQP 150-200 iterations, at Table 1's limit; this test is about the channels.
    dut = make_program(channels=3, max_iterations=1000)
    state = table1_state()
    solution = dut.solve(state, blocks)
    assert solution.status == SolverStatus.CONVERGED
    np.testing.assert_allclose(
        solution.covariance_trace_km2, dut.check.covariance_trace(blocks, solution.plan), rtol=1e-5
    )
    with pytest.raises(ValueError, match="covariance_channels >= 3"):
        make_program(channels=1).solve(state, blocks)


def test_warm_start_guess_is_consistent_and_cuts_iterations():
    dut = make_program()
    state = table1_state()
    first = dut.solve(state, IDENTITY_BLOCKS)
    A, B = dut.dynamics_matrices
    next_state = A @ state + B @ first.plan.thrust_N[0]
    guess = dut.guesses.shifted(first.plan, next_state)
    np.testing.assert_allclose(guess.states[:-1], first.plan.states[1:], atol=1e-6)
    np.testing.assert_array_equal(guess.thrust_N[-1], np.zeros(3))
    next_state, next_blocks = ReferenceLoop.from_scenario(Scenario()).step(
        state, IDENTITY_BLOCKS, first.plan.thrust_N[0]
    )
    warm = dut.solve(next_state, next_blocks, guess)
    # From the zero-thrust guess SQP needs a few hundred major iterations here.
    cold = make_program(max_iterations=1000).solve(next_state, next_blocks)
    assert warm.status == cold.status == SolverStatus.CONVERGED
    np.testing.assert_allclose(warm.value, cold.value, rtol=SOLVER_AGREEMENT)
    assert 2 * warm.iterations < cold.iterations


def test_bad_input_is_rejected():
    with pytest.raises(ValueError, match="mpc.min_distance_km must be < mpc.max_terminal_distance_km"):
        make_program(min_distance_km=2.0)
    with pytest.raises(ValueError, match="mpc.max_thrust_N must be > 0"):
        make_program(max_thrust_N=0.0)
    with pytest.raises(ValueError, match="mpc.horizon_steps must be an integer >= 1"):
        make_program(horizon_steps=0)
    with pytest.raises(ValueError, match="mpc.solver must be one of"):
        make_program(solver="fmincon")
    with pytest.raises(ValueError, match="state must be finite"):
        make_program().solve(np.full(6, np.nan), IDENTITY_BLOCKS)


def test_missing_snopt_falls_back_to_ipopt_and_says_so_once(monkeypatch, caplog):
    class Unavailable:
        def available(self):
            return False

        def enabled(self):
            return True

    monkeypatch.setattr(snopt_module, "BACKEND", dataclasses.replace(snopt_module.BACKEND, make=Unavailable))
    monkeypatch.setattr(solvers, "_warned_missing", set())
    with caplog.at_level("WARNING", logger="drake_inspect"):
        first = make_program("snopt")
        second = make_program("snopt")
    assert first.solver_name == second.solver_name == "ipopt"
    assert sum("SNOPT is not available" in record.message for record in caplog.records) == 1
    assert first.solve(table1_state(), IDENTITY_BLOCKS).status == SolverStatus.CONVERGED


def test_a_solve_stopped_short_reports_the_cost_of_its_plan():
    # Three iterations of a cold first horizon that needs ~170: the program's covariance rows
    # do not hold yet, so its objective is not the cost of the returned plan; value and traces
    # must be that plan's own (eq. 22 by Kalman propagation).
    dut = make_program(max_iterations=3)
    solution = dut.solve(table1_state(), IDENTITY_BLOCKS)
    assert solution.status == SolverStatus.ITERATION_LIMIT
    np.testing.assert_allclose(solution.value, dut.check.cost(IDENTITY_BLOCKS, solution.plan), rtol=1e-12)
    np.testing.assert_allclose(
        solution.covariance_trace_km2, dut.check.covariance_trace(IDENTITY_BLOCKS, solution.plan), rtol=1e-12
    )


def test_a_converged_claim_is_checked_against_every_constraint():
    # Inside the keep-out sphere at k = 0 no plan is feasible, whatever the solver says.
    dut = make_program()
    state = np.array([0.0, 0.04, 0.0, 0.0, 0.0, 0.0])
    solution = dut.solve(state, IDENTITY_BLOCKS)
    # The state's own keep-out (k = 0) is a group apart: no plan changes it.
    assert solution.violations["initial_distance"] == pytest.approx(0.01)
    assert solution.status != SolverStatus.CONVERGED
    assert solution.holds == dut.check.holds(solution.violations) and not solution.holds["initial_distance"]
    assert dut.check.status(SolverStatus.CONVERGED, solution.holds) == SolverStatus.INFEASIBLE
    assert dut.check.status(SolverStatus.ITERATION_LIMIT, solution.holds) == SolverStatus.ITERATION_LIMIT
    feasible = dut.solve(table1_state(), IDENTITY_BLOCKS)
    assert all(feasible.holds.values())
    assert dut.check.status(SolverStatus.CONVERGED, feasible.holds) == SolverStatus.CONVERGED


def test_long_horizons_on_the_keep_out_sphere_converge_with_the_dense_hessian():
    # Ride the paper's N = 8 loop to the sphere, then solve N = 24 from there.  SNOPT's
    # limited-memory default reaches Table 1's 200 iterations here; the dense Hessian does not.
    loop = make_program()
    reference = ReferenceLoop.from_scenario(Scenario()).run(
        table1_state(), IDENTITY_BLOCKS, 41, warm_started(loop), 60.0
    )
    state, blocks = reference[-1].state, reference[-1].covariance_blocks
    assert np.linalg.norm(state[:3]) < 1.1 * loop.params.min_distance_km
    dut = make_program(horizon_steps=24)
    dense = snopt_options(MpcParams(), "unused.out", ProgramHints(dut.prog.num_vars()))
    assert "Hessian full memory" in dense.options["SNOPT"]
    long_horizon = dut.solve(state, blocks)
    assert long_horizon.status == SolverStatus.CONVERGED and long_horizon.iterations < 200
    options = snopt_options(MpcParams(), "unused.out", ProgramHints(FULL_MEMORY_MAX_VARIABLES + 1))
    assert "Hessian full memory" not in options.options["SNOPT"]


def test_the_hessian_frequency_reaches_snopt_only_where_set():
    # 0 (the default; safe.yaml alone sets 10) leaves SNOPT's own: never reset.
    assert "Hessian frequency" not in snopt_options(MpcParams(), "unused.out", ProgramHints(79)).options["SNOPT"]
    options = snopt_options(MpcParams(snopt_hessian_frequency=10), "unused.out", ProgramHints(79))
    assert options.options["SNOPT"]["Hessian frequency"] == 10
    # And it reaches the solve: reset after every update, SNOPT takes another path from the paper's first
    # guess (61 major iterations against 171 when measured), to the same converged status.
    plain = make_program().solve(table1_state(), IDENTITY_BLOCKS)
    reset = make_program(snopt_hessian_frequency=1).solve(table1_state(), IDENTITY_BLOCKS)
    assert plain.status == reset.status == SolverStatus.CONVERGED and reset.iterations != plain.iterations


def test_between_sample_rows_match_the_dense_zoh_positions():
    dut = make_program(keep_out_between_samples=4)
    solution = dut.solve(table1_state(), IDENTITY_BLOCKS)
    assert solution.status == SolverStatus.CONVERGED and solution.holds["between_samples_distance"]
    plan, N = solution.plan, dut.horizon_steps
    rows = dut.check.between_sample_positions(plan)
    assert rows.shape == (N, 4, 3)
    # The closed loop's dense trajectory (1 s ZOH sub-steps at dt = 60 s) under the plan's thrust:
    # sub-sample j of interval k, at t_k + 12 j s, is its sample 60 k + 12 j.
    scenario = Scenario()
    times = 60.0 * np.arange(N)
    _, dense = dense_trajectory(scenario.plant, 60.0, times, plan.states[:-1], plan.thrust_N, 60.0 * N)
    for j in range(1, 5):
        np.testing.assert_allclose(rows[:, j - 1], dense[60 * np.arange(N) + 12 * j], atol=1e-9)
    # The check's group is the distance of the closest of those positions below r_min.
    closest = np.linalg.norm(rows, axis=-1).min()
    assert solution.violations["between_samples_distance"] == max(0.0, 0.05 - closest)
    assert closest >= 0.05 * (1 - 1e-5)


def test_passive_safety_rows_match_a_zero_thrust_propagation():
    dut = make_program(keep_out_between_samples=1, passive_safety_horizon_s=300.0)
    plan = dut.guesses.from_thrust(table1_state(), np.full((dut.horizon_steps, 3), 0.3))
    drift = dut.check.passive_positions(plan)
    # Every dt/(K+1) = 30 s up to 300 s: 10 samples per planned state alpha_1..alpha_N.
    assert drift.shape == (dut.horizon_steps, 10, 3)
    n = HcwPlantParams().mean_motion_rad_s
    for j in range(1, 11):
        expected = plan.states[1:] @ clohessy_wiltshire_stm(n, 30.0 * j).T
        np.testing.assert_allclose(drift[:, j - 1], expected[:, :3], atol=1e-9)
    violations = dut.check.violations(table1_state(), IDENTITY_BLOCKS, plan)
    closest = np.linalg.norm(drift, axis=-1).min()
    assert violations["passive_safety_distance"] == max(0.0, 0.05 - closest)


def test_passive_safety_solution_keeps_its_drift_outside_r_min():
    # Table 1's first horizon: the plan without passive safety ends on drifts that cross the sphere.
    state = table1_state()
    plain = make_program(keep_out_between_samples=1)
    passive = make_program(keep_out_between_samples=1, passive_safety_horizon_s=300.0)
    plain_plan = plain.solve(state, IDENTITY_BLOCKS).plan
    assert passive.check.violations(state, IDENTITY_BLOCKS, plain_plan)["passive_safety_distance"] > 1e-3
    safe = passive.solve(state, IDENTITY_BLOCKS)
    assert all(safe.holds.values()), safe.violations


@pytest.mark.parametrize(
    "field, value, message",
    [
        ("keep_out_between_samples", -1, "mpc.keep_out_between_samples must be an integer >= 0"),
        ("keep_out_between_samples", 1.5, "mpc.keep_out_between_samples must be an integer >= 0"),
        ("passive_safety_horizon_s", -1.0, "mpc.passive_safety_horizon_s must be >= 0"),
        ("passive_safety_horizon_s", float("nan"), "mpc.passive_safety_horizon_s must be finite"),
        ("keep_out_margin_km", -1e-3, "mpc.keep_out_margin_km must be >= 0"),
        ("keep_out_margin_km", 1.5, r"mpc.min_distance_km \+ mpc.keep_out_margin_km must be < mpc.max_terminal"),
        ("visibility_update", "optimistic", r"mpc.visibility_update must be one of \['weighted', 'expected'\]"),
    ],
)
def test_safety_fields_are_validated(field, value, message):
    with pytest.raises(ValueError, match=message):
        MpcParams(**{field: value}).validate()


def test_the_keep_out_margin_grows_every_keep_out_row_and_check_of_the_program():
    margin = 0.01
    dut = make_program(keep_out_margin_km=margin, keep_out_between_samples=2)
    assert dut.params.min_distance_km == pytest.approx(0.05 + margin)
    # A measured state 55 m out is inside r_min + margin, where the plan's states may not go, but outside
    # r_min: safe, and no plan can move it, so its own row (k = 0) is judged against r_min.  One 45 m out
    # is inside r_min with or without a margin.
    inside_margin = np.array([0.055, 0.0, 0.0, 0.0, 0.0, 0.0])
    inside_r_min = np.array([0.045, 0.0, 0.0, 0.0, 0.0, 0.0])
    for program in (dut, make_program()):
        for state, expected_km in ((inside_margin, 0.0), (inside_r_min, 0.005)):
            plan = program.guesses.zero_thrust(state)
            np.testing.assert_allclose(
                program.check.violations(state, IDENTITY_BLOCKS, plan)["initial_distance"], expected_km, atol=1e-15
            )
    # The zero-thrust plan from 55 m drifts inward: its next sample breaks r_min + margin, and the check says so.
    plan = dut.guesses.zero_thrust(np.array([0.055, 0.0, 0.0, 0.0, -1e-4, 0.0]))
    assert dut.check.violations(plan.states[0], IDENTITY_BLOCKS, plan)["min_distance"] > 0
    # The solved plan keeps r_min + margin at the samples and at the sub-samples.
    solution = dut.solve(table1_state(), IDENTITY_BLOCKS)
    assert solution.status == SolverStatus.CONVERGED
    _, positions = dense_trajectory(
        HcwPlantParams(),
        60.0,
        60.0 * np.arange(dut.horizon_steps),
        solution.plan.states[:-1],
        solution.plan.thrust_N,
        480.0,
        3,
    )
    assert np.linalg.norm(solution.plan.states[1:, :3], axis=1).min() >= 0.05 + margin - 1e-6
    assert np.linalg.norm(positions, axis=1).min() >= 0.05 + margin - 1e-6
    # Without a margin the planning problem is the scenario's own object, untouched.
    params = MpcParams()
    assert params.planning() is params


def test_a_passive_horizon_with_too_many_samples_is_refused():
    with pytest.raises(ValueError, match=r"mpc.passive_safety_horizon_s = 86400 s needs 1440 drift samples"):
        make_program(passive_safety_horizon_s=86400.0)
    # Off, the check has no safety groups at all (it does not report rows it does not check).
    assert "between_samples_distance" not in make_program().check.violations(
        table1_state(), IDENTITY_BLOCKS, make_program().guesses.zero_thrust(table1_state())
    )


def _corner_view_program(seek: bool, **sensor) -> InspectionMpcProgram:
    model = table1_model(SensorParams(self_occlusion=True, **sensor))
    params = MpcParams(terminal_covariance_bound="soft", keep_out_between_samples=4, seek_hidden_points=seek)
    return InspectionMpcProgram(HcwPlantParams(), model, 1e-10, params, 60.0)


def _corner_view_inputs(program: InspectionMpcProgram):
    # Holding 55 m out along the body diagonal of the (+,+,+) corner: its three faces at 54.7 deg, so
    # seven corners in view and the (-,-,-) one, whose faces all look away, out of sight (gamma ~ 1e-9);
    # it alone is uncertain.  The guess holds the position, as a converged warm start does.
    plant = HcwPlantParams()
    n = plant.mean_motion_rad_s
    state = np.concatenate([0.055 * np.ones(3) / np.sqrt(3), np.zeros(3)])
    x, _, z = state[:3]
    hold = -plant.agent_mass_kg * 1e3 * np.array([3 * n**2 * x, 0.0, -(n**2) * z])  # N, against HCW
    guess = program.guesses.from_thrust(state, np.tile(hold, (program.horizon_steps, 1)))
    blocks = np.tile(1e-9 * np.eye(3), (8, 1, 1))
    blocks[0] = 1e-4 * np.eye(3)  # cube_corner_points: corner 0 is (-, -, -)
    return state, blocks, guess


def test_seeking_a_hidden_point_finds_the_plan_the_local_solve_cannot():
    local = _corner_view_program(seek=False)
    state, blocks, guess = _corner_view_inputs(local)
    stuck = local.solve(state, blocks, guess)
    assert stuck.status == SolverStatus.CONVERGED and stuck.plan_passes
    # No gradient leads to corner 0: the local optimum stays where it is, corner 0 never in sight.
    weights = [
        local.model.visibility_weight(r, 60.0 * k, local.params.smoothing)[0]
        for k, r in enumerate(stuck.plan.states[1:, :3], 1)
    ]
    assert max(weights) < 1e-6
    dut = _corner_view_program(seek=True)
    assert dut.guesses.seek(state, blocks, stuck.plan) is not None
    sought = dut.solve(state, blocks, guess)
    assert sought.plan_passes
    assert sought.value < 0.01 * stuck.value
    assert sought.covariance_trace_km2[-1] < 0.01 * stuck.covariance_trace_km2[-1]
    np.testing.assert_allclose(sought.value, dut.check.cost(blocks, sought.plan), rtol=1e-5)
    # The step reports the plan it returns (the second solve's status and value) and both solves' iterations.
    second = local.solve(state, blocks, dut.guesses.seek(state, blocks, stuck.plan))
    assert (sought.status, sought.value) == (second.status, second.value)
    assert sought.iterations == stuck.iterations + second.iterations


def test_no_second_solve_where_the_hidden_point_cannot_be_seen_from_its_side_either():
    # The sun along (+,+,+) lights only the (+) faces: corner 0's faces are dark from anywhere.
    sun = dict(illumination=True, sun_initial_angle_deg=-45.0, sun_elevation_deg=35.26)
    dut = _corner_view_program(seek=True, **sun)
    state, blocks, guess = _corner_view_inputs(dut)
    solution = dut.solve(state, blocks, guess)
    assert dut.guesses.seek(state, blocks, solution.plan) is None
    alone = _corner_view_program(seek=False, **sun)
    again = alone.solve(state, blocks, guess)
    assert (solution.value, solution.iterations) == (again.value, again.iterations)


def test_no_second_solve_from_a_plan_that_is_not_finite():
    dut = _corner_view_program(seek=True)
    state, blocks, guess = _corner_view_inputs(dut)
    broken = dataclasses.replace(guess, states=np.full_like(guess.states, np.nan))
    assert dut.guesses.seek(state, blocks, broken) is None
