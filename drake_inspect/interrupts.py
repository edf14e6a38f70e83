"""Ctrl-C and SIGTERM held back while Drake runs the project's Python callbacks, raised at safe points.

A KeyboardInterrupt raised inside a Python cost or constraint that Drake's solver wrapper is
evaluating does not reach the caller as itself: the wrapper catches it and throws
``RuntimeError: Exception while evaluating SNOPT costs and constraints`` once the solve stops, so an
interrupted geometry run would end with a traceback.  Within :func:`deferred_interrupts`, SIGINT and
SIGTERM only record themselves; :func:`raise_pending_interrupt`, called at the safe points (between
two simulator steps, between two sweep tasks run in the caller's process, at the block's end), then
runs the handler the signal had before, which raises there: ``KeyboardInterrupt`` for Python's default
SIGINT handler, :class:`Terminated` for the sims' SIGTERM handler.  The delay is at most one MPC step
(its solves).  A second signal of the same kind while one is held ends the process at once, by that
signal (the default action), as a user who insists expects.

Only a signal with a Python handler is held back (one ignored or left to its default action stays so),
and only in the main thread, where Python runs signal handlers.
"""

from __future__ import annotations

import contextlib
import os
import signal
import threading
from collections.abc import Callable, Iterator

#: The signals held back.
SIGNALS = (signal.SIGINT, signal.SIGTERM)


class Terminated(KeyboardInterrupt):
    """SIGTERM, raised where Ctrl-C raises KeyboardInterrupt so that both stop a run the same way."""

    def __init__(self, signum: int):
        super().__init__(f"signal {signum}")
        self.signum = signum


def interrupt_exit_code(error: KeyboardInterrupt) -> int:
    """128 + the signal number: 130 for Ctrl-C, 143 for SIGTERM."""
    return 128 + getattr(error, "signum", signal.SIGINT)


# The held signal (signum, the handler it had), and how deep the deferred blocks are nested, this process.
_pending: list[tuple[int, Callable]] = []
_depth = 0


def raise_pending_interrupt() -> None:
    """Runs the handler of a held signal (which raises), if one is held; else returns."""
    if _pending:
        signum, handler = _pending.pop()
        _pending.clear()
        handler(signum, None)


@contextlib.contextmanager
def deferred_interrupts() -> Iterator[None]:
    """Within the block SIGINT and SIGTERM are held until :func:`raise_pending_interrupt` (see the module).

    Re-entrant; outside the main thread the block changes nothing.  A signal held at the end of the
    outermost block is raised there.
    """
    global _depth
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    previous, holders = {}, {}
    if _depth == 0:
        for signum in SIGNALS:
            handler = signal.getsignal(signum)
            if callable(handler):
                previous[signum], holders[signum] = handler, _holder(handler)
                signal.signal(signum, holders[signum])
    _depth += 1
    try:
        yield
    finally:
        _depth -= 1
        if _depth == 0:
            for signum, handler in previous.items():
                # Unless the held handler, run meanwhile, chose another (the sims' SIGTERM one: the default).
                if signal.getsignal(signum) is holders[signum]:
                    signal.signal(signum, handler)
            # Also over an exception leaving the block: the interrupt is what the user asked for.
            raise_pending_interrupt()


def _holder(handler: Callable) -> Callable:
    def hold(signum: int, frame) -> None:
        if any(held == signum for held, _ in _pending):
            # The second of its kind: the default action, now (for both signals, the end of the process).
            signal.signal(signum, signal.SIG_DFL)
            os.kill(os.getpid(), signum)
            return
        _pending.append((signum, handler))

    return hold
