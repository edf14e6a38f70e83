"""The feasibility mesh's figures: value, solver status, each constraint and u* over (b, phi)."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from drake_inspect.mpc.solution import SolverStatus
from drake_inspect.studies.feasibility_mesh import CONSTRAINTS, MeshRow, mesh_arrays

#: Colours of the status map: the paper's black/gray/white, other failures distinct.
STATUS_COLORS = {
    int(SolverStatus.INFEASIBLE): ("black", "-2: converged, infeasible"),
    int(SolverStatus.ITERATION_LIMIT): ("gray", "0: iteration limit"),
    int(SolverStatus.CONVERGED): ("white", "1: converged, feasible"),
    int(SolverStatus.UNBOUNDED): ("tab:blue", "-3: unbounded"),
    int(SolverStatus.FAILED): ("tab:red", "-4: other failure"),
}


def write_mesh_figures(rows: list[MeshRow], output_dir: str | Path, max_thrust_N: float) -> list[Path]:
    """The value-function, solver-status, per-constraint and u* maps over (b, phi), as PNGs."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.colors import BoundaryNorm, ListedColormap, LogNorm
    from matplotlib.lines import Line2D
    from matplotlib.patches import Patch

    output_dir = Path(output_dir)
    output_dir.mkdir(parents=True, exist_ok=True)
    paths = []

    def axes_setup(ax, title):
        ax.set(xlabel="semi-minor axis b [km]", ylabel="in-plane phase $\\phi$ [deg]", title=title)
        ax.set_facecolor("0.85")  # missing points (NaN) show as light gray

    def save(fig, name, rect=(0, 0, 1, 1)):
        fig.tight_layout(rect=rect)
        path = output_dir / name
        fig.savefig(path, dpi=130)
        plt.close(fig)
        paths.append(path)

    def log_norm(values, floor=0.0):
        positive = values[np.isfinite(values) & (values > floor)]
        if positive.size == 0:
            return None
        low, high = positive.min(), positive.max()
        return LogNorm(vmin=low, vmax=high if high > low else low * 10, clip=True)

    b, phi, value = mesh_arrays(rows, "value")
    fig, ax = plt.subplots(figsize=(6.4, 4.8))
    mesh = ax.pcolormesh(b, phi, np.where(value > 0, value, np.nan), shading="nearest", norm=log_norm(value))
    fig.colorbar(mesh, ax=ax, label="J* (eq. 22, log scale)")
    axes_setup(ax, "Value function of the first horizon (valid where status = 1)")
    save(fig, "value_function.png")

    _, _, status = mesh_arrays(rows, "solver_status")
    codes = sorted(STATUS_COLORS)
    cmap = ListedColormap([STATUS_COLORS[c][0] for c in codes])
    norm = BoundaryNorm([c - 0.5 for c in codes] + [codes[-1] + 0.5], cmap.N)
    fig, ax = plt.subplots(figsize=(6.4, 4.8))
    ax.pcolormesh(b, phi, status, shading="nearest", cmap=cmap, norm=norm, edgecolors="0.7", linewidth=0.2)
    present = sorted({row.solver_status for row in rows})
    handles = [Patch(facecolor=STATUS_COLORS[c][0], edgecolor="0.5", label=STATUS_COLORS[c][1]) for c in present]
    ax.legend(handles=handles, loc="upper left", bbox_to_anchor=(1.02, 1.0), title="solver status")
    axes_setup(ax, "Solver status of the first horizon (fmincon flags)")
    save(fig, "solver_status.png")

    titles = {
        "thrust": "thrust |$\\beta_k$| $\\leq$ u_max",
        "min_distance": "minimum distance |$r_k$| $\\geq$ r_min",
        "terminal_distance": "terminal distance |$r_N$| $\\leq$ r_max",
        "terminal_covariance": "terminal covariance tr $\\Gamma_N \\leq \\Gamma_f$",
    }
    fig, axes = plt.subplots(2, 2, figsize=(10, 7.5), sharex=True, sharey=True)
    binary = ListedColormap(["black", "white"])
    for ax, name in zip(axes.flat, CONSTRAINTS):
        _, _, holds = mesh_arrays(rows, f"{name}_ok")
        ax.pcolormesh(b, phi, holds, shading="nearest", cmap=binary, vmin=0, vmax=1, edgecolors="0.7", linewidth=0.2)
        axes_setup(ax, titles[name])
    fig.legend(
        handles=[Patch(facecolor="white", edgecolor="0.5", label="holds"), Patch(facecolor="black", label="violated")],
        loc="lower center",
        ncol=2,
    )
    fig.suptitle("Constraints at the returned point of the first-horizon solve")
    save(fig, "constraint_feasibility.png", rect=(0, 0.04, 1, 1))

    _, _, u_star = mesh_arrays(rows, "min_thrust_needed_N")
    fig, ax = plt.subplots(figsize=(6.4, 4.8))
    # Near the target u* is zero up to solver round-off; colour it with the floor.
    floor = 1e-3 * max_thrust_N
    norm = log_norm(u_star, floor)
    mesh = ax.pcolormesh(b, phi, np.maximum(u_star, floor), shading="nearest", norm=norm, cmap="viridis")
    fig.colorbar(mesh, ax=ax, label="u* [N] (log scale)", extend="min")
    finite = u_star[np.isfinite(u_star)]
    if b.size > 1 and phi.size > 1 and finite.size and finite.min() < max_thrust_N < finite.max():
        ax.contour(b, phi, u_star, levels=[max_thrust_N], colors="red", linewidths=1.5)
        ax.legend(handles=[Line2D([], [], color="red", label=f"u* = u_max = {max_thrust_N:g} N")], loc="upper right")
    axes_setup(ax, f"Smallest thrust bound u* (feasible where u* $\\leq$ {max_thrust_N:g} N)")
    save(fig, "min_thrust_needed.png")
    return paths
