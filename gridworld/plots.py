"""Figures: the map, policy arrows over it, value heatmap and 3D mesh, finite-horizon panels."""

from __future__ import annotations

from pathlib import Path

import numpy as np
from matplotlib.colors import ListedColormap, SymLogNorm

from gridworld.mdp import ARROWS
from robokit.plotting import Figure, figure, save, subplots

COLORS = {".": "#f4f4f4", "O": "#d62728", "D": "#8c564b", "W": "#1f77b4", "C": "#ff7f0e",
          "T": "#2ca02c"}
_ORDER = list(COLORS)


def draw_map(ax, grid: np.ndarray, letters: bool = True) -> None:
    idx = np.vectorize(_ORDER.index)(grid)
    ax.imshow(idx, cmap=ListedColormap([COLORS[s] for s in _ORDER]), vmin=-0.5,
              vmax=len(_ORDER) - 0.5, interpolation="nearest")
    rows, cols = grid.shape
    if letters and rows * cols <= 2500:
        for r in range(rows):
            for c in range(cols):
                if grid[r, c] != ".":
                    ax.text(c + 0.32, r - 0.28, grid[r, c], fontsize=7, ha="center", va="center",
                            color="white", fontweight="bold")
    ax.set_xticks(range(cols), [str(c + 1) for c in range(cols)], fontsize=7)
    ax.set_yticks(range(rows), [str(r + 1) for r in range(rows)], fontsize=7)
    ax.set_xlabel("column")
    ax.set_ylabel("row")


def draw_policy(ax, policy: np.ndarray, ties: np.ndarray | None = None) -> None:
    """Arrows per cell; a dot for stay; a ring around cells with several optimal actions."""
    rows, cols = policy.shape
    rr, cc = np.mgrid[0:rows, 0:cols]
    d = np.array([ARROWS[int(a)] for a in policy.ravel()]).reshape(rows, cols, 2)
    move = policy != 4
    # imshow puts row 0 at the top (y grows downwards), so a row step is +dy on screen
    ax.quiver(cc[move], rr[move], d[..., 1][move], d[..., 0][move], angles="xy",
              scale_units="xy", scale=2.2, pivot="middle", width=0.006, color="k")
    ax.plot(cc[~move], rr[~move], "o", color="k", ms=4)
    if ties is not None and np.any(ties > 1):
        t = ties > 1
        ax.plot(cc[t], rr[t], "s", mfc="none", mec="#9467bd", ms=14, mew=1.2)


def policy_figure(grid, policy, values=None, ties=None, title="") -> Figure:
    fig, ax = subplots(figsize=(0.7 * grid.shape[1] + 2, 0.7 * grid.shape[0] + 1))
    draw_map(ax, grid)
    draw_policy(ax, policy, ties)
    ax.set_title(title + ("  (square: tie between actions)" if ties is not None and
                          np.any(ties > 1) else ""), fontsize=9)
    return fig


def _norm(values):
    lim = float(np.abs(values).max()) or 1.0
    return SymLogNorm(linthresh=10.0, vmin=-lim, vmax=lim)


def value_heatmap(grid, values, title="") -> Figure:
    fig, ax = subplots(figsize=(0.7 * grid.shape[1] + 3, 0.7 * grid.shape[0] + 1))
    im = ax.imshow(values, cmap="RdYlGn", norm=_norm(values), interpolation="nearest")
    if values.size <= 400:
        for (r, c), v in np.ndenumerate(values):
            ax.text(c, r, f"{v:.3g}", ha="center", va="center", fontsize=5.5)
    fig.colorbar(im, ax=ax, label="value (symlog)")
    ax.set_xticks(range(grid.shape[1]), [str(c + 1) for c in range(grid.shape[1])], fontsize=7)
    ax.set_yticks(range(grid.shape[0]), [str(r + 1) for r in range(grid.shape[0])], fontsize=7)
    ax.set_title(title, fontsize=9)
    return fig


def value_mesh(values, title="") -> Figure:
    """The homework's mesh plot of the value function (symlog-scaled z)."""
    fig = figure(figsize=(7, 5))
    ax = fig.add_subplot(projection="3d")
    rows, cols = values.shape
    cc, rr = np.meshgrid(np.arange(1, cols + 1), np.arange(1, rows + 1))
    z = np.sign(values) * np.log10(1 + np.abs(values))
    ax.plot_surface(cc, rr, z, cmap="RdYlGn", edgecolor="k", linewidth=0.3)
    ax.set_xlabel("column")
    ax.set_ylabel("row")
    ax.set_zlabel("sign(V) log10(1+|V|)")
    ax.invert_yaxis()
    ax.set_title(title, fontsize=9)
    return fig


def horizon_panel(grid, result, steps: list[int], title="") -> Figure:
    """Policies at several numbers of steps left, one panel each."""
    n = len(steps)
    cols = min(n, 4)
    rows = int(np.ceil(n / cols))
    fig, axes = subplots(rows, cols, figsize=(4.2 * cols, 3.8 * rows), squeeze=False)
    for ax, k in zip(axes.ravel(), steps, strict=False):
        draw_map(ax, grid, letters=False)
        draw_policy(ax, result.policy[k].reshape(grid.shape))
        ax.set_title(f"{k} steps left", fontsize=9)
    for ax in axes.ravel()[n:]:
        ax.axis("off")
    fig.suptitle(title)
    return fig


def write_all(out_dir: str | Path, grid, values, policy, ties=None, finite=None,
              label="") -> list[str]:
    out = Path(out_dir)
    paths = [
        save(draw_map_fig(grid), out / "map.png"),
        save(policy_figure(grid, policy, values, ties, f"policy {label}"), out / "policy.png"),
        save(value_heatmap(grid, values, f"values {label}"), out / "values.png"),
        save(value_mesh(values, f"values {label}"), out / "values_mesh.png"),
    ]
    if finite is not None and finite.horizon > 1:
        ks = sorted({int(k) for k in np.linspace(2, finite.horizon, min(8, finite.horizon - 1))})
        paths.append(save(horizon_panel(grid, finite, ks, f"policy over steps left {label}"),
                          out / "policy_steps.png"))
    return paths


def draw_map_fig(grid) -> Figure:
    fig, ax = subplots(figsize=(0.7 * grid.shape[1] + 2, 0.7 * grid.shape[0] + 1))
    draw_map(ax, grid)
    ax.set_title("map: O danger, D dirt, W water, C cat, T toy", fontsize=9)
    return fig
