"""The sweep runner (drake_inspect/sweep.py), on a toy sweep and on the feasibility mesh in real processes."""

import dataclasses
import json
import os
import re
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import pytest

import drake_inspect.studies.workers as workers_module
from drake_inspect.files import LOCK_FILE, OutputDirLockedError, lock_output_dir
from drake_inspect.studies.feasibility_mesh import read_mesh_csv
from drake_inspect.studies.rows import RowTable, read_rows, settings_path
from drake_inspect.studies.sweep import run_sweep
from drake_inspect.studies.workers import Sweep, WorkerDiedError

MESH_SCRIPT = Path(__file__).resolve().parents[1] / "sims" / "feasibility_mesh.py"


@dataclasses.dataclass
class ToyRow:
    task: int
    square: float
    even: bool
    label: str
    series: tuple[float, ...]


class ToyState:
    """A worker's state: an offset and the task to fail on."""

    def __init__(self, offset: float, fail_on: int | None = None):
        self.offset = offset
        self.fail_on = fail_on


def toy_evaluate(state: ToyState, task: int) -> ToyRow:
    if task == state.fail_on:
        raise ArithmeticError(f"task {task} failed")
    return ToyRow(task, task**2 + state.offset, task % 2 == 0, f"t,{task}", (task / 3, -0.1, 1e-300))


class KillerState(ToyState):
    """Dies on ``fail_on`` as the out-of-memory killer kills, once every other row is on disk."""

    def __init__(self, offset: float, fail_on: int, csv_path: str, rows_before: int):
        super().__init__(offset, fail_on)
        self.csv_path = Path(csv_path)
        self.rows_before = rows_before


def killing_evaluate(state: KillerState, task: int) -> ToyRow:
    if task == state.fail_on:
        deadline = time.monotonic() + 60.0
        while time.monotonic() < deadline:
            lines = state.csv_path.read_text().count("\n") if state.csv_path.exists() else 0
            if lines == 1 + state.rows_before:  # the header and the other workers' rows
                break
            time.sleep(0.05)
        os.kill(os.getpid(), signal.SIGKILL)
    return toy_evaluate(ToyState(state.offset), task)


def failing_setup(message: str) -> None:
    raise ValueError(message)


def wrong_key_evaluate(state: ToyState, task: int) -> ToyRow:
    return toy_evaluate(state, task + 1)


TOY_TABLE = RowTable.of(ToyRow, key="task")


def toy_sweep(offset: float = 0.5, fail_on: int | None = None, evaluate=toy_evaluate) -> Sweep:
    return Sweep("toy sweep", ToyState, (offset, fail_on), evaluate, TOY_TABLE, json.dumps({"offset": offset}))


def snapshot(csv_path: Path) -> tuple[bytes, bytes]:
    return csv_path.read_bytes(), settings_path(csv_path).read_bytes()


def test_rows_round_trip_exactly_and_a_cut_last_line_is_dropped(tmp_path):
    path = tmp_path / "runs.csv"
    rows = run_sweep(toy_sweep(), [3, 0, 2, 1], path, workers=1)
    assert [row.task for row in rows] == [3, 0, 2, 1]
    assert read_rows(path, TOY_TABLE) == rows
    assert rows[0].series == (1.0, -0.1, 1e-300) and rows[0].label == "t,3" and rows[0].even is False
    assert json.loads(settings_path(path).read_text()) == {"offset": 0.5}
    umask = os.umask(0)
    os.umask(umask)
    assert {p.stat().st_mode & 0o777 for p in (path, settings_path(path))} == {0o666 & ~umask}
    complete = path.read_bytes()
    with open(path, "a") as stream:
        stream.write("4,16.5,1,t4,1.33")  # killed inside its last number
    assert read_rows(path, TOY_TABLE) == rows
    lines = complete.decode().splitlines(keepends=True)
    lines[2] = lines[2].replace(",1,", ",yes,")
    path.write_text("".join(lines))
    with pytest.raises(ValueError, match="line 3: malformed row"):
        read_rows(path, TOY_TABLE)
    table = RowTable.of({"seed": int, "trace_km2": float}, key="seed")
    assert table.from_csv(dict(zip(table.columns, table.to_csv({"seed": 7, "trace_km2": 0.1})))) == {
        "seed": 7, "trace_km2": 0.1}  # fmt: skip
    with pytest.raises(ValueError, match=r"key column\(s\) \['seed'\] are not among the columns \['task'"):
        RowTable.of(ToyRow, key="seed")
    with pytest.raises(TypeError, match="a dataclass or a dict of column types"):
        RowTable.of([("seed", int)], key="seed")


def test_resume_keeps_rows_and_refuses_to_drop_them_or_mix_settings(tmp_path):
    path = tmp_path / "runs.csv"
    first = run_sweep(toy_sweep(), range(4), path, workers=1)
    computed = []
    grown = run_sweep(toy_sweep(), range(6), path, workers=1, resume=True, on_row=lambda r: computed.append(r.task))
    assert computed == [4, 5] and grown[:4] == first and [row.task for row in grown] == list(range(6))
    before = snapshot(path)
    with pytest.raises(ValueError, match=r"holds 3 finished rows outside this run's tasks \(first: task = 3\)"):
        run_sweep(toy_sweep(), range(3), path, workers=1, resume=True)
    with pytest.raises(ValueError, match="other settings"):
        run_sweep(toy_sweep(offset=1.0), range(6), path, workers=1, resume=True)
    assert snapshot(path) == before
    with pytest.raises(ValueError, match="distinct"):
        run_sweep(toy_sweep(), [1, 1], path, workers=1)
    with pytest.raises(RuntimeError, match="has key 1"):
        run_sweep(toy_sweep(evaluate=wrong_key_evaluate), [0], tmp_path / "other.csv", workers=1)


def test_results_are_untouched_until_the_first_new_row(tmp_path, monkeypatch):
    path = tmp_path / "runs.csv"
    run_sweep(toy_sweep(), range(4), path, workers=1)
    before = snapshot(path)
    with pytest.raises(ArithmeticError, match="task 0 failed"):
        run_sweep(toy_sweep(offset=2.0, fail_on=0), range(4), path, workers=1)
    assert snapshot(path) == before
    monkeypatch.setattr(workers_module, "DASK_CONNECT_TIMEOUT_S", 0.5)
    progress = []
    with pytest.raises(ValueError, match="cannot reach the Dask scheduler"):
        run_sweep(
            toy_sweep(offset=2.0),
            range(4),
            path,
            dask_scheduler="tcp://127.0.0.1:1",
            on_progress=lambda *a: progress.append(a),
        )
    assert snapshot(path) == before
    assert progress == []  # the work never started: no (0, total) report either
    # A new run replaces the results from its first row on, with its own settings.
    with pytest.raises(ArithmeticError, match="task 2 failed"):
        run_sweep(toy_sweep(offset=2.0, fail_on=2), range(4), path, workers=1)
    assert [(row.task, row.square) for row in read_rows(path, TOY_TABLE)] == [(0, 2.0), (1, 3.0)]
    assert json.loads(settings_path(path).read_text()) == {"offset": 2.0}
    assert sorted(p.name for p in tmp_path.iterdir()) == ["runs.csv", "runs_settings.json"]


def test_pool_workers_give_the_same_rows_and_report_errors_as_raised(tmp_path):
    local = run_sweep(toy_sweep(), range(6), tmp_path / "a.csv", workers=1)
    pooled = run_sweep(toy_sweep(), range(6), tmp_path / "b.csv", workers=2)
    assert pooled == local
    with pytest.raises(ArithmeticError, match="task 3 failed"):
        run_sweep(toy_sweep(fail_on=3), range(6), tmp_path / "c.csv", workers=2)
    broken = dataclasses.replace(toy_sweep(), setup=failing_setup, setup_args=("no solver here",))
    with pytest.raises(ValueError, match="no solver here"):
        run_sweep(broken, range(6), tmp_path / "d.csv", workers=2)
    assert not (tmp_path / "d.csv").exists()


def test_a_worker_killed_abruptly_ends_the_run_in_one_line_keeping_every_finished_row(tmp_path):
    path = tmp_path / "runs.csv"
    killer = dataclasses.replace(
        toy_sweep(), setup=KillerState, setup_args=(0.5, 0, str(path), 5), evaluate=killing_evaluate
    )
    with pytest.raises(WorkerDiedError) as raised:
        run_sweep(killer, range(6), path, workers=2)
    message = str(raised.value)
    assert "\n" not in message
    assert re.fullmatch(
        r"toy sweep: worker process \d+ died abruptly while running task 0 \(killed by SIGKILL, as the "
        rf"out-of-memory killer does\); the 5 finished rows are in {re.escape(str(path))}; rerun with "
        r"--resume to compute the other 1",
        message,
    ), message
    assert sorted(row.task for row in read_rows(path, TOY_TABLE)) == [1, 2, 3, 4, 5]
    computed = []
    resumed = run_sweep(toy_sweep(), range(6), path, workers=2, resume=True, on_row=lambda r: computed.append(r.task))
    assert computed == [0]
    assert resumed == run_sweep(toy_sweep(), range(6), tmp_path / "fresh.csv", workers=1)


def test_lock_is_reentrant_exclusive_and_taken_over_when_stale(tmp_path, capsys):
    lock = tmp_path / LOCK_FILE
    with lock_output_dir(tmp_path), lock_output_dir(tmp_path):
        assert lock.read_text() == f"{os.getpid()}\n"
    assert not lock.exists()
    holder = subprocess.Popen(
        [sys.executable, "-c", "import sys; from drake_inspect.files import lock_output_dir\n"
         f"with lock_output_dir({str(tmp_path)!r}):\n    print('held', flush=True); sys.stdin.read()"],
        stdin=subprocess.PIPE, stdout=subprocess.PIPE, text=True)  # fmt: skip
    try:
        assert holder.stdout.readline() == "held\n"
        with pytest.raises(OutputDirLockedError, match=rf"lock {lock} held by pid {holder.pid}\)"):
            run_sweep(toy_sweep(), range(2), tmp_path / "runs.csv", workers=1)
        assert not (tmp_path / "runs.csv").exists()
    finally:
        holder.communicate("")
    dead = subprocess.Popen([sys.executable, "-c", "pass"])
    dead.wait()
    lock.write_text(f"{dead.pid}\n")
    capsys.readouterr()
    assert len(run_sweep(toy_sweep(), range(2), tmp_path / "runs.csv", workers=1)) == 2
    assert f"taking over the stale lock {lock} of pid {dead.pid}" in capsys.readouterr().err
    assert not lock.exists()


# ------------------------------------------------- real processes (the mesh)
def _processes() -> dict[int, tuple[int, str]]:
    """pid -> (parent pid, state) of every process."""
    table = {}
    for entry in os.listdir("/proc"):
        if entry.isdigit():
            try:
                stat = Path(f"/proc/{entry}/stat").read_text()
            except OSError:
                continue
            fields = stat[stat.rindex(")") + 2 :].split()
            table[int(entry)] = (int(fields[1]), fields[0])
    return table


def _descendants(pid: int) -> set[int]:
    table = _processes()
    found, frontier = set(), [pid]
    while frontier:
        parent = frontier.pop()
        children = [child for child, (ppid, _) in table.items() if ppid == parent]
        found.update(children)
        frontier += children
    return found


def _alive(pids: set[int]) -> set[int]:
    table = _processes()
    return {pid for pid in pids if pid in table and table[pid][1] != "Z"}


def _wait_for(condition, timeout_s: float, what: str):
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        value = condition()
        if value:
            return value
        time.sleep(0.1)
    raise AssertionError(f"timed out after {timeout_s} s waiting for {what}")


@pytest.mark.slow
@pytest.mark.parametrize("stop", ["SIGTERM", "SIGINT to the group", "SIGKILL"])
def test_mesh_workers_exit_with_their_parent(stop, tmp_path, capsys):
    out = tmp_path / "mesh"
    args = ["--b-points", "8", "--phi-points", "8", "--workers", "2", "--no-plots", "--output-dir", str(out)]
    log = tmp_path / "stderr.txt"
    with open(log, "w") as stderr:
        parent = subprocess.Popen(
            [sys.executable, str(MESH_SCRIPT), *args],
            stdout=subprocess.DEVNULL,
            stderr=stderr,
            start_new_session=True,
        )
    workers: set[int] = set()
    try:
        csv_path = out / "mesh.csv"
        _wait_for(lambda: csv_path.exists() and csv_path.read_text().count("\n") >= 2, 120, "the first row")
        workers = _wait_for(lambda: _alive(_descendants(parent.pid)), 10, "the workers")
        assert len(workers) >= 2
        if stop == "SIGTERM":
            # While the run holds its directory, a second run into it stops at once.
            import feasibility_mesh as mesh_sim

            assert mesh_sim.main(args) == 2
            error = capsys.readouterr().err
            assert error.count("\n") == 1 and f"{out / LOCK_FILE} held by pid {parent.pid}" in error
            parent.send_signal(signal.SIGTERM)
        elif stop == "SIGKILL":
            parent.kill()
        else:
            os.killpg(parent.pid, signal.SIGINT)
        parent.wait(timeout=60)
        # Pool workers and multiprocessing's resource tracker alike.
        _wait_for(lambda: not _alive(workers), 10, f"the children {sorted(_alive(workers))} to exit")
    finally:
        for pid in _alive(workers | {parent.pid}):
            os.kill(pid, signal.SIGKILL)
    expected = {"SIGTERM": 143, "SIGINT to the group": 130, "SIGKILL": -9}[stop]
    stderr = log.read_text()
    assert parent.returncode == expected, stderr
    if stop != "SIGKILL":
        assert stderr.rstrip().splitlines()[-1].startswith("interrupted; completed rows are in"), stderr
        assert "Traceback" not in stderr, stderr
    rows = read_mesh_csv(out / "mesh.csv")
    assert 1 <= len(rows) < 64


def test_worker_state_is_built_once_per_thread_and_never_shared_between_threads():
    """A Dask worker runs tasks on several threads: each needs its own program, whose bounds a solve moves."""
    _cached_state = workers_module._cached_state
    here = _cached_state(list, ((1, 2),))
    assert _cached_state(list, ((1, 2),)) is here
    elsewhere = []
    thread = threading.Thread(target=lambda: elsewhere.extend([_cached_state(list, ((1, 2),))] * 2))
    thread.start()
    thread.join()
    assert elsewhere[0] is elsewhere[1]
    assert elsewhere[0] is not here and elsewhere[0] == here


def test_files_derived_from_the_rows_go_when_new_rows_replace_them_and_not_before(tmp_path):
    sweep = dataclasses.replace(toy_sweep(), derived=("summary.json", "figure.png"))
    csv_path = tmp_path / "rows.csv"
    run_sweep(sweep, range(3), csv_path, workers=1)
    for name in sweep.derived:
        (tmp_path / name).write_text("of the three rows")
    # An error before the first new row leaves the rows and what was derived from them.
    failing = dataclasses.replace(toy_sweep(fail_on=3), derived=sweep.derived)
    with pytest.raises(ArithmeticError, match="task 3 failed"):
        run_sweep(failing, range(4), csv_path, workers=1, resume=True)
    assert (tmp_path / "summary.json").read_text() == "of the three rows"
    # New rows replace the CSV: the summary of the old ones goes with them.
    run_sweep(sweep, range(4), csv_path, workers=1, resume=True)
    assert not (tmp_path / "summary.json").exists() and not (tmp_path / "figure.png").exists()
    assert len(read_rows(csv_path, TOY_TABLE)) == 4
