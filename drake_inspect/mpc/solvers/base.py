"""What every solver backend provides, and the parts they share: the status map and the print file."""

from __future__ import annotations

import dataclasses
import os
import re
from collections.abc import Callable

from pydrake.solvers import SolutionResult, SolverOptions

from drake_inspect.mpc.params import SolverParams
from drake_inspect.mpc.solution import SolverStatus


def map_solution_result(result: SolutionResult) -> SolverStatus:
    """Drake's SolutionResult -> the fmincon-numbered SolverStatus."""
    if result == SolutionResult.kSolutionFound:
        return SolverStatus.CONVERGED
    if result == SolutionResult.kIterationLimit:
        return SolverStatus.ITERATION_LIMIT
    if result in (SolutionResult.kInfeasibleConstraints, SolutionResult.kInfeasibleOrUnbounded):
        return SolverStatus.INFEASIBLE
    if result in (SolutionResult.kUnbounded, SolutionResult.kDualInfeasible):
        return SolverStatus.UNBOUNDED
    return SolverStatus.FAILED


@dataclasses.dataclass(frozen=True)
class ProgramHints:
    """What a backend may tune its options to: the program's size and kind."""

    num_variables: int
    # The full-block program (covariance by HorizonCovariance, no covariance variables).
    full_blocks: bool = False
    # The thrust bound is a decision variable (the mesh's minimum-thrust objective).
    free_thrust_bound: bool = False
    # Where the objective is left unscaled (the literal transcription): its natural unit's inverse, 1 / (S Gamma_f).
    objective_scale: float | None = None


@dataclasses.dataclass(frozen=True)
class SolverBackend:
    """One NLP solver: its Drake wrapper, Table 1's options and how its iteration count is read."""

    name: str
    make: Callable[[], object]  # -> a Drake SolverInterface
    options: Callable[[SolverParams, str, ProgramHints], SolverOptions]  # (params, print file, hints)
    # The print file's line that holds a solve's iteration count (neither solver's details report it).
    iteration_pattern: bytes
    # SNOPT appends to its print file; IPOPT rewrites it every solve.
    appends_print_file: bool

    def available(self) -> bool:
        solver = self.make()
        return solver.available() and solver.enabled()


class SolverPrintFile:
    """The solver's print file, where each solve's iteration count is read.

    A backend that appends (SNOPT) is read from where the last read ended
    (removing the file per solve cost ~70 us a step); the file is restarted
    once it passes a megabyte.  One that rewrites the file every solve
    (IPOPT) has it removed after each read: a solve that wrote nothing then
    reads as -1, not as the previous solve's count.
    """

    _MAX_BYTES = 1 << 20

    def __init__(self, path: str, backend: SolverBackend):
        self.path = path
        self._appends = backend.appends_print_file
        self._pattern = re.compile(backend.iteration_pattern)
        self._stream = None

    def read_iterations(self) -> int:
        """Major (SNOPT) or outer (IPOPT) iterations of the solve since the last call; -1 if unknown."""
        try:
            if self._appends:
                # Kept open between solves: SNOPT's appends show up on this handle (~30 us a solve saved).
                if self._stream is None:
                    self._stream = open(self.path, "rb")
                text = self._stream.read()
                if self._stream.tell() > self._MAX_BYTES:
                    self._restart()
            else:
                with open(self.path, "rb") as stream:
                    text = stream.read()
                os.remove(self.path)
        except OSError:
            return -1
        found = self._pattern.findall(text)
        return int(found[-1]) if found else -1

    def _restart(self) -> None:
        self._stream.close()
        self._stream = None
        os.remove(self.path)

    def __del__(self) -> None:
        if getattr(self, "_stream", None) is not None:
            self._stream.close()
