"""Monte Carlo study of the closed loop: per-seed runs, filter consistency (NEES), summaries and figures.

Seed s runs the scenario with ``sensor.noise_seed``, ``faults.seed`` and
``dispersion.seed`` all set to s, and with the filter's initial estimate drawn
from N(truth, P(t_0)) (``dispersion.initial_estimate_from_prior``), so every
random input of the run (measurement noise, dropout, navigation error,
initial-state dispersion, initial estimate, the truth's random walk) varies
with the seed while the magnitudes come from the scenario.  One seed is
reproduced on its own by :func:`seed_scenario` and ``run_closed_loop``.

NEES: for point j at t_i, e^T P^-1 e with e the estimate minus the truth and P
the posterior block the controller used.  If the filter is consistent each
term is chi-square with 3 degrees of freedom, and the mean of K seeds times a
points is chi-square with 3 K a degrees of freedom divided by K a: its
two-sided 95% band is [chi2_{0.025}(3Ka), chi2_{0.975}(3Ka)] / (K a).

The sweep over seeds runs on :mod:`drake_inspect.sweep` (local processes or
Dask, resume, a lock on the output directory); progress is reported through
callbacks.
"""

from __future__ import annotations

import copy
import dataclasses
import json
from collections.abc import Callable, Iterable
from pathlib import Path

import numpy as np

from drake_inspect.estimation.chi_square import chi_square_quantile
from drake_inspect.estimation.kalman import error_covariance_step, joseph_update, predict
from drake_inspect.files import lock_output_dir
from drake_inspect.mpc.safety import PlanSource
from drake_inspect.scenario import Scenario
from drake_inspect.sensing.model import MeasurementModel
from drake_inspect.sim.closed_loop import ClosedLoopRun, run_closed_loop
from drake_inspect.studies.rows import RowTable
from drake_inspect.studies.sweep import run_sweep
from drake_inspect.studies.workers import Sweep
from drake_inspect.validation import require_positive_int

#: Degrees of freedom of one point's NEES term (a 3-vector position error).
NEES_DOF = 3
#: Two-sided probability of the consistency band.
BAND_PROBABILITY = 0.95
#: runs.csv columns, in order: one row per seed; nees_per_step holds the seed's NEES, mean
#: over the points, at every t_i (space-separated), which nees.csv averages over the seeds;
#: expected_nees_per_step its expectation tr(P^-1 Sigma) for the truth the run simulates.
RUN_COLUMNS: dict[str, type] = {
    "seed": int,
    "total_delta_v_m_s": float,
    "time_to_within_1pct_of_r_min_s": float,
    "min_distance_at_samples_km": float,
    "min_distance_continuous_km": float,
    "samples_inside_r_min": int,
    **{f"steps_{source.word}": int for source in PlanSource},
    "final_covariance_trace_km2": float,
    "samples_lost": int,
    "non_finite_values": int,
    "nees_per_step": tuple[float, ...],
    "expected_nees_per_step": tuple[float, ...],
}
#: nees.csv columns, in order.
NEES_COLUMNS = ("t_s", "mean_nees", "lower_95", "upper_95")


def seed_scenario(scenario: Scenario, seed: int) -> Scenario:
    """The scenario of Monte Carlo seed ``seed``: every seed field set to it, the initial estimate drawn."""
    seeded = copy.deepcopy(scenario)
    seeded.sensor.noise_seed = int(seed)
    seeded.faults.seed = int(seed)
    seeded.dispersion.seed = int(seed)
    seeded.dispersion.initial_estimate_from_prior = True
    return seeded


def run_seed(scenario: Scenario, seed: int) -> dict:
    """One seed's closed loop, reduced to its runs.csv row (a dict with the keys of RUN_COLUMNS)."""
    run = run_closed_loop(seed_scenario(scenario, seed))
    summary = run.summary()
    reach = summary["time_to_within_1pct_of_r_min_s"]
    return {
        "seed": int(seed),
        "total_delta_v_m_s": summary["total_delta_v_m_s"],
        "time_to_within_1pct_of_r_min_s": float("nan") if reach is None else float(reach),
        "min_distance_at_samples_km": summary["min_distance_at_samples_km"],
        "min_distance_continuous_km": summary["min_distance_continuous_km"],
        "samples_inside_r_min": int(summary["samples_inside_r_min"]),
        **{f"steps_{word}": int(count) for word, count in summary["plan_source_counts"].items()},
        "final_covariance_trace_km2": summary["final_covariance_trace_km2"],
        "samples_lost": int(summary["samples_lost"]),
        "non_finite_values": int(summary["non_finite_values"]),
        "nees_per_step": tuple(float(v) for v in run.nees().mean(axis=1)),
        "expected_nees_per_step": tuple(float(v) for v in expected_nees(run).mean(axis=1)),
    }


def expected_nees(run: ClosedLoopRun) -> np.ndarray:
    """E[e^T P^-1 e] = tr(P^-1 Sigma) per step and point, (M, a), for the truth the run simulates.

    Sigma is the true error covariance of the filter's estimate: it starts at
    P(t_0) (the initial estimate is drawn from it) and follows the filter's own
    gains (recomputed from the logged P and V_j by the filter's kernels)
    applied to the truth's random walk q (``sensor.point_random_walk_km2``)
    instead of the filter's W.  With q = w it stays equal to P and the
    expectation is 3; with a rigid truth (q = 0) and W > 0 it is below 3: P is
    larger than the true error covariance, the filter conservative by design.
    NaN for a tumbling target, whose A_theta this recursion does not carry.
    """
    scenario = run.scenario
    w, q = scenario.estimator.process_noise_km2, scenario.sensor.point_random_walk_km2
    steps = len(run.times_s)
    blocks = run.covariance_km2.reshape(steps, -1, 3, 3)
    if MeasurementModel.from_scenario(scenario).target.tumbling:
        return np.full(blocks.shape[:2], np.nan)
    noise = run.noise_covariance_km2.reshape(steps, -1, 3, 3)
    sigma = blocks[0].copy()
    expected = np.empty(blocks.shape[:2])
    expected[0] = np.trace(np.linalg.solve(blocks[0], sigma), axis1=1, axis2=2)
    for i in range(1, steps):
        gain, _ = joseph_update(predict(blocks[i - 1], w), noise[i])
        gain = np.where(run.visible[i][:, None, None] == 1, gain, 0.0)
        sigma = error_covariance_step(sigma, gain, q, noise[i])
        expected[i] = np.trace(np.linalg.solve(blocks[i], sigma), axis1=1, axis2=2)
    return expected


#: How runs.csv rows are written and read back (the task key is the seed).
RUNS_TABLE = RowTable.of(RUN_COLUMNS, key="seed")


def nees_band(terms: int, probability: float = BAND_PROBABILITY) -> tuple[float, float]:
    """Two-sided band of the mean of ``terms`` independent chi-square(3) NEES terms: (lower, upper)."""
    require_positive_int("terms", terms)
    tail = 0.5 * (1.0 - probability)
    dof = NEES_DOF * terms
    return chi_square_quantile(tail, dof) / terms, chi_square_quantile(1.0 - tail, dof) / terms


@dataclasses.dataclass
class NeesTable:
    """Mean NEES over seeds and points at each t_i, with its 95% band (nees.csv)."""

    times_s: np.ndarray  # (M,) t_i, s
    mean_nees: np.ndarray  # (M,) mean over K seeds and a points of e^T P^-1 e
    expected_nees: np.ndarray  # (M,) its expectation for the simulated truth (3 where the filter's W is the truth's)
    lower_95: float  # lower edge of the band for the mean of K a terms
    upper_95: float  # upper edge
    seeds: int  # K
    points: int  # a

    def write_csv(self, path: str | Path) -> None:
        with open(path, "w") as stream:
            stream.write(",".join(NEES_COLUMNS) + "\n")
            for t, value in zip(self.times_s, self.mean_nees):
                stream.write(f"{float(t)!r},{float(value)!r},{float(self.lower_95)!r},{float(self.upper_95)!r}\n")


def nees_table(rows: list[dict], scenario: Scenario) -> NeesTable:
    """Averages the seeds' per-step NEES (each already the mean over the a points)."""
    if not rows:
        raise ValueError("nees_table needs at least one seed")
    per_seed = np.array([row["nees_per_step"] for row in rows])
    points = MeasurementModel.from_scenario(scenario).num_points
    lower, upper = nees_band(len(rows) * points)
    return NeesTable(
        times_s=scenario.time_step_s * np.arange(per_seed.shape[1]),
        mean_nees=per_seed.mean(axis=0),
        expected_nees=np.array([row["expected_nees_per_step"] for row in rows]).mean(axis=0),
        lower_95=lower,
        upper_95=upper,
        seeds=len(rows),
        points=points,
    )


def summarize(rows: list[dict], table: NeesTable) -> dict:
    """The study's numbers: NEES against its band after t_0, and the spread of the seeds' outcomes."""
    after = table.times_s > 0
    mean = table.mean_nees[after]
    inside = (mean >= table.lower_95) & (mean <= table.upper_95)

    def spread(column: str) -> dict:
        values = np.array([row[column] for row in rows], dtype=float)
        finite = values[np.isfinite(values)]
        if not finite.size:
            return {"count": 0}
        return {
            "count": int(finite.size),
            "mean": float(finite.mean()),
            "std": float(finite.std()),
            "min": float(finite.min()),
            "median": float(np.median(finite)),
            "p95": float(np.percentile(finite, 95)),
            "max": float(finite.max()),
        }

    return {
        "seeds": len(rows),
        "points": table.points,
        "nees_band_95": [table.lower_95, table.upper_95],
        "nees_steps_after_t0": int(after.sum()),
        "nees_share_inside_band": float(inside.mean()) if mean.size else float("nan"),
        "nees_steps_above_band": int(np.sum(mean > table.upper_95)),
        "nees_steps_below_band": int(np.sum(mean < table.lower_95)),
        "nees_max_over_upper": float((mean / table.upper_95).max()) if mean.size else float("nan"),
        "nees_median": float(np.median(mean)) if mean.size else float("nan"),
        "nees_at_t0": float(table.mean_nees[0]),
        "expected_nees_median": float(np.median(table.expected_nees[after])) if mean.size else float("nan"),
        "expected_nees_min": float(table.expected_nees[after].min()) if mean.size else float("nan"),
        # The measured mean minus its expectation, over the steps after t_0: sampling noise if the model holds.
        "nees_minus_expected_mean": float(np.mean(mean - table.expected_nees[after])) if mean.size else float("nan"),
        "total_delta_v_m_s": spread("total_delta_v_m_s"),
        "time_to_within_1pct_of_r_min_s": spread("time_to_within_1pct_of_r_min_s"),
        "seeds_never_within_1pct_of_r_min": int(
            sum(not np.isfinite(r["time_to_within_1pct_of_r_min_s"]) for r in rows)
        ),
        "min_distance_at_samples_km": spread("min_distance_at_samples_km"),
        "min_distance_continuous_km": spread("min_distance_continuous_km"),
        "seeds_inside_r_min": int(sum(row["samples_inside_r_min"] > 0 for row in rows)),
        "final_covariance_trace_km2": spread("final_covariance_trace_km2"),
        "plan_source_steps": {s.word: int(sum(row[f"steps_{s.word}"] for row in rows)) for s in PlanSource},
        "samples_lost": int(sum(row["samples_lost"] for row in rows)),
        "seeds_with_non_finite_values": int(sum(row["non_finite_values"] > 0 for row in rows)),
    }


@dataclasses.dataclass
class MonteCarloResult:
    """What :func:`run_monte_carlo` returns."""

    rows: list[dict]  # runs.csv, one per seed, in seed order
    nees: NeesTable  # nees.csv
    summary: dict  # see summarize
    paths: list[Path]  # runs.csv, nees.csv, summary.json


def check_seeds(scenario: Scenario, seeds: Iterable[int]) -> list[int]:
    """The seeds as a list, each one's scenario validated before any run starts."""
    seeds = [int(seed) for seed in seeds]
    if not seeds:
        raise ValueError("seeds must not be empty")
    if any(seed < 0 for seed in seeds) or len(set(seeds)) != len(seeds):
        raise ValueError("seeds must be distinct integers >= 0")
    for seed in seeds:
        seed_scenario(scenario, seed).validate()
    return seeds


def run_monte_carlo(
    scenario: Scenario,
    seeds: Iterable[int],
    output_dir: str | Path,
    workers: int | None = None,
    dask_scheduler: str | None = None,
    resume: bool = False,
    on_progress: Callable[[int, int], None] | None = None,
) -> MonteCarloResult:
    """Runs every seed (rows appended to runs.csv as they finish), then writes nees.csv and summary.json.

    The figures are :mod:`drake_inspect.viz.monte_carlo_figures`' (the script draws them).

    Args:
        scenario: the magnitudes (noise, faults, dispersion) every seed shares.
        seeds: distinct seeds >= 0.
        output_dir: runs.csv, its settings file, nees.csv, summary.json and the figures.
        workers: local processes (all cores if None); ignored with ``dask_scheduler``.
        dask_scheduler: address of a Dask distributed scheduler.
        resume: keep the seeds already in runs.csv (same settings) and run only the others.
        on_progress: called with (seeds done, seeds to run), first with (0, total).
    """
    scenario.validate()
    seeds = check_seeds(scenario, seeds)
    output_dir = Path(output_dir)
    sweep = Sweep(
        name="Monte Carlo",
        # Each worker's state is its copy of the scenario; run_seed(scenario, seed) is the evaluation.
        setup=copy.copy,
        setup_args=(scenario,),
        evaluate=run_seed,
        table=RUNS_TABLE,
        settings=json.dumps({"scenario": dataclasses.asdict(scenario)}, sort_keys=True),
    )
    # The lock covers the derived files too: a second run into the directory stops at once.
    with lock_output_dir(output_dir):
        rows = run_sweep(
            sweep,
            seeds,
            output_dir / "runs.csv",
            workers=workers,
            dask_scheduler=dask_scheduler,
            resume=resume,
            on_progress=on_progress,
        )
        table = nees_table(rows, scenario)
        summary = summarize(rows, table)
        paths = [output_dir / "runs.csv", output_dir / "nees.csv", output_dir / "summary.json"]
        table.write_csv(paths[1])
        paths[2].write_text(json.dumps({"scenario": dataclasses.asdict(scenario), **summary}, indent=2))
    return MonteCarloResult(rows=rows, nees=table, summary=summary, paths=paths)
