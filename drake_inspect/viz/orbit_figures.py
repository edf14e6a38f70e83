"""The orbital truth's figures: its departure from the MPC's HCW prediction, and Earth's shadow on a timeline."""

from __future__ import annotations

from pathlib import Path

import matplotlib.pyplot as plt
import numpy as np

from drake_inspect.viz.figure_style import save

#: Colour of Earth's shadow wherever it is drawn.
SHADOW_COLOR = "0.25"


def plot_hcw_departure(run, path: Path) -> np.ndarray:
    """|x(t_{i+1}) - (A_d x(t_i) + B_d u_i)|: the truth at each sample against the one-step HCW prediction
    from the true state before it under the applied thrust (ClosedLoopRun.hcw_one_step_errors), position in m
    (with its radial part and the planning margin delta_r) and velocity in mm/s, over the run; returns the
    (M-1, 6) errors drawn, km and km/s."""
    errors = run.hcw_one_step_errors()
    times = run.times_s[1:]
    position_m = 1e3 * errors[:, :3]
    # The radial component along r(t_{i+1}): what moves the agent across the keep-out sphere.
    radial_m = np.einsum(
        "ia,ia->i", position_m, run.states[1:, :3] / np.linalg.norm(run.states[1:, :3], axis=1)[:, None]
    )
    fig, (top, bottom) = plt.subplots(2, 1, figsize=(8, 5.5), sharex=True)
    top.plot(times, np.linalg.norm(position_m, axis=1), color="C0", lw=1, label="|position error|")
    top.plot(times, np.abs(radial_m), color="C1", lw=0.8, alpha=0.8, label="|radial part|")
    margin_m = 1e3 * run.scenario.mpc.keep_out_margin_km
    if margin_m > 0:
        top.axhline(margin_m, color="C3", ls=":", label=f"planning margin delta_r = {margin_m:g} m")
    top.set(
        ylabel="position error [m]", title=f"Truth ({run.scenario.plant.model}) against the one-step HCW prediction"
    )
    bottom.plot(times, 1e6 * np.linalg.norm(errors[:, 3:], axis=1), color="C2", lw=1, label="|velocity error|")
    bottom.set(xlabel="time [s]", ylabel="velocity error [mm/s]")
    for ax in (top, bottom):
        shade_shadow(ax, run)
        ax.grid(True, alpha=0.3)
        ax.legend(fontsize=8)
    save(fig, path)
    return errors


def shade_shadow(ax, run) -> int:
    """Shades each interval of Earth's shadow (run.shadow_intervals_s, s) on a time axis; returns how many."""
    # A run without the field (a duck-typed one, as tests and viewers build) has no shadow.
    intervals = np.asarray(getattr(run, "shadow_intervals_s", np.zeros((0, 2))))
    for k, (entry, exit_) in enumerate(intervals.reshape(-1, 2)):
        ax.axvspan(entry, exit_, color=SHADOW_COLOR, alpha=0.25, lw=0, label="Earth's shadow" if k == 0 else None)
    return len(intervals)
