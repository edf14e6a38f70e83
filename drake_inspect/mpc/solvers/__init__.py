"""The NLP solvers behind one registry: a new solver is one module that defines ``BACKEND`` and one line here.

Loading this package imports no solver (the modules are imported on first use), so reading a scenario
file does not import ``pydrake.solvers``.
"""

from __future__ import annotations

import importlib
import logging
from typing import TYPE_CHECKING

from drake_inspect.validation import require_choice

if TYPE_CHECKING:
    from drake_inspect.mpc.solvers.base import SolverBackend

#: mpc.solver -> the module that defines its BACKEND (the --solver choices of every script).
REGISTRY = {
    "snopt": "drake_inspect.mpc.solvers.snopt",
    "ipopt": "drake_inspect.mpc.solvers.ipopt",
}
SOLVERS = tuple(REGISTRY)
#: Where a solver is missing from this Drake build, the one used instead.
FALLBACK = {"snopt": "ipopt"}

_log = logging.getLogger("drake_inspect")
_warned_missing: set[str] = set()


def backend(name: str) -> SolverBackend:
    """The backend of solver ``name`` (a key of :data:`REGISTRY`)."""
    require_choice("mpc.solver", name, SOLVERS)
    return importlib.import_module(REGISTRY[name]).BACKEND


def resolve_solver(name: str) -> str:
    """The solver that will run for ``name``: its fallback where it is missing from this Drake build (said once)."""
    require_choice("mpc.solver", name, SOLVERS)
    if name in FALLBACK and not backend(name).available():
        replacement = FALLBACK[name]
        if name not in _warned_missing:
            _log.warning("%s is not available in this Drake build; using %s instead", name.upper(), replacement.upper())
            _warned_missing.add(name)
        return replacement
    return name
