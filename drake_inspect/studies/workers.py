"""Where a sweep's tasks run: local worker processes or a Dask cluster, each building its state once.

Local workers die with their parent (SIGINT, SIGTERM or kill -9): on Linux through
``prctl(PR_SET_PDEATHSIG)``, elsewhere through a parent-pid watchdog; on an exception or interrupt in
the parent they are terminated at once, and they ignore SIGINT, which the parent handles.  A worker
that dies abruptly ends the run with :class:`WorkerDiedError`, naming the worker, how it ended and
its task.
"""

from __future__ import annotations

import concurrent.futures
import contextlib
import ctypes
import dataclasses
import multiprocessing
import os
import pickle
import signal
import sys
import threading
import time
from collections.abc import Callable, Hashable, Iterator
from typing import Any, Generic, TypeVar

from drake_inspect.interrupts import deferred_interrupts
from drake_inspect.studies.rows import RowTable

Task = TypeVar("Task", bound=Hashable)
Row = TypeVar("Row")

#: How long to try reaching a Dask scheduler, s.
DASK_CONNECT_TIMEOUT_S = 20.0


@dataclasses.dataclass(frozen=True)
class Sweep(Generic[Task, Row]):
    """What a sweep computes; see the module docstring."""

    name: str  # what the rows are, for messages ("feasibility mesh")
    setup: Callable[..., Any]  # module-level; setup(*setup_args) -> per-worker state
    setup_args: tuple  # picklable arguments of setup
    evaluate: Callable[[Any, Task], Row]  # module-level; evaluate(state, task) -> row
    table: RowTable  # the rows' CSV form and task key
    settings: str  # JSON text of everything the rows depend on; a resumed run must match it
    # Files beside the CSV computed from its rows (summaries, figures): removed when the rows are first
    # replaced, so that they never describe other rows than the CSV's; the study writes them anew at its end.
    derived: tuple[str, ...] = ()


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


def run_local(sweep: Sweep, tasks: list, workers: int) -> Iterator[tuple[Any, Any]]:
    if not tasks:  # a resume with nothing left: no worker state to build
        return
    if workers == 1:
        state = _cached_state(sweep.setup, sweep.setup_args)
        for task in tasks:
            # In this process: a Ctrl-C inside a solver's Python cost is raised between two tasks.
            with deferred_interrupts():
                row = sweep.evaluate(state, task)
            yield task, row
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


def dask_client(address: str) -> Any:
    """A distributed.Client connected to the scheduler at ``address``; ValueError (one line) if it cannot be."""
    try:
        from distributed import Client
    except ImportError:
        raise ValueError("--dask-scheduler needs dask[distributed]: pip install 'drake_inspect[cluster]'") from None
    try:
        return Client(address, timeout=f"{DASK_CONNECT_TIMEOUT_S}s")
    except (OSError, TimeoutError) as error:
        raise ValueError(f"cannot reach the Dask scheduler at {address!r}: {error}") from None


def run_dask(sweep: Sweep, tasks: list, client: Any) -> Iterator[tuple[Any, Any]]:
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
