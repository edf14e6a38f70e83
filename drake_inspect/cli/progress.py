"""A dependency-free progress bar on stderr."""

from __future__ import annotations

import sys
import time


class ProgressBar:
    """Redraws one stderr line on a terminal; elsewhere prints only the final line.

    Args:
        total: units of work expected.
        label: what is being counted.
    """

    def __init__(self, total: int, label: str, stream=None):
        self.total = max(int(total), 1)
        self.label = label
        self.done = 0
        self._stream = stream if stream is not None else sys.stderr
        self._interactive = getattr(self._stream, "isatty", lambda: False)()
        self._start = time.perf_counter()
        self._closed = False

    def update(self, count: int = 1) -> None:
        self.done = min(self.total, self.done + count)
        if self._interactive:
            self._stream.write("\r" + self._line())
            self._stream.flush()

    def _line(self) -> str:
        fraction = self.done / self.total
        elapsed = time.perf_counter() - self._start
        remaining = elapsed / fraction - elapsed if fraction > 0 else float("nan")
        bar = "#" * int(30 * fraction)
        return f"{self.label}: [{bar:<30}] {self.done}/{self.total} {elapsed:6.1f} s elapsed, ~{remaining:5.1f} s left"

    def close(self) -> None:
        if self._closed:
            return
        self._closed = True
        self._stream.write(("\r" if self._interactive else "") + self._line() + "\n")
        self._stream.flush()


class CountProgress:
    """An ``on_progress(done, total)`` callback that draws a :class:`ProgressBar`: the scripts' one
    adapter from a library's progress reports to the terminal.

    The bar is made at the first report and drawn from the first unit done, and :meth:`close`
    prints its final line only if a unit was done: a run that fails or is stopped before
    (an unreachable scheduler, a bad input) prints its one error line alone.

    Args:
        label: what is being counted.
        stream: where the bar goes (stderr by default).
    """

    def __init__(self, label: str, stream=None):
        self.label = label
        self._stream = stream
        self.bar: ProgressBar | None = None

    def __call__(self, done: int, total: int) -> None:
        if self.bar is None:
            if total <= 0:
                return
            self.bar = ProgressBar(total, self.label, self._stream)
        if done > self.bar.done:
            self.bar.update(done - self.bar.done)

    def close(self) -> None:
        if self.bar is not None and self.bar.done:
            self.bar.close()

    def __enter__(self) -> CountProgress:
        return self

    def __exit__(self, *exc_info) -> None:
        self.close()
