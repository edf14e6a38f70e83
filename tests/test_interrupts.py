"""Ctrl-C and SIGTERM held back inside Drake's solver callbacks (drake_inspect/interrupts.py), and outputs staged
until a run completes (drake_inspect/files.py staged_outputs)."""

import json
import os
import signal
import subprocess
import sys
from pathlib import Path

import pytest

from drake_inspect.files import STAGING_PREFIX, staged_outputs
from drake_inspect.interrupts import Terminated, deferred_interrupts, raise_pending_interrupt

ROOT = Path(__file__).resolve().parents[1]
CAMERA = ROOT / "sims" / "scenarios" / "camera.yaml"


def test_a_signal_inside_the_block_waits_for_the_safe_point():
    reached = []
    with pytest.raises(KeyboardInterrupt):
        with deferred_interrupts():
            os.kill(os.getpid(), signal.SIGINT)
            reached.append("after the signal")  # Python ran the handler: it only recorded the signal
            with deferred_interrupts():  # re-entrant: the inner block's end is not the safe point
                pass
            reached.append("after the inner block")
            raise_pending_interrupt()
            reached.append("after the safe point")
    assert reached == ["after the signal", "after the inner block"]
    assert signal.getsignal(signal.SIGINT) is signal.default_int_handler


def test_the_held_signal_runs_the_handler_it_had_and_the_blocks_end_is_a_safe_point():
    def terminate(signum, frame):
        raise Terminated(signum)

    before = signal.signal(signal.SIGTERM, terminate)
    try:
        with pytest.raises(Terminated) as raised:
            with deferred_interrupts():
                os.kill(os.getpid(), signal.SIGTERM)
        assert raised.value.signum == signal.SIGTERM
        # An ignored signal stays ignored (no handler to run later).
        signal.signal(signal.SIGTERM, signal.SIG_IGN)
        with deferred_interrupts():
            assert signal.getsignal(signal.SIGTERM) is signal.SIG_IGN
            os.kill(os.getpid(), signal.SIGTERM)
        raise_pending_interrupt()  # nothing held
    finally:
        signal.signal(signal.SIGTERM, before)


def test_a_second_signal_of_the_kind_ends_the_process_at_once():
    code = (
        "import os, signal, time\n"
        "from drake_inspect.interrupts import deferred_interrupts\n"
        "with deferred_interrupts():\n"
        "    os.kill(os.getpid(), signal.SIGINT)\n"
        "    print('held', flush=True)\n"
        "    os.kill(os.getpid(), signal.SIGINT)\n"
        "    time.sleep(5)\n"
        "    print('not reached', flush=True)\n"
    )
    result = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, cwd=ROOT, timeout=60)
    assert result.returncode == -signal.SIGINT and result.stdout == "held\n", result


@pytest.mark.slow
@pytest.mark.parametrize("signum, code", [(signal.SIGINT, 130), (signal.SIGTERM, 143)], ids=["SIGINT", "SIGTERM"])
def test_a_signal_inside_the_solvers_cost_stops_a_geometry_run_with_its_code(tmp_path, signum, code):
    """Drake's SNOPT wrapper turned a KeyboardInterrupt raised in the cost into a RuntimeError (exit 1)."""
    output = tmp_path / "out"
    output.mkdir()
    # An earlier complete run's files: still there, unchanged, after the interrupted run.
    earlier = {"summary.json": '{"run": "earlier"}\n', "geometry.png": "earlier figure"}
    for name, text in earlier.items():
        (output / name).write_text(text)
    argv = ["--scenario", str(CAMERA), "--duration", "180", "--no-plots", "--output-dir", str(output)]
    result = subprocess.run(
        [sys.executable, str(ROOT / "tests" / "interrupt_in_cost.py"), str(int(signum)), *argv],
        capture_output=True,
        text=True,
        cwd=ROOT,
        timeout=120,
        env={**os.environ, "PYTHONPATH": str(ROOT)},
    )
    lines = result.stderr.strip().splitlines()
    assert f"sending signal {int(signum)} inside the covariance cost" in result.stderr
    assert result.returncode == code and "Traceback" not in result.stderr, result.stderr[-3000:]
    assert lines[-1].startswith("interrupted; nothing written"), lines
    assert {path.name: path.read_text() for path in output.iterdir() if path.is_file()} == earlier
    assert not list(output.glob(STAGING_PREFIX + "*"))


def test_staged_outputs_move_in_complete_and_never_mix_with_an_earlier_runs(tmp_path):
    owned = ("trajectory.csv", "summary.json", "geometry.png", "animation.html")
    directory = tmp_path / "run"
    with staged_outputs(directory, owned) as staging:
        assert staging.parent == directory and staging.name.startswith(STAGING_PREFIX)
        for name in ("trajectory.csv", "summary.json", "geometry.png", "animation.html"):
            (staging / name).write_text(f"first {name}")
        assert not (directory / "summary.json").exists()  # nothing in place before the run completes
    (directory / "notes.txt").write_text("the user's own file")
    # A second run without figures or page: its files replace the first's, the ones it did not write go.
    with staged_outputs(directory, owned) as staging:
        for name in ("trajectory.csv", "summary.json"):
            (staging / name).write_text(f"second {name}")
    files = {path.name: path.read_text() for path in directory.iterdir() if path.is_file()}
    assert files == {
        "trajectory.csv": "second trajectory.csv",
        "summary.json": "second summary.json",
        "notes.txt": "the user's own file",
    }
    # A run that fails (or is interrupted) changes nothing and leaves no staging directory.
    with pytest.raises(KeyboardInterrupt):
        with staged_outputs(directory, owned) as staging:
            (staging / "summary.json").write_text("third")
            raise KeyboardInterrupt
    assert {path.name: path.read_text() for path in directory.iterdir() if path.is_file()} == files
    assert not list(directory.glob(STAGING_PREFIX + "*"))
    # A staging directory a killed run left is cleared; a file nobody owns is an error, not moved.
    (directory / f"{STAGING_PREFIX}killed").mkdir()
    with pytest.raises(RuntimeError, match="not in the owned list"):
        with staged_outputs(directory, owned) as staging:
            (staging / "stray.txt").write_text("")
    assert not list(directory.glob(STAGING_PREFIX + "*")) and not (directory / "stray.txt").exists()


def test_summary_json_is_strict_json(tmp_path):
    from drake_inspect.files import write_json

    write_json(tmp_path / "summary.json", {"nan": float("nan"), "inf": [float("inf"), 1.5], "nested": {"x": -0.0}})
    text = (tmp_path / "summary.json").read_text()

    def refuse(constant):
        raise ValueError(f"not strict JSON: {constant}")

    assert json.loads(text, parse_constant=refuse) == {"nan": None, "inf": [None, 1.5], "nested": {"x": -0.0}}


def test_a_handler_run_at_the_safe_point_keeps_the_disposition_it_chose():
    """The sims' SIGTERM handler sets the default action when it runs (a second SIGTERM kills at once)."""

    def terminate_once(signum, frame):
        signal.signal(signal.SIGTERM, signal.SIG_DFL)
        raise Terminated(signum)

    before = signal.signal(signal.SIGTERM, terminate_once)
    try:
        with pytest.raises(Terminated):
            with deferred_interrupts():
                os.kill(os.getpid(), signal.SIGTERM)
                raise_pending_interrupt()
        assert signal.getsignal(signal.SIGTERM) is signal.SIG_DFL
    finally:
        signal.signal(signal.SIGTERM, before)
