"""Numbers as the terminal and the docs print them."""

from __future__ import annotations


def percent(share: float | None) -> str:
    """A share in [0, 1] as a percentage to 0.1 (``"97.8%"``); ``"n/a"`` where nothing was counted (None)."""
    return "n/a" if share is None else f"{share:.1%}"
