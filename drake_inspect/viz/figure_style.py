"""What the run's figures share: saving, the time axis and the LVLH axes."""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

#: The figures' resolution, dots per inch.
DPI = 130
AXES = ("x (radial)", "y (along-track)", "z (cross-track)")


def save(fig, path: Path) -> None:
    fig.tight_layout()
    fig.savefig(path, dpi=DPI)
    plt.close(fig)


def finish_time_plot(fig, ax, path: Path, **labels) -> None:
    ax.set(xlabel="time [s]", **labels)
    ax.grid(True, which="both", alpha=0.3)
    ax.legend()
    save(fig, path)


def lvlh_axes(ax, limit_km: float) -> None:
    """A cube of +-limit_km about the target, labelled in LVLH, with the legend."""
    ax.set(xlim=(-limit_km, limit_km), ylim=(-limit_km, limit_km), zlim=(-limit_km, limit_km))
    ax.set_xlabel("r_x radial [km]")
    ax.set_ylabel("r_y along-track [km]")
    ax.set_zlabel("r_z cross-track [km]")
    ax.set_box_aspect((1, 1, 1))
    ax.legend(loc="upper left", fontsize=8)
