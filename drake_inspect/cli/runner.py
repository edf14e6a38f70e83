"""What the sims' command lines share: input errors, the output directory, interruption.

Exit codes of every sim: 0 done; 2 an input error (one line on stderr: a bad flag, scenario file or
output directory, or an output directory in use; nothing is created on disk before the input is
valid); 3 (sims/inspection_diagram.py) an unsafe run (ClosedLoopRun.safety_failures; every output
written, then one line on stderr); 4 a sweep's worker process died abruptly (one line on stderr naming
the task; the finished rows are kept, --resume computes the rest); 5 (sims/inspection_diagram.py) a
safe run that missed the inspection (ClosedLoopRun.inspection_failures: points never seen, or the
final covariance trace far above the terminal bound; every output written, then one line on stderr;
3 wins where both hold); 130 interrupted by Ctrl-C (SIGINT), 143 stopped by SIGTERM (handled like
Ctrl-C, also inside a solver's Python cost: drake_inspect.interrupts; the run stops cleanly and
keeps what it has written).
"""

from __future__ import annotations

import argparse
import contextlib
import os
import signal
import sys
import threading
from collections.abc import Callable, Iterator
from pathlib import Path

from drake_inspect.interrupts import Terminated, interrupt_exit_code
from drake_inspect.mpc.solvers import SOLVERS
from drake_inspect.studies.workers import WorkerDiedError

#: An input error (a ValueError): a bad flag, scenario field or output directory.
INPUT_ERROR_EXIT_CODE = 2
#: sims/inspection_diagram.py: the run was unsafe (ClosedLoopRun.safety_failures).
UNSAFE_EXIT_CODE = 3
#: A sweep's worker process died abruptly (sweep.WorkerDiedError).
WORKER_DIED_EXIT_CODE = 4
#: sims/inspection_diagram.py: a safe run that missed the inspection (ClosedLoopRun.inspection_failures).
INSPECTION_MISSED_EXIT_CODE = 5


class OneLineErrorParser(argparse.ArgumentParser):
    """An ArgumentParser whose errors are ValueErrors, so a CLI reports every input error alike.

    The sims catch ValueError and print one line on stderr with exit code 2,
    for a bad flag as for a bad scenario field.
    """

    def error(self, message: str):
        raise ValueError(message)


@contextlib.contextmanager
def sigterm_as_interrupt() -> Iterator[None]:
    """Within the block, the first SIGTERM raises Terminated; a second one kills at once."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return

    def stop(signum: int, frame) -> None:
        signal.signal(signal.SIGTERM, signal.SIG_DFL)
        raise Terminated(signum)

    previous = signal.signal(signal.SIGTERM, stop)
    try:
        yield
    finally:
        signal.signal(signal.SIGTERM, previous)


def add_solver_argument(parser: argparse.ArgumentParser) -> None:
    """--solver NAME, its choices the solver registry's (drake_inspect.mpc.solvers.SOLVERS)."""
    parser.add_argument("--solver", choices=SOLVERS, help="override the scenario's solver")


def add_duration_arguments(parser: argparse.ArgumentParser, what: str = "simulated time") -> None:
    """--duration SECONDS | --orbits K, read back by :func:`duration_from_args`."""
    length = parser.add_mutually_exclusive_group()
    length.add_argument("--duration", type=float, metavar="SECONDS", help=f"{what} [s]")
    length.add_argument("--orbits", type=float, metavar="K", help=f"{what} in orbital periods")


def add_sweep_arguments(parser: argparse.ArgumentParser, default_output_dir: str, what: str) -> None:
    """A sweep's flags: --workers W | --dask-scheduler ADDRESS, --resume, --output-dir DIR, --no-plots."""
    where = parser.add_mutually_exclusive_group()
    where.add_argument("--workers", type=int, metavar="W", help="local worker processes (default: all cores)")
    where.add_argument("--dask-scheduler", metavar="ADDRESS", help="run on this Dask distributed scheduler")
    parser.add_argument("--resume", action="store_true", help=f"keep the {what} of an interrupted run in DIR")
    parser.add_argument("--output-dir", type=Path, default=Path(default_output_dir), metavar="DIR")
    parser.add_argument("--no-plots", action="store_true", help="skip the figures")


def duration_from_args(args: argparse.Namespace, orbital_period_s: float) -> float | None:
    """t_f in s from --duration or --orbits (None: the scenario's own); raises ValueError for K <= 0."""
    if args.orbits is None:
        return args.duration
    if not args.orbits > 0:
        raise ValueError(f"--orbits must be > 0, got {args.orbits}")
    return args.orbits * orbital_period_s


def require_output_dir(path: str | Path) -> Path:
    """Checks, before any long work and without creating anything, that ``path`` can be created and written.

    ``path`` itself if it exists, else its nearest existing ancestor, must be a directory this process
    (its effective ids) may write and enter; the run creates the directory once its input is valid.
    Raises ValueError (one line) for a file in the way, a missing permission or a read-only file system.
    """
    path = Path(path)
    if path.exists() and not path.is_dir():
        raise ValueError(f"output directory {str(path)!r} is not a directory (a file is in the way)")
    existing = path.absolute()
    while not existing.exists():
        existing = existing.parent
    if not existing.is_dir():
        reason = "Not a directory"
    elif not os.access(existing, os.W_OK | os.X_OK, effective_ids=os.access in os.supports_effective_ids):
        # access(2) answers EROFS on a read-only file system and EACCES without permission.
        reason = "Read-only file system" if _read_only(existing) else "Permission denied"
    else:
        return path
    raise ValueError(f"output directory {str(path)!r} cannot be created or written: {reason}")


def _read_only(directory: Path) -> bool:
    return bool(os.statvfs(directory).f_flag & os.ST_RDONLY)


def run_main(
    parser: argparse.ArgumentParser,
    argv: list[str] | None,
    run: Callable[[argparse.Namespace], int],
    interrupted: Callable[[argparse.Namespace], str] | None = None,
) -> int:
    """Parses ``argv`` and runs a sim, turning its failures into the exit codes above.

    An ``output_dir`` argument is checked (require_output_dir, which creates nothing) before ``run``
    starts, so an unusable directory fails at once rather than after the run.

    Args:
        parser: the sim's parser (a OneLineErrorParser).
        argv: the arguments; sys.argv[1:] if None.
        run: runs with the parsed arguments and writes the outputs; returns the exit code.
        interrupted: the line printed on stderr when the run is interrupted,
            e.g. where the rows so far are; "interrupted" if None.
    """
    args = None
    with sigterm_as_interrupt():
        try:
            args = parser.parse_args(argv)
            if getattr(args, "output_dir", None) is not None:
                require_output_dir(args.output_dir)
            return run(args)
        except ValueError as error:
            print("error: " + " ".join(str(error).split()), file=sys.stderr)
            return INPUT_ERROR_EXIT_CODE
        except WorkerDiedError as error:
            print("error: " + " ".join(str(error).split()), file=sys.stderr)
            return WORKER_DIED_EXIT_CODE
        except KeyboardInterrupt as error:
            print("interrupted" if args is None or interrupted is None else interrupted(args), file=sys.stderr)
            return interrupt_exit_code(error)
