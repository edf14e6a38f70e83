"""benchmarks/replay_solves.py: a closed loop's solves again, from what the controller had at each step."""

import dataclasses
import json

import numpy as np
import pytest
import replay_solves

from drake_inspect.mpc.program import InspectionMpcProgram
from drake_inspect.mpc.solution import SolverStatus
from drake_inspect.scenario import Scenario
from drake_inspect.sim.closed_loop import run_closed_loop
from drake_inspect.studies.benchmark.replay import replay_solves as dut_replay

STEPS = 6


@pytest.fixture(scope="module")
def loop():
    scenario = Scenario().with_overrides(None, STEPS * Scenario().time_step_s)
    return scenario, run_closed_loop(scenario)


def test_the_same_program_replays_the_loops_iteration_counts(loop):
    # Every step after t_0 followed its solved plan, so the controller's warm start was the shifted plan the
    # replay starts from: the same program takes the same iterations to the same status, step by step.
    scenario, run = loop
    dut = dut_replay(run, InspectionMpcProgram.from_scenario(scenario))
    assert dut.steps == list(range(1, STEPS))
    assert dut.iterations == run.iterations[1:].tolist() and min(dut.iterations) >= 1
    assert dut.converged == [status == SolverStatus.CONVERGED for status in run.solver_status[1:]]
    assert dut.summary()["same_iterations_as_recorded"] == STEPS - 1


def test_a_solver_option_reaches_the_replayed_solves(loop):
    scenario, run = loop
    program = InspectionMpcProgram.from_scenario(scenario)
    program.set_solver_option("Major iterations limit", 1)
    dut = dut_replay(run, program, [2, 4])
    assert dut.steps == [2, 4] and max(dut.iterations) <= 1
    # The loop needed more than one major iteration there; capped at one, those solves stop unconverged.
    assert all(n > 1 for n in dut.recorded_iterations) and not any(dut.converged)


def test_bad_steps_and_horizons_are_refused(loop):
    scenario, run = loop
    program = InspectionMpcProgram.from_scenario(scenario)
    for steps in ([0], [STEPS], []):
        with pytest.raises(ValueError, match="steps must be a non-empty list within 1 .. 5"):
            dut_replay(run, program, steps)
    longer = dataclasses.replace(scenario, mpc=dataclasses.replace(scenario.mpc, horizon_steps=10))
    with pytest.raises(ValueError, match=r"horizon \(10\) must be the run's \(8\)"):
        dut_replay(run, InspectionMpcProgram.from_scenario(longer))


def test_cli_writes_the_replay_and_rejects_a_malformed_option(tmp_path, capsys):
    scenario = tmp_path / "short.yaml"
    scenario.write_text(f"duration_orbits: {4 * Scenario().time_step_s / Scenario().plant.orbital_period_s!r}\n")
    assert replay_solves.main(["--scenario", str(scenario), "--steps", "1,3", "--output-dir", str(tmp_path)]) == 0
    record = json.loads((tmp_path / "replay.json").read_text())
    assert record["per_step"]["steps"] == [1, 3]
    assert record["per_step"]["iterations"] == record["per_step"]["recorded_iterations"]
    assert "2 of 2 with the loop's iteration count" in capsys.readouterr().out
    assert replay_solves.main(["--scenario", str(scenario), "--option", "Verify level"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "an option is NAME=VALUE" in err[0]
    assert replay_solves.solver_option("Major print level=1") == ("Major print level", 1)
    assert replay_solves.solver_option("Linesearch tolerance=0.5") == ("Linesearch tolerance", 0.5)
    assert np.isclose(replay_solves.solver_option("x=1e-3")[1], 1e-3)
