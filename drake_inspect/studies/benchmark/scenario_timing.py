"""The closed loop of any scenario, timed per solver (the benchmark's ``--scenario FILE``)."""

from __future__ import annotations

from collections.abc import Callable, Sequence

from drake_inspect.scenario import Scenario
from drake_inspect.sim.closed_loop import run_closed_loop
from drake_inspect.studies.benchmark.programs import with_mpc
from drake_inspect.studies.benchmark.records import ClosedLoopTiming, ScenarioTiming


def time_scenario(
    scenario: Scenario,
    solvers: Sequence[str],
    path: str = "",
    on_progress: Callable[[int, int], None] | None = None,
) -> ScenarioTiming:
    """The Drake diagram of ``scenario`` (as given: duration, faults, dispersion) once with each of ``solvers``.

    Args:
        scenario: what to run.
        solvers: mpc.solver names (keys of :data:`~drake_inspect.mpc.solvers.REGISTRY`).
        path: where the scenario came from, for the record.
        on_progress: called with (steps simulated, steps of all the runs), first with (0, total).
    """
    scenario.validate()
    steps = scenario.num_steps
    total = steps * len(solvers)
    if on_progress is not None:
        on_progress(0, total)
    loops = {}
    for n, solver in enumerate(solvers):
        monitor = None
        if on_progress is not None:

            def monitor(time_s: float, done: int = n * steps) -> None:
                on_progress(done + scenario.steps_simulated(time_s), total)

        loops[solver] = ClosedLoopTiming.of(run_closed_loop(with_mpc(scenario, solver), monitor))
        if on_progress is not None:
            on_progress((n + 1) * steps, total)
    return ScenarioTiming(path=str(path), duration_s=scenario.duration_s, steps=steps, loops=loops)
