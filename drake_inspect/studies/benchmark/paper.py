"""The paper section: Table 1's scenario, the project's formulation against the literal transcription of eqs. 22-33.

One run, one machine, so every target is a ratio measured in the same run:

* the paper's closed loop, project formulation (Drake diagram, Simulator) and literal transcription (the
  reference loop: exact ZOH step + Kalman covariance step in numpy, the literal program deciding the
  thrust), each with SNOPT and IPOPT (:mod:`.loops`);
* J* of both formulations on the same (state, covariance) inputs: along each literal closed loop the
  project's program is solved at the states it visits, and the literal one (IPOPT) at the states of the
  project's SNOPT loop (:func:`~.loops.reference_accuracy`);
* warm (shifted plan) against cold (the paper's zero-thrust guess; an all-zero plan) starts of the
  project's program, replayed on the project's SNOPT closed loop (:mod:`.warm_start`);
* growth of the solve time with the horizon N (from the paper's x(t_0) and from station keeping) and with
  the number of points (:mod:`.growth`);
* the safety features: keep-out between samples (K = 4) and passive safety against the paper's
  samples-only problem (K = 0), and the cost of re-checking the fallback at every step (:mod:`.safety`).
"""

from __future__ import annotations

from collections.abc import Callable

from drake_inspect.scenario import Scenario
from drake_inspect.studies.benchmark.budget import SOLVERS, Budget
from drake_inspect.studies.benchmark.growth import horizon_growth, point_growth
from drake_inspect.studies.benchmark.loops import literal_closed_loop, project_closed_loop, reference_accuracy
from drake_inspect.studies.benchmark.programs import cut_to_steps
from drake_inspect.studies.benchmark.records import PaperSection
from drake_inspect.studies.benchmark.safety import safety_features
from drake_inspect.studies.benchmark.warm_start import warm_versus_cold


def paper_units(budget: Budget) -> int:
    """Progress units of :func:`paper_section`: each closed loop, replay, series and the safety runs."""
    return 2 * len(SOLVERS) + len(budget.warm_start_solvers) + 4


def paper_section(scenario: Scenario, budget: Budget, tick: Callable[[], None] = lambda: None) -> PaperSection:
    """Every part of the paper section on ``scenario`` (cut to ``budget.paper_steps``); ``tick()`` after each
    of :func:`paper_units`."""
    scenario = cut_to_steps(scenario, budget.paper_steps)
    project, runs = {}, {}
    for solver in SOLVERS:
        project[solver], runs[solver] = project_closed_loop(scenario, solver, budget.closed_loop_repeats)
        tick()
    literal = {}
    for solver in SOLVERS:
        literal[solver] = literal_closed_loop(scenario, solver, budget)
        tick()
    snopt_run = runs["snopt"]
    accuracy = reference_accuracy(scenario, snopt_run, budget)
    tick()
    warm = {}
    for solver in budget.warm_start_solvers:
        warm[solver] = warm_versus_cold(scenario, snopt_run, solver)
        tick()
    horizons = horizon_growth(scenario, snopt_run, budget)
    tick()
    points = point_growth(scenario, budget)
    tick()
    safety = safety_features(scenario, budget)
    tick()
    return PaperSection(
        steps=scenario.num_steps,
        min_distance_km=scenario.mpc.min_distance_km,
        project=project,
        literal=literal,
        speedup_project_snopt_vs_literal_ipopt=literal["ipopt"].solve.median_ms / project["snopt"].run.solve.median_ms,
        reference_accuracy=accuracy,
        warm_versus_cold=warm,
        horizon_growth=horizons,
        point_growth=points,
        safety=safety,
    )
