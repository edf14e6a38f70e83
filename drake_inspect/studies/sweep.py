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
  CSV and settings as they were; when it is, the files derived from the earlier
  rows (``Sweep.derived``: summaries, figures) are removed, so that none of
  them can pass for a summary of the rows the CSV now holds;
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

import contextlib
import csv
import io
import os
from collections.abc import Callable, Iterable
from pathlib import Path
from typing import Any

from drake_inspect.files import lock_output_dir, replace_text
from drake_inspect.studies.rows import read_rows, settings_path, write_rows
from drake_inspect.studies.workers import Sweep, WorkerDiedError, dask_client, run_dask, run_local
from drake_inspect.validation import require_positive_int


def _start_results(csv_path: Path, sweep: Sweep, kept: Iterable) -> io.TextIOBase:
    """Replaces the results with ``kept`` and this run's settings; returns the CSV open for appending.

    The files derived from the earlier rows go first: they describe rows the CSV no longer holds alone.
    """
    for name in sweep.derived:
        with contextlib.suppress(FileNotFoundError):
            os.unlink(csv_path.parent / name)
    settings_file = settings_path(csv_path)
    # Without a settings file a resume refuses, so no crash point pairs rows with settings they were not made with.
    with contextlib.suppress(FileNotFoundError):
        os.unlink(settings_file)
    write_rows(csv_path, sweep.table, kept)
    replace_text(settings_file, sweep.settings)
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
            stream = run_dask(sweep, todo, connection.enter_context(dask_client(dask_scheduler)))
        else:
            stream = run_local(sweep, todo, min(workers, max(1, len(todo))))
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
