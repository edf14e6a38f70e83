"""The propellant trade study's figure: delta-v per orbit against the largest per-point trace."""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

from drake_inspect.studies.trade_study import FIGURE_FILES, TradeRow, pareto_front  # noqa: E402
from drake_inspect.viz.figure_style import save  # noqa: E402


def write_trade_figures(rows: list[TradeRow], summary: dict, output_dir: str | Path) -> list[Path]:
    """propellant_pareto.png: every (R, S) run, its Pareto front and the shipped weights; returns its path.

    Each run sits at its second half's mean largest per-point trace (the front's measure), a grey tick joining
    it to its last step's, which swings with the phase at which the run stops.
    """
    path = Path(output_dir) / FIGURE_FILES[0]
    shipped = tuple(summary["shipped_weights"])
    fig, ax = plt.subplots(figsize=(7.5, 5))
    front = pareto_front(rows)
    for index, row in enumerate(rows):
        ax.plot(
            [row.late_max_point_trace_mean_km2, row.max_final_point_trace_km2], [row.delta_v_per_orbit_m_s] * 2,
            color="0.6", lw=0.8, marker="|", markevery=[1], ms=8, label="last step's trace" if index == 0 else None,
        )  # fmt: skip
    ax.plot(
        [row.late_max_point_trace_mean_km2 for row in front], [row.delta_v_per_orbit_m_s for row in front],
        color="C0", lw=1, ls="--", label="Pareto front (safe runs)",
    )  # fmt: skip
    for label, marker, color, chosen in (
        ("done (exit 0)", "o", "C0", lambda row: not row.unsafe and not row.inspection_missed),
        ("inspection missed (exit 5)", "s", "C1", lambda row: not row.unsafe and row.inspection_missed),
        ("unsafe (exit 3)", "x", "C3", lambda row: row.unsafe),
    ):
        picked = [row for row in rows if chosen(row)]
        if picked:
            ax.scatter(
                [row.late_max_point_trace_mean_km2 for row in picked], [row.delta_v_per_orbit_m_s for row in picked],
                marker=marker, color=color, s=36, label=label, zorder=3,
            )  # fmt: skip
    several_s = len({row.covariance_weight_per_km2 for row in rows}) > 1
    for row in rows:
        label = f"R={row.control_weight_per_kN2:g}" + (f", S={row.covariance_weight_per_km2:g}" if several_s else "")
        point = (row.late_max_point_trace_mean_km2, row.delta_v_per_orbit_m_s)
        ax.annotate(label, point, textcoords="offset points", xytext=(5, 4), fontsize=7)
    base = [row for row in rows if row.weights == shipped]
    if base:
        ax.scatter(
            [base[0].late_max_point_trace_mean_km2], [base[0].delta_v_per_orbit_m_s], marker="*", s=260,
            facecolor="none", edgecolor="k", lw=1.2, zorder=4, label=f"shipped: R={shipped[0]:g}, S={shipped[1]:g}",
        )  # fmt: skip
    gamma_f = summary["scenario"]["mpc"]["terminal_covariance_trace_km2"]
    ax.axvline(gamma_f, color="k", ls=":", lw=0.8, label="Gamma_f (the bound on the sum over points)")
    ax.set_xscale("log")
    top = max([row.delta_v_per_orbit_m_s for row in rows] + [1.0])
    ax.set_ylim(0, 1.08 * top)
    ax.set(
        xlabel="largest per-point trace max_j tr P_j, mean over the run's second half [km^2]",
        ylabel="delta-v per orbit [m/s]",
        title=f"Propellant against inspection: {summary['scenario_name']}, {summary['duration_orbits']:g} orbit(s)",
    )
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(fontsize=7, loc="best")
    save(fig, path)
    return [path]
