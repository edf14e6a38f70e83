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

Where the truth differs from the filter's model (a rigid target under the
filter's W > 0), e ~ N(0, Sigma) with Sigma the true error covariance, and a
term has mean tr(A) and variance 2 tr(A^2), A = P^-1 Sigma (:func:`nees_moments`).
The band about that expectation is the scaled chi-square c chi2(k) with the mean
and variance of the mean of the K a terms (c = v / (2 mu), k = 2 mu^2 / v;
exact where Sigma is a multiple of P, and then the band about 3 where Sigma = P).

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
from drake_inspect.files import lock_output_dir, staged_outputs, write_json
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
#: expected_nees_per_step its expectation tr(P^-1 Sigma) for the truth the run simulates and
#: nees_variance_per_step its variance (of the mean over the points: sum_j 2 tr(A_j^2) / a^2).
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
    "nees_variance_per_step": tuple[float, ...],
}
#: nees.csv columns, in order: the mean NEES, the band about 3 (a filter consistent with the truth) and,
#: per step, its expectation for the simulated truth with the band about that.
NEES_COLUMNS = ("t_s", "mean_nees", "lower_95", "upper_95", "expected_nees", "expected_lower_95", "expected_upper_95")
#: The study's files computed from runs.csv (written when it completes): summary, NEES table and figures.
FIGURE_FILES = ("nees.png", "distributions.png")
DERIVED_FILES = ("nees.csv", "summary.json", *FIGURE_FILES)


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
    expected, variance = nees_moments(run)
    points = expected.shape[1]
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
        "expected_nees_per_step": tuple(float(v) for v in expected.mean(axis=1)),
        "nees_variance_per_step": tuple(float(v) for v in variance.sum(axis=1) / points**2),
    }


def expected_nees(run: ClosedLoopRun) -> np.ndarray:
    """E[e^T P^-1 e] = tr(P^-1 Sigma) per step and point, (M, a): :func:`nees_moments`' first."""
    return nees_moments(run)[0]


def nees_moments(run: ClosedLoopRun) -> tuple[np.ndarray, np.ndarray]:
    """Mean tr(A) and variance 2 tr(A^2) of e^T P^-1 e, A = P^-1 Sigma, per step and point, (M, a) each,
    for the truth the run simulates (e ~ N(0, Sigma)).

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
        return np.full(blocks.shape[:2], np.nan), np.full(blocks.shape[:2], np.nan)
    noise = run.noise_covariance_km2.reshape(steps, -1, 3, 3)
    sigma = blocks[0].copy()
    expected, variance = np.empty(blocks.shape[:2]), np.empty(blocks.shape[:2])
    for i in range(steps):
        if i > 0:
            gain, _ = joseph_update(predict(blocks[i - 1], w), noise[i])
            gain = np.where(run.visible[i][:, None, None] == 1, gain, 0.0)
            sigma = error_covariance_step(sigma, gain, q, noise[i])
        ratio = np.linalg.solve(blocks[i], sigma)
        expected[i] = np.trace(ratio, axis1=1, axis2=2)
        variance[i] = 2.0 * np.einsum("jab,jba->j", ratio, ratio)
    return expected, variance


#: How runs.csv rows are written and read back (the task key is the seed).
RUNS_TABLE = RowTable.of(RUN_COLUMNS, key="seed")


def nees_band(terms: int, probability: float = BAND_PROBABILITY) -> tuple[float, float]:
    """Two-sided band of the mean of ``terms`` independent chi-square(3) NEES terms: (lower, upper)."""
    require_positive_int("terms", terms)
    tail = 0.5 * (1.0 - probability)
    dof = NEES_DOF * terms
    return chi_square_quantile(tail, dof) / terms, chi_square_quantile(1.0 - tail, dof) / terms


def moment_band(mean: float, variance: float, probability: float = BAND_PROBABILITY) -> tuple[float, float]:
    """Two-sided band of a statistic with this mean and variance, taken as c chi2(k): c = v / (2 mu),
    k = 2 mu^2 / v (the scaled chi-square with these two moments); (NaN, NaN) where either is not finite."""
    if not (np.isfinite(mean) and np.isfinite(variance) and mean > 0 and variance > 0):
        return float("nan"), float("nan")
    tail = 0.5 * (1.0 - probability)
    scale, dof = variance / (2.0 * mean), 2.0 * mean**2 / variance
    return scale * chi_square_quantile(tail, dof), scale * chi_square_quantile(1.0 - tail, dof)


@dataclasses.dataclass
class NeesTable:
    """Mean NEES over seeds and points at each t_i, with its 95% band (nees.csv)."""

    times_s: np.ndarray  # (M,) t_i, s
    mean_nees: np.ndarray  # (M,) mean over K seeds and a points of e^T P^-1 e
    expected_nees: np.ndarray  # (M,) its expectation for the simulated truth (3 where the filter's W is the truth's)
    lower_95: float  # lower edge of the band about 3 for the mean of K a terms
    upper_95: float  # upper edge
    seeds: int  # K
    points: int  # a
    # (M,) the band about expected_nees (moment_band of the mean's expectation and variance); NaN where unknown.
    expected_lower_95: np.ndarray = dataclasses.field(default_factory=lambda: np.zeros(0))
    expected_upper_95: np.ndarray = dataclasses.field(default_factory=lambda: np.zeros(0))

    def write_csv(self, path: str | Path) -> None:
        with open(path, "w") as stream:
            stream.write(",".join(NEES_COLUMNS) + "\n")
            for i, t in enumerate(self.times_s):
                values = (t, self.mean_nees[i], self.lower_95, self.upper_95, self.expected_nees[i])
                values += (self.expected_lower_95[i], self.expected_upper_95[i])
                stream.write(",".join(repr(float(v)) for v in values) + "\n")


def nees_table(rows: list[dict], scenario: Scenario) -> NeesTable:
    """Averages the seeds' per-step NEES (each already the mean over the a points)."""
    if not rows:
        raise ValueError("nees_table needs at least one seed")
    per_seed = np.array([row["nees_per_step"] for row in rows])
    points = MeasurementModel.from_scenario(scenario).num_points
    lower, upper = nees_band(len(rows) * points)
    expected = np.array([row["expected_nees_per_step"] for row in rows]).mean(axis=0)
    # The seeds are independent: the variance of their mean is the sum of theirs over K^2.
    variance = np.array([row["nees_variance_per_step"] for row in rows]).sum(axis=0) / len(rows) ** 2
    band = np.array([moment_band(m, v) for m, v in zip(expected, variance)]).reshape(-1, 2)
    return NeesTable(
        times_s=scenario.time_step_s * np.arange(per_seed.shape[1]),
        mean_nees=per_seed.mean(axis=0),
        expected_nees=expected,
        lower_95=lower,
        upper_95=upper,
        seeds=len(rows),
        points=points,
        expected_lower_95=band[:, 0],
        expected_upper_95=band[:, 1],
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
        # Against the band about the expectation for the simulated truth (null where it is unknown: tumbling).
        **_against_expected_band(mean, table.expected_lower_95[after], table.expected_upper_95[after]),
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


def _against_expected_band(mean: np.ndarray, lower: np.ndarray, upper: np.ndarray) -> dict:
    known = np.isfinite(lower) & np.isfinite(upper)
    if not known.any():
        return {"nees_share_inside_expected_band": None, "nees_steps_above_expected_band": None,
                "nees_steps_below_expected_band": None}  # fmt: skip
    mean, lower, upper = mean[known], lower[known], upper[known]
    return {
        "nees_share_inside_expected_band": float(np.mean((mean >= lower) & (mean <= upper))),
        "nees_steps_above_expected_band": int(np.sum(mean > upper)),
        "nees_steps_below_expected_band": int(np.sum(mean < lower)),
    }


@dataclasses.dataclass
class MonteCarloResult:
    """What :func:`run_monte_carlo` returns."""

    rows: list[dict]  # runs.csv, one per seed, in seed order
    nees: NeesTable  # nees.csv
    summary: dict  # see summarize
    paths: list[Path]  # runs.csv, nees.csv, summary.json, then the figures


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
    figures: Callable[[list[dict], NeesTable, Path], list[Path]] | None = None,
) -> MonteCarloResult:
    """Runs every seed (rows appended to runs.csv as they finish), then writes nees.csv, summary.json and the figures.

    The derived files (:data:`DERIVED_FILES`) are removed when the first new row replaces runs.csv and
    written, all together, once every seed is in (:func:`~drake_inspect.files.staged_outputs`): an
    interrupted run leaves runs.csv's finished rows and no summary of other rows beside them.

    Args:
        scenario: the magnitudes (noise, faults, dispersion) every seed shares.
        seeds: distinct seeds >= 0.
        output_dir: runs.csv, its settings file, nees.csv, summary.json and the figures.
        workers: local processes (all cores if None); ignored with ``dask_scheduler``.
        dask_scheduler: address of a Dask distributed scheduler.
        resume: keep the seeds already in runs.csv (same settings) and run only the others.
        on_progress: called with (seeds done, seeds to run), first with (0, total).
        figures: writes the figures (:data:`FIGURE_FILES`) of (rows, NEES table) into the directory it
            is given and returns their paths, e.g. :mod:`drake_inspect.viz.monte_carlo_figures`'; none if None.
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
        derived=DERIVED_FILES,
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
        with staged_outputs(output_dir, DERIVED_FILES) as staging:
            table.write_csv(staging / "nees.csv")
            write_json(staging / "summary.json", {"scenario": dataclasses.asdict(scenario), **summary})
            drawn = figures(rows, table, staging) if figures is not None else []
        paths = [output_dir / name for name in ("runs.csv", "nees.csv", "summary.json")]
        paths += [output_dir / path.name for path in drawn]
    return MonteCarloResult(rows=rows, nees=table, summary=summary, paths=paths)
