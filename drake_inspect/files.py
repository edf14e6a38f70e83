"""Files a run writes: atomic replacement, and an output directory locked for one run at a time."""

from __future__ import annotations

import contextlib
import fcntl
import io
import os
import sys
from collections.abc import Callable, Iterator
from pathlib import Path

#: The lock file :func:`lock_output_dir` keeps in a locked directory; it holds the holder's pid.
LOCK_FILE = "drake_inspect.lock"


def replace_file(path: Path, write: Callable[[io.TextIOBase], None]) -> None:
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
