"""docs/stability.md's evidence figures: recursive feasibility over the mesh, practical stability, average cost."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from drake_inspect.studies.feasibility_mesh import MeshRow
from drake_inspect.studies.recursive_feasibility import ClosedLoopRow
from drake_inspect.viz.figure_style import plt, save


def recursive_feasibility_figure(mesh_rows: list[MeshRow], closed_rows: list[ClosedLoopRow], path: Path) -> Path:
    """The mesh's (b, phi): infeasible first horizons in gray, the feasible starts coloured by their certified share."""
    fig, ax = plt.subplots(figsize=(7, 4.5))
    flown = {row.key for row in closed_rows}
    others = np.array([row.key for row in mesh_rows if row.key not in flown]).reshape(-1, 2)
    ax.scatter(others[:, 0], others[:, 1], marker="x", color="0.6", label="first horizon infeasible (not flown)")
    if closed_rows:
        keys = np.array([row.key for row in closed_rows])
        shares = np.array([row.certified_share for row in closed_rows])
        dots = ax.scatter(keys[:, 0], keys[:, 1], c=100 * shares, cmap="RdYlGn", vmin=0, vmax=100, edgecolor="k")
        fig.colorbar(dots, ax=ax, label="steps certified [%]")
    ax.set(xlabel="NMC semi-minor axis b [km]", ylabel="in-plane phase $\\phi$ [deg]")
    ax.set_title("closed loop from every feasible start: certified steps", fontsize=10)
    # Below the axes: inside, it would hide a mesh point.
    ax.legend(loc="upper center", bbox_to_anchor=(0.5, -0.15), fontsize=8)
    save(fig, path)
    return path


def practical_stability_figure(result: dict, path: Path) -> Path:
    """d(t_i), the distance of (x, log tr P) to the optimal steady regime, against time for every N."""
    fig, ax = plt.subplots(figsize=(7, 4.5))
    for N, series in result["horizons"].items():
        ax.semilogy(np.array(series["times_s"]) / 3600.0, series["distance"], label=f"N = {N}")
    ax.set(xlabel="time [h]", ylabel="distance to the steady regime d [-]")
    ax.set_title(f"distance to the circular NMT of radius {1e3 * result['regime_radius_km']:.0f} m", fontsize=10)
    ax.grid(True, which="both", alpha=0.3)
    ax.legend()
    save(fig, path)
    return path


def average_performance_figure(result: dict, path: Path) -> Path:
    """The closed loop's mean stage cost per orbit against the terminal orbit's periodic mean and the regime's."""
    fig, ax = plt.subplots(figsize=(7, 4.5))
    per_orbit = result["mean_stage_cost_per_orbit"]
    orbits = np.arange(1, len(per_orbit) + 1)
    ax.semilogy(orbits, per_orbit, "o-", label="closed loop, mean over the orbit")
    ax.axhline(result["terminal_orbit_mean_stage_cost"], color="tab:orange", ls="--", label="terminal orbit, periodic")
    ax.axhline(result["regime_stage_cost"], color="tab:green", ls=":", label="optimal steady regime S tr P*")
    ax.set(xlabel="orbit", ylabel="mean stage cost l [eq. 22 units]")
    ax.grid(True, which="both", alpha=0.3)
    ax.legend()
    save(fig, path)
    return path
