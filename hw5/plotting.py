"""Matplotlib helpers: a headless backend and atomic figure saving."""

from __future__ import annotations

import os

import matplotlib

matplotlib.use("Agg")

import matplotlib.pyplot as plt  # noqa: E402

from hw5.atomic import atomic_path  # noqa: E402


def save(fig, path: str | os.PathLike, dpi: int = 120) -> str:
    """Save a figure atomically and close it; returns the path."""
    with atomic_path(path) as tmp:
        fig.savefig(tmp, dpi=dpi, bbox_inches="tight", format=str(path).rsplit(".", 1)[-1])
    plt.close(fig)
    return str(path)


__all__ = ["plt", "save"]
