"""Figures without pyplot's global state, and atomic figure saving.

Figures are ``matplotlib.figure.Figure`` objects attached to the Agg canvas directly, so
library code never selects a backend (a notebook user's backend stays theirs) and never
leaves figures open in pyplot's registry.
"""

from __future__ import annotations

import os

from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

from robokit.atomic import atomic_path


def figure(**kwargs) -> Figure:
    """A new figure on an Agg canvas (``kwargs`` as for ``Figure``, e.g. ``figsize``)."""
    fig = Figure(**kwargs)
    FigureCanvasAgg(fig)
    return fig


def subplots(nrows: int = 1, ncols: int = 1, *, figsize=None, squeeze: bool = True, **kwargs):
    """Like ``pyplot.subplots`` without pyplot: returns ``(fig, axes)``."""
    fig = figure(figsize=figsize)
    axes = fig.subplots(nrows, ncols, squeeze=squeeze, **kwargs)
    return fig, axes


def save(fig: Figure, path: str | os.PathLike, dpi: int = 120) -> str:
    """Save a figure atomically; returns the path."""
    with atomic_path(path) as tmp:
        fig.savefig(tmp, dpi=dpi, bbox_inches="tight", format=str(path).rsplit(".", 1)[-1])
    return str(path)


__all__ = ["Figure", "figure", "save", "subplots"]
