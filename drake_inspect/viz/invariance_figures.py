"""The invariance study's figure: every sampled state's closest and farthest point over its coast."""

from __future__ import annotations

from pathlib import Path

from drake_inspect.studies.invariance import InvarianceResult
from drake_inspect.viz.figure_style import plt, save


def write_invariance_figure(result: InvarianceResult, path: str | Path) -> Path:
    """Scatter of (least |r|, largest |r|) over each state's dense coast, the shell's bounds shaded outside."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig, ax = plt.subplots(figsize=(6.4, 4.8))
    ax.set_xscale("log")
    ax.set_yscale("log")
    low = 0.5 * result.inner_km
    high = 2.0 * result.outer_km
    ax.axvspan(low, result.inner_km, color="tab:red", alpha=0.15, label="inside r_min + delta_r (forbidden)")
    outer = "beyond the outer radius, min(r_max, the covariance reach) (forbidden)"
    ax.axhspan(result.outer_km, high, color="tab:orange", alpha=0.15, label=outer)
    ax.scatter(result.min_distance_km, result.max_distance_km, s=6, color="tab:blue", label="sampled states")
    ax.set(
        xlim=(low, high),
        ylim=(low, high),
        xlabel="least distance over the coast [km]",
        ylabel="largest distance over the coast [km]",
        title=(
            f"{len(result.states)} states in the terminal set, {result.orbits:g} orbits of zero-thrust coast: "
            f"{result.violations} violations"
        ),
    )
    ax.title.set_fontsize(9)
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(loc="lower right", fontsize=8)
    save(fig, path)
    return path
