"""A resumable parallel sweep: one CSV row per task, written as it arrives.

A sweep evaluates one module-level function on every task of a list, on local
worker processes or on a Dask cluster, and keeps one CSV row per task.  Each
worker builds its expensive state (a MathematicalProgram, a diagram) once with
a module-level setup function and reuses it for every task it runs.

The pieces:

* a task is a hashable, picklable key (a seed, a ``(b, phi)`` pair); the
  tasks of one run are distinct;
* a row is a dataclass (or a dict) whose fields are the CSV columns; a
  :class:`RowTable` says how it is written and read back and which columns
  form its task key (``key(row) == task``, checked for every row).  Column
  types: ``bool`` (written 1/0), ``int``, ``float`` (written exactly, repr),
  ``str`` and ``tuple[float, ...]`` (one column of space-separated numbers,
  e.g. a per-step time series);
* ``setup(*setup_args) -> state`` runs once per worker process, and
  ``evaluate(state, task) -> row`` once per task; both are module-level
  functions (or classes) so that spawned and Dask workers can import them;
* ``settings`` is JSON text of everything the rows depend on; it is written
  next to the CSV (``<stem>_settings.json``) and a resumed run must match it.

Example (a Monte Carlo over seeds)::

    @dataclasses.dataclass
    class RunRow:
        seed: int  # the task key
        delta_v_m_s: float  # total delta-v, m/s
        nees: tuple[float, ...]  # NEES at each step, one column

    def run_seed(simulator: SeedSimulator, seed: int) -> RunRow:
        return simulator.run(seed)

    sweep = Sweep(
        name="monte carlo",
        setup=SeedSimulator,  # SeedSimulator(scenario), built once per worker
        setup_args=(scenario,),
        evaluate=run_seed,
        table=RowTable.of(RunRow, key="seed"),
        settings=json.dumps(dataclasses.asdict(scenario), sort_keys=True),
    )
    rows = run_sweep(sweep, range(100), output_dir / "runs.csv", workers=2, resume=args.resume)

What :func:`run_sweep` guarantees:

* rows are appended and flushed as they arrive, so an interrupted run loses
  only the tasks in flight; at the end the CSV holds the rows in task order,
  rewritten atomically (temporary file, then rename);
* the results file is not touched until the first new row is ready: a Dask
  scheduler that cannot be reached or an early error leaves an earlier run's
  CSV and settings as they were;
* ``resume=True`` keeps the rows already in the CSV (their tasks are skipped)
  when the settings match; it refuses (ValueError) if the settings differ or
  if the CSV holds a finished row whose task is not in this run, so finished
  rows are never deleted (a larger task set is fine).  A last line without
  its newline (cut by a kill) is dropped; any other malformed line is an error;
* the output directory is locked for the run (:func:`lock_output_dir`): a
  second run into it fails at once with :class:`OutputDirLockedError`;
* local workers die with their parent (SIGINT, SIGTERM or kill -9): on
  Linux through ``prctl(PR_SET_PDEATHSIG)``, elsewhere through a parent-pid
  watchdog; on an exception or interrupt in the parent the workers are
  terminated at once.  Workers ignore SIGINT, which the parent handles;
* a local worker that dies abruptly (killed by the out-of-memory killer,
  a crash) ends the run with :class:`WorkerDiedError`, whose one-line message
  names the worker, how it ended and the task it was running; every row
  returned before is kept (written), so a resume computes only the rest.
"""

from __future__ import annotations

import concurrent.futures
import contextlib
import csv
import ctypes
import dataclasses
import fcntl
import io
import multiprocessing
import os
import pickle
import signal
import sys
import threading
import time
import typing
from collections.abc import Callable, Hashable, Iterable, Iterator, Sequence
from pathlib import Path
from typing import Any, Generic, TypeVar

from drake_inspect.validation import require_positive_int

Task = TypeVar("Task", bound=Hashable)
Row = TypeVar("Row")

#: The lock file :func:`lock_output_dir` keeps in a locked directory; it holds the holder's pid.
LOCK_FILE = "drake_inspect.lock"
#: How long to try reaching a Dask scheduler, s.
DASK_CONNECT_TIMEOUT_S = 20.0


# ------------------------------------------------------------------ columns
def _formatter(kind: Any) -> tuple[Callable[[Any], str], Callable[[str], Any]]:
    """(to text, from text) for one column type."""
    if kind is bool:

        def parse_bool(text: str) -> bool:
            if text not in ("0", "1"):
                raise ValueError(f"must be 0 or 1, got {text!r}")
            return text == "1"

        return (lambda value: "1" if value else "0"), parse_bool
    if kind is int:
        return (lambda value: str(int(value))), int
    if kind is float:
        return (lambda value: repr(float(value))), float
    if kind is str:
        return str, str
    if typing.get_origin(kind) is tuple and typing.get_args(kind) == (float, ...):
        return (lambda values: " ".join(repr(float(v)) for v in values)), (
            lambda text: tuple(float(v) for v in text.split())
        )
    raise TypeError(f"unsupported column type {kind!r} (bool, int, float, str or tuple[float, ...])")


@dataclasses.dataclass(frozen=True)
class RowTable(Generic[Task, Row]):
    """How the rows of one sweep are written to and read from CSV."""

    columns: tuple[str, ...]  # CSV header, in order
    key_columns: tuple[str, ...]  # the columns that hold a row's task key
    key: Callable[[Row], Task]  # the task a row answers
    to_csv: Callable[[Row], list[str]]  # one CSV record
    from_csv: Callable[[dict[str, str]], Row]  # inverse of to_csv; raises ValueError/KeyError if malformed

    @classmethod
    def of(cls, rows: type | dict[str, type], key: str | Sequence[str]) -> RowTable:
        """The table of dataclass rows (``rows`` the dataclass: every field a column, in order) or of
        dict rows (``rows`` maps column name -> type, in CSV order; a row has exactly these keys).

        ``key`` names the column (or columns, a tuple key) that holds a row's task.
        """
        if isinstance(rows, dict):
            columns, get, make = dict(rows), dict.__getitem__, dict
        elif dataclasses.is_dataclass(rows) and isinstance(rows, type):
            hints = typing.get_type_hints(rows)
            columns = {field.name: hints[field.name] for field in dataclasses.fields(rows)}
            get, make = getattr, lambda values: rows(**values)
        else:
            raise TypeError(f"rows must be a dataclass or a dict of column types, got {rows!r}")
        names = tuple(columns)
        missing = [name for name in _key_columns(key) if name not in columns]
        if missing:
            raise ValueError(f"key column(s) {missing} are not among the columns {list(names)}")
        formats = {name: _formatter(kind) for name, kind in columns.items()}

        def to_csv(row: Any) -> list[str]:
            return [formats[name][0](get(row, name)) for name in names]

        def from_csv(record: dict[str, str]) -> Any:
            return make({name: formats[name][1](record[name]) for name in names})

        return cls(names, _key_columns(key), _key_getter(key, get), to_csv, from_csv)


def _key_columns(key: str | Sequence[str]) -> tuple[str, ...]:
    return (key,) if isinstance(key, str) else tuple(key)


def _key_getter(key: str | Sequence[str], get: Callable[[Any, str], Any]) -> Callable[[Any], Any]:
    if isinstance(key, str):
        return lambda row: get(row, key)
    fields = tuple(key)
    return lambda row: tuple(get(row, name) for name in fields)


def read_rows(path: str | Path, table: RowTable) -> list:
    """The rows of a sweep CSV; a last line without its newline (cut by a kill) is dropped.

    Raises ValueError if the header is not ``table.columns`` or a complete line is malformed.
    """
    path = Path(path)
    with open(path, newline="") as stream:
        text = stream.read()
    if not text:
        return []
    if not text.endswith("\n"):
        text = text[: text.rfind("\n") + 1]
    reader = csv.DictReader(io.StringIO(text, newline=""))
    if tuple(reader.fieldnames or ()) != table.columns:
        raise ValueError(f"{path} does not hold these results: columns {reader.fieldnames} != {list(table.columns)}")
    rows = []
    for record in reader:
        try:
            if None in record or None in record.values():
                raise ValueError("wrong number of fields")
            rows.append(table.from_csv(record))
        except (KeyError, TypeError, ValueError) as error:
            raise ValueError(f"{path}, line {reader.line_num}: malformed row ({error})") from None
    return rows


def _replace_file(path: Path, write: Callable[[io.TextIOBase], None]) -> None:
    """Writes ``path`` through a temporary file in its directory and renames it over ``path``."""
    # Not mkstemp: its file is private (0600), and the results keep the umask's modes.
    temporary = path.with_name(f".{path.name}.{os.getpid()}.tmp")
    try:
        with open(temporary, "w", newline="") as stream:
            write(stream)
            stream.flush()
            os.fsync(stream.fileno())
        os.replace(temporary, path)
    except BaseException:
        with contextlib.suppress(FileNotFoundError):
            os.unlink(temporary)
        raise


def write_rows(path: str | Path, table: RowTable, rows: Iterable) -> None:
    """Writes the header and ``rows`` (in the order given), replacing ``path`` atomically."""

    def write(stream: io.TextIOBase) -> None:
        writer = csv.writer(stream)
        writer.writerow(table.columns)
        writer.writerows(table.to_csv(row) for row in rows)

    _replace_file(Path(path), write)


def settings_path(csv_path: str | Path) -> Path:
    """Where the settings of the results in ``csv_path`` are kept: ``<stem>_settings.json`` beside it."""
    csv_path = Path(csv_path)
    return csv_path.with_name(f"{csv_path.stem}_settings.json")


# --------------------------------------------------------------------- lock
class OutputDirLockedError(ValueError):
    """Another live process holds the output directory's lock."""


_held_locks: dict[Path, list[int]] = {}  # directory -> [lock file descriptor, nesting depth], this process


def _read_pid(descriptor: int) -> int | None:
    text = os.pread(descriptor, 64, 0).decode(errors="replace").strip()
    return int(text) if text.isdigit() else None


def _acquire(directory: Path) -> int:
    path = directory / LOCK_FILE
    while True:
        descriptor = os.open(path, os.O_RDWR | os.O_CREAT | os.O_CLOEXEC, 0o644)
        try:
            fcntl.flock(descriptor, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            holder = _read_pid(descriptor)
            os.close(descriptor)
            raise OutputDirLockedError(
                f"{directory} is in use by another run (lock {path} held by pid {holder}); "
                "wait for it to finish, stop it, or choose another output directory"
            ) from None
        # A holder unlinks the file on release; if that happened after our open, lock the new file.
        try:
            current = os.stat(path).st_ino == os.fstat(descriptor).st_ino
        except FileNotFoundError:
            current = False
        if current:
            break
        os.close(descriptor)
    previous = _read_pid(descriptor)
    if previous is not None:
        # The kernel released the flock of a process that died without removing the file.
        print(f"note: taking over the stale lock {path} of pid {previous}, which is no longer running", file=sys.stderr)
    os.ftruncate(descriptor, 0)
    os.pwrite(descriptor, f"{os.getpid()}\n".encode(), 0)
    return descriptor


@contextlib.contextmanager
def lock_output_dir(directory: str | Path) -> Iterator[Path]:
    """Holds an exclusive lock on ``directory`` (created if missing) for the ``with`` block.

    The lock is an ``fcntl.flock`` on ``directory/drake_inspect.lock``, which
    names the holder's pid; the kernel releases it when the holder dies, and
    the next run takes it over (and says so).  Re-entrant within one process.
    Raises OutputDirLockedError (a ValueError) if another process holds it.
    """
    directory = Path(directory)
    directory.mkdir(parents=True, exist_ok=True)
    directory = directory.resolve()
    entry = _held_locks.get(directory)
    if entry is None:
        entry = _held_locks[directory] = [_acquire(directory), 0]
    entry[1] += 1
    try:
        yield directory
    finally:
        entry[1] -= 1
        if entry[1] == 0:
            del _held_locks[directory]
            with contextlib.suppress(FileNotFoundError):
                os.unlink(directory / LOCK_FILE)
            os.close(entry[0])


# ------------------------------------------------------------------ workers
@dataclasses.dataclass(frozen=True)
class Sweep(Generic[Task, Row]):
    """What a sweep computes; see the module docstring."""

    name: str  # what the rows are, for messages ("feasibility mesh")
    setup: Callable[..., Any]  # module-level; setup(*setup_args) -> per-worker state
    setup_args: tuple  # picklable arguments of setup
    evaluate: Callable[[Any, Task], Row]  # module-level; evaluate(state, task) -> row
    table: RowTable  # the rows' CSV form and task key
    settings: str  # JSON text of everything the rows depend on; a resumed run must match it


# The state this thread built last, keyed by its setup and arguments.  Per thread, not per process:
# a Dask worker runs tasks on several threads at once, and a state (a built MPC program, whose bounds
# each solve moves) must not be shared between two tasks in flight.
_state_cache = threading.local()
# evaluate and its state in a pool worker, set by the initializer; or the exception setup raised.
_pool_worker: tuple[Callable, Any] | Exception | None = None
# Shared with the parent: entry k holds the pid of the pool worker that started the run's task k (0: none).
_started_by: Any = None

_PR_SET_PDEATHSIG = 1  # linux/prctl.h
_WATCHDOG_PERIOD_S = 1.0


def _cached_state(setup: Callable[..., Any], setup_args: tuple) -> Any:
    key = (setup.__module__, setup.__qualname__, pickle.dumps(setup_args))
    cached = getattr(_state_cache, "entry", None)
    if cached is None or cached[0] != key:
        cached = _state_cache.entry = (key, setup(*setup_args))
    return cached[1]


def _die_with_parent(parent_pid: int) -> None:
    """Ends this worker when ``parent_pid`` ends, however it ends (kill -9 included)."""
    if sys.platform.startswith("linux"):
        # The signal comes when the thread that started this process ends: the caller's thread
        # (ProcessPoolExecutor.submit starts spawned workers), which the run occupies to its end.
        libc = ctypes.CDLL(None, use_errno=True)
        libc.prctl(_PR_SET_PDEATHSIG, signal.SIGKILL, 0, 0, 0)

    def watch() -> None:
        while os.getppid() == parent_pid:
            time.sleep(_WATCHDOG_PERIOD_S)
        os._exit(1)

    # The parent may have died before prctl took effect; the watchdog also covers other systems.
    if os.getppid() != parent_pid:
        os._exit(1)
    threading.Thread(target=watch, name="parent watchdog", daemon=True).start()


@contextlib.contextmanager
def _sigint_blocked():
    """SIGINT blocked in this thread: workers spawned meanwhile inherit the mask (see _init_pool_worker)."""
    if not hasattr(signal, "pthread_sigmask"):
        yield
        return
    previous = signal.pthread_sigmask(signal.SIG_BLOCK, {signal.SIGINT})
    try:
        yield
    finally:
        # A Ctrl-C that came meanwhile is delivered to the parent now.
        signal.pthread_sigmask(signal.SIG_SETMASK, previous)


def _init_pool_worker(setup: Callable, setup_args: tuple, evaluate: Callable, parent_pid: int, started_by: Any) -> None:
    global _pool_worker, _started_by
    # The worker started with SIGINT blocked (_sigint_blocked), so a Ctrl-C to the group during its
    # imports waited here instead of raising KeyboardInterrupt there; ignored now, it is discarded.
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    if hasattr(signal, "pthread_sigmask"):
        signal.pthread_sigmask(signal.SIG_UNBLOCK, {signal.SIGINT})
    _started_by = started_by
    _die_with_parent(parent_pid)
    try:
        _pool_worker = (evaluate, _cached_state(setup, setup_args))
    except Exception as error:
        # Raised from an initializer it would only break the pool; from a task it reaches the parent as itself.
        _pool_worker = error


def _evaluate_in_pool(position: int, task: Any) -> Any:
    _started_by[position] = os.getpid()
    if isinstance(_pool_worker, Exception):
        raise _pool_worker
    evaluate, state = _pool_worker
    return evaluate(state, task)


def _evaluate_on_dask(task: Any, setup: Callable, setup_args: tuple, evaluate: Callable) -> Any:
    return evaluate(_cached_state(setup, setup_args), task)


class WorkerDiedError(RuntimeError):
    """A local worker process ended abruptly (killed, e.g. by the out-of-memory killer, or crashed).

    The rows finished before it are kept on disk; a resumed run computes the others.
    """


def _exit_description(exitcode: int | None) -> str:
    if exitcode is not None and exitcode < 0:
        name = signal.Signals(-exitcode).name if -exitcode in signal.valid_signals() else f"signal {-exitcode}"
        hint = ", as the out-of-memory killer does" if -exitcode == signal.SIGKILL else ""
        return f"killed by {name}{hint}"
    return f"exit code {exitcode}"


def _worker_death(sweep: Sweep, tasks: list, processes: list, started_by: Any, finished: set[int]) -> WorkerDiedError:
    """Which worker died and on which task, from the workers' exit codes and the tasks they started."""
    in_flight = {started_by[k]: k for k in range(len(tasks)) if started_by[k] and k not in finished}
    # The executor terminates the survivors (SIGTERM) once it sees a worker gone.
    for process in processes:
        if process.exitcode not in (None, -signal.SIGTERM) and process.pid in in_flight:
            return WorkerDiedError(
                f"{sweep.name}: worker process {process.pid} died abruptly while running task "
                f"{tasks[in_flight[process.pid]]!r} ({_exit_description(process.exitcode)})"
            )
    lost = ", ".join(repr(tasks[k]) for k in sorted(in_flight.values())) or "none"
    return WorkerDiedError(f"{sweep.name}: a worker process died abruptly; tasks in flight: {lost}")


def _run_local(sweep: Sweep, tasks: list, workers: int) -> Iterator[tuple[Any, Any]]:
    if not tasks:  # a resume with nothing left: no worker state to build
        return
    if workers == 1:
        state = _cached_state(sweep.setup, sweep.setup_args)
        for task in tasks:
            yield task, sweep.evaluate(state, task)
        return
    # Drake is not fork-safe (its threads and solver state); spawned workers import it afresh.
    context = multiprocessing.get_context("spawn")
    started_by = context.RawArray("q", len(tasks))
    pool = concurrent.futures.ProcessPoolExecutor(
        max_workers=workers,
        mp_context=context,
        initializer=_init_pool_worker,
        initargs=(sweep.setup, sweep.setup_args, sweep.evaluate, os.getpid(), started_by),
    )
    finished = False
    processes = []
    try:
        # submit spawns the workers, in this thread.
        with _sigint_blocked():
            futures = {pool.submit(_evaluate_in_pool, position, task): position for position, task in enumerate(tasks)}
        # The executor has no public way to reach its processes (multiprocessing.Process); it forgets
        # them at shutdown, and a broken pool shuts down by itself.
        processes = list((pool._processes or {}).values())
        done: set[int] = set()
        broken = False
        for future in concurrent.futures.as_completed(futures):
            try:
                row = future.result()
            except concurrent.futures.process.BrokenProcessPool:
                # Every task not yet returned fails at once; the rows that did return still count.
                broken = True
                continue
            done.add(futures[future])
            yield tasks[futures[future]], row
        if broken:
            pool.shutdown(wait=True)
            raise _worker_death(sweep, tasks, processes, started_by, done)
        finished = True
    finally:
        if not finished:
            pool.shutdown(wait=False, cancel_futures=True)
            for process in processes:
                process.terminate()
            for process in processes:
                process.join()
        pool.shutdown(wait=True)


def _dask_client(address: str) -> Any:
    """A distributed.Client connected to the scheduler at ``address``; ValueError (one line) if it cannot be."""
    try:
        from distributed import Client
    except ImportError:
        raise ValueError("--dask-scheduler needs dask[distributed]: pip install 'drake_inspect[cluster]'") from None
    try:
        return Client(address, timeout=f"{DASK_CONNECT_TIMEOUT_S}s")
    except (OSError, TimeoutError) as error:
        raise ValueError(f"cannot reach the Dask scheduler at {address!r}: {error}") from None


def _run_dask(sweep: Sweep, tasks: list, client: Any) -> Iterator[tuple[Any, Any]]:
    from distributed import as_completed

    futures = client.map(
        _evaluate_on_dask,
        tasks,
        setup=sweep.setup,
        setup_args=sweep.setup_args,
        evaluate=sweep.evaluate,
        pure=False,
    )
    task_of = {future.key: task for future, task in zip(futures, tasks)}
    try:
        for future in as_completed(futures):
            yield task_of[future.key], future.result()
    finally:
        client.cancel(futures)


# -------------------------------------------------------------------- sweep
def _start_results(csv_path: Path, sweep: Sweep, kept: Iterable) -> io.TextIOBase:
    """Replaces the results with ``kept`` and this run's settings; returns the CSV open for appending."""
    settings_file = settings_path(csv_path)
    # Without a settings file a resume refuses, so no crash point pairs rows with settings they were not made with.
    with contextlib.suppress(FileNotFoundError):
        os.unlink(settings_file)
    write_rows(csv_path, sweep.table, kept)
    _replace_file(settings_file, lambda stream: stream.write(sweep.settings))
    return open(csv_path, "a", newline="")


def run_sweep(
    sweep: Sweep,
    tasks: Iterable,
    csv_path: str | Path,
    *,
    workers: int | None = None,
    dask_scheduler: str | None = None,
    resume: bool = False,
    on_row: Callable[[Any], None] | None = None,
    on_progress: Callable[[int, int], None] | None = None,
) -> list:
    """Evaluates every task and returns the rows in task order (see the module docstring).

    Args:
        sweep: what to compute and how rows are stored.
        tasks: distinct task keys.
        csv_path: the results CSV; its directory (created if missing) is
            locked for the run and also holds the settings file.
        workers: local processes; all cores if None.  Ignored with ``dask_scheduler``.
        dask_scheduler: address of a Dask distributed scheduler to run on.
        resume: keep the rows of an earlier run of the same settings.
        on_row: called with every newly computed row, after it is written.
        on_progress: called with (rows computed, rows to compute), first with (0, total)
            once the work can start (a Dask scheduler reached).
    """
    tasks = list(tasks)
    if len(set(tasks)) != len(tasks):
        raise ValueError(f"{sweep.name}: the tasks must be distinct")
    workers = (os.cpu_count() or 1) if workers is None else workers
    require_positive_int("workers", workers)
    csv_path = Path(csv_path)
    with lock_output_dir(csv_path.parent):
        done: dict[Any, Any] = {}
        if resume and csv_path.exists():
            settings_file = settings_path(csv_path)
            if not settings_file.exists():
                raise ValueError(
                    f"--resume: {csv_path} has no {settings_file.name}, so its settings are unknown; "
                    "rerun without --resume or use another output directory"
                )
            if settings_file.read_text() != sweep.settings:
                raise ValueError(
                    f"--resume: {csv_path} holds a {sweep.name} of other settings than this run's "
                    f"(compare {settings_file.name}); use the same settings or another output directory"
                )
            wanted = set(tasks)
            finished = read_rows(csv_path, sweep.table)
            outside = [row for row in finished if sweep.table.key(row) not in wanted]
            if outside:
                record = dict(zip(sweep.table.columns, sweep.table.to_csv(outside[0])))
                first = ", ".join(f"{name} = {record[name]}" for name in sweep.table.key_columns)
                raise ValueError(
                    f"--resume: {csv_path} holds {len(outside)} finished rows outside this run's tasks "
                    f"(first: {first}); resume with tasks that include them, or use another output directory"
                )
            done = {sweep.table.key(row): row for row in finished}
        todo = [task for task in tasks if task not in done]
        connection = contextlib.ExitStack()
        if dask_scheduler is not None and todo:
            # Connected before any progress is reported: an unreachable scheduler fails with its error alone.
            stream = _run_dask(sweep, todo, connection.enter_context(_dask_client(dask_scheduler)))
        else:
            stream = _run_local(sweep, todo, min(workers, max(1, len(todo))))
        output = None
        try:
            if on_progress is not None:
                on_progress(0, len(todo))
            for count, (task, row) in enumerate(stream, start=1):
                if sweep.table.key(row) != task:
                    raise RuntimeError(f"{sweep.name}: the row of task {task!r} has key {sweep.table.key(row)!r}")
                if output is None:
                    output = _start_results(csv_path, sweep, done.values())
                    writer = csv.writer(output)
                writer.writerow(sweep.table.to_csv(row))
                output.flush()
                done[task] = row
                if on_row is not None:
                    on_row(row)
                if on_progress is not None:
                    on_progress(count, len(todo))
        except WorkerDiedError as error:
            kept = f"the {len(done)} finished rows are in {csv_path}" if done else "no row is finished"
            raise WorkerDiedError(
                f"{error}; {kept}; rerun with --resume to compute the other {len(tasks) - len(done)}"
            ) from None
        finally:
            stream.close()
            connection.close()
            if output is not None:
                output.close()
        rows = [done[task] for task in tasks]
        if output is None:
            _start_results(csv_path, sweep, rows).close()
        else:
            write_rows(csv_path, sweep.table, rows)
        return rows
