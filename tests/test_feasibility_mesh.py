"""The initial-condition feasibility mesh (drake_inspect/studies/feasibility_mesh.py, sims/feasibility_mesh.py)."""

import csv
import dataclasses
import math

import feasibility_mesh as mesh_sim
import numpy as np
import pytest

import drake_inspect.studies.workers as workers_module
from drake_inspect.mpc.program import InspectionMpcProgram
from drake_inspect.mpc.solution import SolverStatus
from drake_inspect.scenario import Scenario
from drake_inspect.sensing.model import MeasurementModel
from drake_inspect.studies.feasibility_mesh import (
    CONSTRAINTS,
    MESH_COLUMNS,
    InitialConditionEvaluator,
    MeshRow,
    make_grid,
    read_mesh_csv,
    run_mesh,
)
from drake_inspect.viz.mesh_figures import STATUS_COLORS

# A 3 x 3 corner of the paper's mesh: near and far b, nearest (90 deg) and farthest (0, 180 deg) phases.
SMALL_B_KM = tuple(np.linspace(0.05, 10.0, 3))
SMALL_PHI_DEG = (0.0, 90.0, 180.0)
TABLE1_INITIAL_STATE = [0, 1, 0, 5.657e-4, 0, 1.1314e-4]  # km, km/s


def small_grid():
    return make_grid((SMALL_B_KM[0], SMALL_B_KM[-1]), 3, (SMALL_PHI_DEG[0], SMALL_PHI_DEG[-1]), 3)


def comparable(rows):
    """Every column but the solve time, which is a measurement."""
    return [dataclasses.replace(row, solve_time_s=0.0) for row in rows]


@pytest.fixture(scope="module")
def dut():
    return InitialConditionEvaluator(Scenario())


@pytest.fixture(scope="module")
def small_mesh(tmp_path_factory):
    path = tmp_path_factory.mktemp("mesh") / "mesh.csv"
    rows = run_mesh(Scenario(), small_grid(), path, workers=1)
    return {(row.b_km, row.phi_deg): row for row in rows}, path


def test_grid_includes_both_ends_and_default_is_fine_enough():
    grid = make_grid()
    assert (grid.b_km[0], grid.b_km[-1], grid.phi_deg[0], grid.phi_deg[-1]) == (0.05, 10.0, 0.0, 360.0)
    assert len(grid.b_km) >= 40 and len(grid.phi_deg) >= 37
    assert small_grid().b_km == SMALL_B_KM and small_grid().phi_deg == SMALL_PHI_DEG
    assert grid.points() == sorted(grid.points())
    with pytest.raises(ValueError, match="b_range"):
        make_grid((0.0, 10.0), 3)
    with pytest.raises(ValueError, match="phi_range"):
        make_grid(phi_range_deg=(360.0, 0.0))
    with pytest.raises(ValueError, match="b_points"):
        make_grid(b_points=0)


def test_initial_conditions_are_the_nmc_and_table1(dut):
    np.testing.assert_allclose(dut.initial_state(0.5, 0.0), TABLE1_INITIAL_STATE, rtol=1e-4, atol=1e-12)
    n = Scenario().plant.mean_motion_rad_s
    for b, phi_deg in [(0.05, 90.0), (2.0, 33.0), (10.0, 180.0), (7.0, 270.0)]:
        phi = math.radians(phi_deg)
        x = dut.initial_state(b, phi_deg)
        expected = [b * math.sin(phi), 2 * b * math.cos(phi), 0.2 * b * math.sin(phi)]
        expected += [b * n * math.cos(phi), -2 * b * n * math.sin(phi), 0.2 * b * n * math.cos(phi)]
        np.testing.assert_allclose(x, expected, rtol=1e-12, atol=1e-15)
    # Nearest at 90 deg (b in-plane), farthest at 0 and 180 deg (2b).
    distances = [np.linalg.norm(dut.initial_state(2.0, phi)[:3]) for phi in (0.0, 90.0, 180.0, 270.0)]
    np.testing.assert_allclose(distances, [4.0, 2.0 * math.sqrt(1.04), 4.0, 2.0 * math.sqrt(1.04)])


def test_status_codes_and_colours_follow_fmincon(small_mesh):
    assert [int(s) for s in SolverStatus] == [1, 0, -2, -3, -4]
    assert {code: colour for code, (colour, _) in STATUS_COLORS.items() if code in (1, 0, -2)} == {
        1: "white", 0: "gray", -2: "black"}  # fmt: skip
    others = {STATUS_COLORS[code][0] for code in (-3, -4)}
    assert len(others) == 2 and not others & {"white", "gray", "black"}
    rows, _ = small_mesh
    assert {row.solver_status for row in rows.values()} <= {int(s) for s in SolverStatus}


def test_csv_has_exactly_the_issue_columns_sorted(small_mesh):
    rows, path = small_mesh
    with open(path, newline="") as stream:
        records = list(csv.reader(stream))
    assert tuple(records[0]) == MESH_COLUMNS
    assert [(float(r[0]), float(r[1])) for r in records[1:]] == small_grid().points()
    assert {r[6] for r in records[1:]} | {r[9] for r in records[1:]} <= {"0", "1"}
    assert sorted(read_mesh_csv(path), key=lambda r: r.key) == sorted(rows.values(), key=lambda r: r.key)


def test_small_mesh_shows_the_papers_findings(small_mesh):
    rows, _ = small_mesh
    u_max = Scenario().mpc.max_thrust_N
    for phi in SMALL_PHI_DEG:
        near = rows[(0.05, phi)]
        assert near.solver_status == SolverStatus.CONVERGED
        assert all(getattr(near, f"{name}_ok") for name in CONSTRAINTS)
        assert near.min_thrust_needed_N <= u_max
    for phi in (0.0, 180.0):
        far = rows[(10.0, phi)]
        assert far.solver_status != SolverStatus.CONVERGED
        assert not (far.terminal_distance_ok and far.terminal_covariance_ok)
        assert far.min_thrust_needed_N > u_max
    # J* falls with the initial distance: along b at each phase, and from the far phase to the near one.
    for phi in SMALL_PHI_DEG:
        values = [rows[(b, phi)].value for b in SMALL_B_KM]
        assert values == sorted(values) and values[0] < values[-1]
    for b in SMALL_B_KM[1:]:
        assert rows[(b, 90.0)].value < min(rows[(b, 0.0)].value, rows[(b, 180.0)].value)
        assert rows[(b, 90.0)].initial_distance_km < rows[(b, 0.0)].initial_distance_km


def test_min_thrust_agrees_with_the_solvers_certain_verdicts(small_mesh):
    rows, _ = small_mesh
    u_max = Scenario().mpc.max_thrust_N
    checked = 0
    for row in rows.values():
        holds = all(getattr(row, f"{name}_ok") for name in CONSTRAINTS)
        if row.solver_status == SolverStatus.CONVERGED and holds:
            assert row.min_thrust_needed_N <= u_max * (1 + 1e-6)
            checked += 1
        elif row.solver_status == SolverStatus.INFEASIBLE and row.thrust_ok and not holds:
            assert row.min_thrust_needed_N > u_max
            checked += 1
    assert checked == len(rows)


def test_min_thrust_is_the_smallest_workable_bound(dut):
    # Near the 1 N boundary (u* about 0.9 N at b = 2 km, phi = 90 deg): the paper's problem is
    # feasible a little above u* and not a little below it.
    state = dut.initial_state(2.0, 90.0)
    u_star = dut.min_thrust_needed(state)
    assert 0.5 < u_star < 1.0
    # Symmetry r -> -r: phi and phi + 180 deg need the same bound.
    assert dut.min_thrust_needed(dut.initial_state(2.0, 270.0)) == pytest.approx(u_star, rel=1e-5)
    scenario = Scenario()
    for factor, feasible in ((1.1, True), (0.9, False)):
        params = dataclasses.replace(scenario.mpc, max_thrust_N=factor * u_star)
        program = InspectionMpcProgram(
            scenario.plant,
            MeasurementModel.from_scenario(scenario),
            scenario.estimator.process_noise_km2,
            params,
            scenario.time_step_s,
        )
        solution = program.solve(state, dut.covariance_blocks)
        violations = program.check.violations(state, dut.covariance_blocks, solution.plan)
        met = solution.status == SolverStatus.CONVERGED and all(violations[c] < 1e-9 for c in CONSTRAINTS)
        assert met == feasible, (factor, solution.status, violations)


def test_results_do_not_depend_on_the_number_of_workers(small_mesh, tmp_path):
    rows, _ = small_mesh
    parallel = run_mesh(Scenario(), small_grid(), tmp_path / "mesh.csv", workers=2)
    assert comparable(parallel) == comparable(sorted(rows.values(), key=lambda r: r.key))


def test_dask_cluster_gives_the_same_rows(small_mesh, tmp_path):
    import distributed

    rows, _ = small_mesh
    with distributed.LocalCluster(n_workers=2, processes=True, threads_per_worker=1, dashboard_address=None) as cluster:
        on_dask = run_mesh(Scenario(), small_grid(), tmp_path / "mesh.csv", dask_scheduler=cluster.scheduler_address)
    assert comparable(on_dask) == comparable(sorted(rows.values(), key=lambda r: r.key))


def test_resume_skips_completed_rows_after_an_interruption(small_mesh, tmp_path):
    rows, _ = small_mesh
    path = tmp_path / "mesh.csv"
    seen = []

    def interrupt_after_four(row: MeshRow) -> None:
        seen.append(row.key)
        if len(seen) == 4:
            raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        run_mesh(Scenario(), small_grid(), path, workers=1, on_row=interrupt_after_four)
    assert [row.key for row in read_mesh_csv(path)] == seen
    with open(path, "a") as stream:
        stream.write("10.0,90.0,10.19")  # a row cut short by the kill

    resumed = []
    final = run_mesh(Scenario(), small_grid(), path, workers=1, resume=True, on_row=lambda r: resumed.append(r.key))
    assert sorted(resumed) == sorted(set(small_grid().points()) - set(seen))
    assert comparable(final) == comparable(sorted(rows.values(), key=lambda r: r.key))
    assert comparable(read_mesh_csv(path)) == comparable(final)

    other = dataclasses.replace(Scenario(), mpc=dataclasses.replace(Scenario().mpc, max_thrust_N=2.0))
    with pytest.raises(ValueError, match="other settings"):
        run_mesh(other, small_grid(), path, workers=1, resume=True)


def test_cli_writes_csv_figures_and_summary(tmp_path, capsys, monkeypatch):
    out = tmp_path / "out"
    args = ["--b-range", "0.05", "3", "--b-points", "2", "--phi-range", "0", "90", "--phi-points", "2"]
    assert mesh_sim.main(args + ["--workers", "1", "--output-dir", str(out)]) == 0
    printed = capsys.readouterr().out
    assert "solver status counts" in printed and "solve time" in printed and "feasible" in printed
    assert len(read_mesh_csv(out / "mesh.csv")) == 4
    for name in ("value_function", "solver_status", "constraint_feasibility", "min_thrust_needed"):
        assert (out / f"{name}.png").stat().st_size > 10_000
    # Resuming on a grid without b = 3 km would drop finished rows: refused, the CSV kept.
    before = (out / "mesh.csv").read_bytes()
    other = ["--b-range", "0.05", "2", "--b-points", "2", "--phi-range", "0", "90", "--phi-points", "2", "--resume"]
    assert mesh_sim.main(other + ["--workers", "1", "--output-dir", str(out)]) == 2
    error = capsys.readouterr().err
    assert error.count("\n") == 1 and "2 finished rows outside this run's tasks" in error
    assert "(first: b_km = 3.0, phi_deg = 0.0)" in error
    assert (out / "mesh.csv").read_bytes() == before
    # A fresh run whose scheduler cannot be reached leaves the last results as they were.
    monkeypatch.setattr(workers_module, "DASK_CONNECT_TIMEOUT_S", 0.5)
    assert mesh_sim.main(other[:-1] + ["--dask-scheduler", "tcp://127.0.0.1:1", "--output-dir", str(out)]) == 2
    error = capsys.readouterr().err
    assert error.count("\n") == 1 and "cannot reach the Dask scheduler" in error
    assert (out / "mesh.csv").read_bytes() == before


@pytest.mark.parametrize(
    "args, message",
    [
        (["--b-points", "0"], "b_points"),
        (["--b-range", "0", "10"], "b_range"),
        (["--phi-range", "90"], "--phi-range"),
        (["--workers", "0"], "workers"),
        (["--solver", "fmincon"], "--solver"),
        (["--scenario", "no/such/file.yaml"], "does not exist"),
    ],
)
def test_cli_input_errors_are_one_line_exit_2(args, message, tmp_path, capsys):
    assert mesh_sim.main(args + ["--output-dir", str(tmp_path)]) == 2
    error = capsys.readouterr().err
    assert error.count("\n") == 1 and message in error and "Traceback" not in error


def test_range_independent_sensor_still_gives_u_star():
    # zeta = 0: the covariance bound holds at any radius, so only the distances need thrust.
    scenario = Scenario()
    scenario.sensor.variance_distance_scale = 0.0
    evaluator = InitialConditionEvaluator(scenario)
    near, far = evaluator.evaluate(0.5, 0.0), evaluator.evaluate(5.0, 0.0)
    assert near.terminal_covariance_ok and far.terminal_covariance_ok and not far.terminal_distance_ok
    assert near.min_thrust_needed_N < 1e-6 < scenario.mpc.max_thrust_N < far.min_thrust_needed_N < math.inf
