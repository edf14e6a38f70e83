"""Files a run writes: atomic replacement, strict JSON, an output directory locked for one run at a time,
and outputs staged in a fresh directory and moved into place when complete."""

from __future__ import annotations

import contextlib
import fcntl
import io
import json
import math
import os
import shutil
import sys
import tempfile
from collections.abc import Callable, Iterable, Iterator
from pathlib import Path
from typing import Any

from drake_inspect.interrupts import deferred_interrupts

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


def strict_json_value(value: Any) -> Any:
    """``value`` with every NaN or infinite float as None and numpy numbers and arrays as Python ones
    (dicts, lists and tuples walked), so that it serializes as strict JSON (RFC 8259 has no NaN)."""
    if isinstance(value, dict):
        return {key: strict_json_value(item) for key, item in value.items()}
    if isinstance(value, list | tuple):
        return [strict_json_value(item) for item in value]
    if hasattr(value, "tolist"):  # numpy scalars and arrays
        return strict_json_value(value.tolist())
    if isinstance(value, float) and not math.isfinite(value):
        return None
    return value


def replace_text(path: str | Path, text: str) -> None:
    """Writes ``text`` to ``path`` atomically (:func:`replace_file`)."""
    replace_file(Path(path), lambda stream: stream.write(text))


def write_json(path: Path, value: Any) -> None:
    """Writes ``value`` as strict JSON (NaN and inf as null, :func:`strict_json_value`), atomically."""
    replace_text(path, json.dumps(strict_json_value(value), indent=2, allow_nan=False) + "\n")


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


#: The prefix of the fresh directory :func:`staged_outputs` writes into, inside the output directory.
STAGING_PREFIX = ".incomplete-"


@contextlib.contextmanager
def staged_outputs(directory: str | Path, owned: Iterable[str]) -> Iterator[Path]:
    """Locks ``directory`` (created if missing) and yields a fresh, empty directory inside it; when the
    block ends normally, its files are moved into ``directory``.

    ``owned`` names every file a run of this kind may write.  At the move, the owned files this run did
    not write are removed, so ``directory`` never mixes a finished run's files with an earlier run's
    (an earlier run's figures beside a run without figures); ``summary.json`` is removed first and
    moved last, so even a kill during the move (the one window, a few renames long, in which the files
    are a mix; interrupts wait for its end) leaves no summary describing the files beside it.  If the
    block raises (an interrupt, an error), the fresh directory is deleted and ``directory`` keeps the
    earlier run's files unchanged.  A fresh directory a killed run left behind is deleted on entry.
    """
    owned = set(owned)
    with lock_output_dir(directory) as locked:
        for leftover in locked.glob(STAGING_PREFIX + "*"):
            shutil.rmtree(leftover, ignore_errors=True)
        staging = Path(tempfile.mkdtemp(prefix=STAGING_PREFIX, dir=locked))
        try:
            yield staging
            written = {path.name for path in staging.iterdir()}
            unknown = written - owned
            if unknown:
                raise RuntimeError(f"staged_outputs: files not in the owned list: {sorted(unknown)}")
            with deferred_interrupts():
                last = [name for name in ("summary.json",) if name in owned]
                for name in last + sorted(owned - written - set(last)):
                    with contextlib.suppress(FileNotFoundError):
                        os.unlink(locked / name)
                for name in sorted(written - set(last)) + [name for name in last if name in written]:
                    os.replace(staging / name, locked / name)
        finally:
            shutil.rmtree(staging, ignore_errors=True)
