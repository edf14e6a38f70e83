"""The Monte Carlo study's figures: nees.png (mean NEES against its band) and distributions.png."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from drake_inspect.scenario import Scenario
from drake_inspect.studies.monte_carlo import FIGURE_FILES, NEES_DOF, NeesTable


def histogram_bins(values: np.ndarray, bins: int, log: bool) -> np.ndarray:
    """``bins`` + 1 edges holding every one of ``values`` (finite, non-empty; positive if ``log``), geometric if
    ``log``.  Values that all agree get bins over +-5% about them: a range of zero width holds none."""
    low, high = float(values.min()), float(values.max())
    if not high > low:
        if log:
            low, high = low / 1.05, high * 1.05
        else:
            pad = 0.05 * abs(low) or 1.0
            low, high = low - pad, high + pad
    edges = np.geomspace(low, high, bins + 1) if log else np.linspace(low, high, bins + 1)
    # The ends at the extremes at least (geomspace's exp(log(x)) can land beside them).
    edges[0], edges[-1] = min(edges[0], values.min()), max(edges[-1], values.max())
    return edges


def write_monte_carlo_figures(rows: list[dict], table: NeesTable, output_dir: str | Path, scenario: Scenario):
    """nees.png (mean NEES over time with the band about 3 and the band about its expectation for the simulated
    truth, log y) and distributions.png (delta-v, min distance, final trace); returns their paths."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.ticker import ScalarFormatter

    output_dir = Path(output_dir)
    paths = []
    fig, ax = plt.subplots(figsize=(7.5, 4.2))
    ax.fill_between(
        table.times_s,
        table.lower_95,
        table.upper_95,
        color="C2",
        alpha=0.25,
        label=f"95% band, {table.seeds} seeds x {table.points} points",
    )
    ax.axhline(NEES_DOF, color="C2", lw=0.8, ls="--", label="3: consistent filter")
    if np.isfinite(table.expected_lower_95).any():
        ax.fill_between(
            table.times_s, table.expected_lower_95, table.expected_upper_95, color="C1", alpha=0.25,
            label="95% band about the expectation",
        )  # fmt: skip
    ax.semilogy(table.times_s, table.expected_nees, color="C1", lw=1.2, ls="--", label="expected for this truth")
    ax.semilogy(table.times_s, table.mean_nees, color="C0", lw=1.4, marker=".", ms=3, label="mean NEES")
    ax.set(xlabel="time [s]", ylabel="mean NEES e$^T$P$^{-1}$e [-]", title="Filter consistency over the Monte Carlo")
    ax.grid(True, which="both", alpha=0.3)
    # Plain numbers on the log axis: the values span less than a decade.
    ax.yaxis.set_major_formatter(ScalarFormatter())
    ax.yaxis.set_minor_formatter(ScalarFormatter())
    ax.legend(fontsize=8)
    fig.tight_layout()
    paths.append(output_dir / FIGURE_FILES[0])
    fig.savefig(paths[-1], dpi=110)
    plt.close(fig)

    r_min_m = 1e3 * scenario.mpc.min_distance_km
    panels = [
        ("total_delta_v_m_s", 1.0, "total delta-v [m/s]", None),
        ("min_distance_at_samples_km", 1e3, "min distance at samples [m]", r_min_m),
        ("min_distance_continuous_km", 1e3, "min distance between samples [m]", r_min_m),
        (
            "final_covariance_trace_km2",
            1.0,
            "final covariance trace [km$^2$]",
            scenario.mpc.terminal_covariance_trace_km2,
        ),
    ]
    fig, axes = plt.subplots(1, len(panels), figsize=(14, 3.6))
    for ax, (column, scale, label, bound) in zip(axes, panels):
        values = scale * np.array([row[column] for row in rows], dtype=float)
        values = values[np.isfinite(values)]
        if values.size:
            # Traces spread over decades where samples are lost at the end: log bins.
            log = column == "final_covariance_trace_km2" and values.min() > 0
            ax.hist(values, bins=histogram_bins(values, min(30, max(5, len(rows) // 3)), log), color="C0", alpha=0.8)
            if log:
                ax.set_xscale("log")
        if bound is not None:
            ax.axvline(bound, color="C3", ls="--", label="r_min" if scale == 1e3 else "Gamma_f")
            ax.legend(fontsize=8)
        ax.set(xlabel=label, ylabel="seeds")
        ax.grid(True, alpha=0.3)
    fig.suptitle(f"Outcomes of {len(rows)} seeds")
    fig.tight_layout()
    paths.append(output_dir / FIGURE_FILES[1])
    fig.savefig(paths[-1], dpi=110)
    plt.close(fig)
    return paths
