"""The sims' shared command-line handling (drake_inspect/cli.py): one-line errors, exit codes, output dirs."""

import os
import shutil
import signal
import tempfile
import time
from pathlib import Path

import feasibility_mesh as mesh_sim
import inspection_diagram as diagram_sim
import monte_carlo as monte_carlo_sim
import pytest

from drake_inspect.cli.runner import OneLineErrorParser, Terminated, require_output_dir, run_main
from drake_inspect.formatting import percent
from drake_inspect.studies.workers import WorkerDiedError


def _parser() -> OneLineErrorParser:
    parser = OneLineErrorParser()
    parser.add_argument("--output-dir", type=Path)
    return parser


def test_run_main_exit_codes_and_one_line_errors(tmp_path, capsys):
    def fail(args) -> int:
        raise ValueError("first line\n  second line")

    def signal_self(signum: int):
        def run(args) -> int:
            os.kill(os.getpid(), signum)
            time.sleep(5)
            return 0

        return run

    def worker_died(args) -> int:
        raise WorkerDiedError("toy sweep: worker process 7 died abruptly while running task 3; rerun with --resume")

    before = signal.getsignal(signal.SIGTERM)
    assert run_main(_parser(), [], fail) == 2
    assert capsys.readouterr().err == "error: first line second line\n"
    assert run_main(_parser(), [], worker_died) == 4
    assert capsys.readouterr().err == (
        "error: toy sweep: worker process 7 died abruptly while running task 3; rerun with --resume\n"
    )
    for signum, code in ((signal.SIGTERM, 143), (signal.SIGINT, 130)):
        assert run_main(_parser(), [], signal_self(signum), lambda args: "stopped; rows kept") == code
        assert capsys.readouterr().err == "stopped; rows kept\n"
    assert signal.getsignal(signal.SIGTERM) == before
    assert Terminated(signal.SIGTERM).signum == signal.SIGTERM


def test_unusable_output_dirs_fail_before_the_run(tmp_path, capsys):
    in_the_way = tmp_path / "file"
    in_the_way.write_text("")
    # pytest's tmp_path is private to its owner; the read-only directory must be reachable by everyone.
    shared = Path(tempfile.mkdtemp())
    shared.chmod(0o755)
    locked = shared / "read_only"
    locked.mkdir(mode=0o555)
    ran = []
    for directory, message in (
        (in_the_way, "is not a directory (a file is in the way)"),
        (in_the_way / "sub", "cannot be created or written: Not a directory"),
        (locked, "cannot be created or written: Permission denied"),
        (locked / "sub", "cannot be created or written: Permission denied"),
    ):
        # root ignores file modes: check as an unprivileged user.
        as_user = os.geteuid() == 0 and directory.is_relative_to(locked)
        if as_user:
            os.seteuid(65534)
        try:
            code = run_main(_parser(), ["--output-dir", str(directory)], ran.append)
        finally:
            if as_user:
                os.seteuid(0)
        assert code == 2 and not ran
        error = capsys.readouterr().err
        assert error.count("\n") == 1 and message in error and str(directory) in error, error
    shutil.rmtree(shared)
    # A usable directory that does not exist yet is not created by the check.
    assert require_output_dir(tmp_path / "new" / "dir") == tmp_path / "new" / "dir"
    assert not (tmp_path / "new").exists()


@pytest.mark.parametrize("sim", [diagram_sim, mesh_sim], ids=["inspection_diagram", "feasibility_mesh"])
@pytest.mark.parametrize("case", ["broken YAML", "file as output dir", "output dir under a file"])
def test_sims_fail_at_once_with_one_line(sim, case, tmp_path, capsys, monkeypatch):
    monkeypatch.setattr(sim, "simulate", lambda *args, **kwargs: pytest.fail("the run started"))
    scenario = tmp_path / "scenario.yaml"
    scenario.write_text("mpc:\n  horizon_steps: 8\n  max_thrust_N: [1.0\n" if case == "broken YAML" else "{}\n")
    in_the_way = tmp_path / "file"
    in_the_way.write_text("")
    output = {"broken YAML": tmp_path / "out", "file as output dir": in_the_way}.get(case, in_the_way / "out")
    assert sim.main(["--scenario", str(scenario), "--output-dir", str(output)]) == 2
    error = capsys.readouterr().err
    assert error.count("\n") == 1 and error.startswith("error: ") and "Traceback" not in error
    expected = {
        "broken YAML": f"{scenario}: not valid YAML at line 4, column 1: expected ',' or ']'",
        "file as output dir": "is not a directory (a file is in the way)",
        "output dir under a file": "cannot be created or written: Not a directory",
    }[case]
    assert expected in error, error


_BAD_INPUTS = {
    "emission 120 deg": (
        "sensor:\n  max_emission_angle_deg: 120\n",
        [],
        "sensor.max_emission_angle_deg must be in (0, 90)",
    ),
    "cube in the keep-out sphere": (
        "sensor:\n  cube_side_length_km: 0.2\n",
        [],
        "mpc.min_distance_km must be > 2 x the target's circumradius",
    ),
    "broken YAML": ("mpc:\n  horizon_steps: [8\n", [], "not valid YAML"),
    "no workers": ("", ["--workers", "0"], "workers must be an integer >= 1"),
    "negative duration": ("", ["--duration", "-5"], "duration must be > 0"),
}
# The one-run sim takes no --workers; the mesh solves first horizons only, with no --duration.
_CASES = [
    pytest.param(sim, case, id=f"{sim.__name__}-{case}")
    for sim in (diagram_sim, mesh_sim, monte_carlo_sim)
    for case in _BAD_INPUTS
    if not (sim is diagram_sim and case == "no workers") and not (sim is mesh_sim and case == "negative duration")
]


@pytest.mark.parametrize("sim, case", _CASES)
def test_bad_input_creates_nothing_on_disk(sim, case, tmp_path, capsys):
    scenario_text, flags, message = _BAD_INPUTS[case]
    scenario = tmp_path / "scenario.yaml"
    scenario.write_text(scenario_text)
    output = tmp_path / "not" / "yet"
    assert sim.main(["--scenario", str(scenario), *flags, "--output-dir", str(output)]) == 2
    error = capsys.readouterr().err
    assert error.count("\n") == 1 and message in error, error
    assert not (tmp_path / "not").exists()


def test_shares_print_as_percentages_or_na():
    assert [percent(share) for share in (0.97849, 1.0, 0.0, None)] == ["97.8%", "100.0%", "0.0%", "n/a"]
