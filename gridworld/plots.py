"""Figures: the map, policy arrows over it, value heatmap and 3D mesh, finite-horizon panels.

Figures are bounded whatever the map: at most :data:`MAX_INCHES` per side at 120 dpi, cell
letters, arrows and per-cell labels only while cells are large enough to read, grids larger
than the figure's pixels shown every k-th cell (said in the title), the mesh at most
:data:`MESH_CELLS` per side.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
from matplotlib.colors import ListedColormap, SymLogNorm
from matplotlib.patches import Patch
from matplotlib.ticker import FuncFormatter, MaxNLocator

from gridworld.mdp import ACTIONS, ARROWS
from robokit.atomic import write_json
from robokit.plotting import Figure, figure, save, subplots

COLORS = {".": "#f4f4f4", "O": "#d62728", "D": "#8c564b", "W": "#1f77b4", "C": "#ff7f0e",
          "T": "#2ca02c"}
ACTION_COLORS = ("#1f77b4", "#2ca02c", "#d62728", "#9467bd", "#7f7f7f")  # down .. stay
_ORDER = list(COLORS)
#: largest figure side, inches (120 dpi: 1,680 pixels)
MAX_INCHES = 14.0
#: inches per cell while cells are small in number
CELL_INCHES = 0.7
#: cells per side above which a grid is shown every k-th cell
MAX_SHOWN = 600
#: per-cell letters, arrows and tick labels only up to this many cells per side
DETAIL_CELLS = 60
MESH_CELLS = 60


def _stride(shape: tuple[int, int], limit: int) -> tuple[int, int]:
    """Every k-th row and every k-th column so that at most ``limit`` of each are shown."""
    return max(1, -(-shape[0] // limit)), max(1, -(-shape[1] // limit))


def _sub(a: np.ndarray, k: tuple[int, int]) -> np.ndarray:
    return a[::k[0], ::k[1]]


def _figsize(shape: tuple[int, int], extra_w: float, extra_h: float) -> tuple[float, float]:
    rows, cols = shape
    cell = min(CELL_INCHES, MAX_INCHES / max(rows, cols))
    w = min(MAX_INCHES, max(3.0, cell * cols)) + extra_w
    h = min(MAX_INCHES, max(2.0, cell * rows)) + extra_h
    return w, h


def _axes_ticks(ax, shape: tuple[int, int], k: tuple[int, int] = (1, 1)) -> None:
    """1-based row and column labels; all of them on small maps, a few on large ones."""
    for axis, n, ki in ((ax.xaxis, shape[1], k[1]), (ax.yaxis, shape[0], k[0])):
        if n <= 30 and ki == 1:
            axis.set_ticks(range(n))
        else:
            axis.set_major_locator(MaxNLocator(8, integer=True))
        axis.set_major_formatter(FuncFormatter(lambda x, _, ki=ki: f"{int(round(x * ki)) + 1}"))
        axis.set_tick_params(labelsize=7)
    ax.set_xlabel("column")
    ax.set_ylabel("row")


def _show(ax, image: np.ndarray, **kwargs):
    """imshow with an aspect that keeps extreme maps (1 x 2001) visible."""
    rows, cols = image.shape[:2]
    aspect = "equal" if max(rows, cols) <= 20 * min(rows, cols) else "auto"
    return ax.imshow(image, aspect=aspect, interpolation="nearest", **kwargs)


def draw_map(ax, grid: np.ndarray, letters: bool = True) -> tuple[int, int]:
    """The map's symbols in colour; returns the strides (every k-th row, column shown)."""
    k = _stride(grid.shape, MAX_SHOWN)
    shown = _sub(grid, k)
    lut = {s: i for i, s in enumerate(_ORDER)}
    idx = np.zeros(shown.shape, dtype=np.int8)
    for s, i in lut.items():
        idx[shown == s] = i
    _show(ax, idx, cmap=ListedColormap([COLORS[s] for s in _ORDER]), vmin=-0.5,
          vmax=len(_ORDER) - 0.5)
    rows, cols = shown.shape
    if letters and k == (1, 1) and max(rows, cols) <= DETAIL_CELLS and rows * cols <= 2500:
        for r, c in np.argwhere(shown != "."):
            ax.text(c + 0.32, r - 0.28, shown[r, c], fontsize=7, ha="center", va="center",
                    color="white", fontweight="bold")
    _axes_ticks(ax, grid.shape, k)
    return k


def draw_policy(ax, policy: np.ndarray, ties: np.ndarray | None = None) -> tuple[int, int]:
    """Arrows per cell, a dot for stay, a square around ties; on large maps an image of the
    action per cell with a legend. Returns the strides."""
    rows, cols = policy.shape
    if max(rows, cols) > DETAIL_CELLS:
        k = _stride(policy.shape, MAX_SHOWN)
        _show(ax, _sub(policy, k), cmap=ListedColormap(ACTION_COLORS), vmin=-0.5,
              vmax=len(ACTIONS) - 0.5, alpha=0.85)
        ax.legend(handles=[Patch(color=c, label=a) for a, c in zip(ACTIONS, ACTION_COLORS,
                                                                   strict=True)],
                  fontsize=7, loc="upper left", bbox_to_anchor=(1.01, 1.0))
        return k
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
    return 1, 1


def _every(k: tuple[int, int]) -> str:
    parts = [f"1 {name} in {n}" for name, n in (("row", k[0]), ("column", k[1])) if n > 1]
    return f" ({', '.join(parts)} shown)" if parts else ""


def policy_figure(grid, policy, values=None, ties=None, title="") -> Figure:
    fig, ax = subplots(figsize=_figsize(grid.shape, 2, 1))
    big = max(grid.shape) > DETAIL_CELLS
    if not big:
        draw_map(ax, grid)
    k = draw_policy(ax, policy, ties)
    if big:
        _axes_ticks(ax, grid.shape, k)
    tied = ties is not None and np.any(ties > 1) and not big
    ax.set_title(title + ("  (square: tie between actions)" if tied else "") + _every(k),
                 fontsize=9)
    return fig


def _norm(values):
    lim = float(np.abs(values).max()) or 1.0
    return SymLogNorm(linthresh=10.0, vmin=-lim, vmax=lim)


def value_label(v: float) -> str:
    """A value in at most about 5 characters: 525, -1e5 as -100k, 15000 as 15k, 3012 as 3.01k."""
    a = abs(v)
    if a < 999.5:
        return f"{v:.0f}" if a >= 9.95 or v == round(v) else f"{v:.2g}"
    for div, suffix in ((1e3, "k"), (1e6, "M"), (1e9, "G")):
        if a < 999.5 * div:
            return f"{v / div:.3g}{suffix}"
    return f"{v:.0e}"


#: per-cell labels: largest font [pt]; the font shrinks to fit the cell, and no label is
#: drawn below MIN_LABEL_PT
MAX_LABEL_PT, MIN_LABEL_PT = 13.0, 5.0


def _cell_labels(ax, values: np.ndarray, cell_inches: float, cmap, norm) -> None:
    """Each cell's value, as large as the cell allows (readable when the figure is shown at
    half a page's width), dark or light against the cell's colour."""
    labels = {(r, c): value_label(v) for (r, c), v in np.ndenumerate(values)}
    longest = max(len(t) for t in labels.values())
    size = min(MAX_LABEL_PT, cell_inches * 72 * 0.9 / (0.62 * longest))
    if size < MIN_LABEL_PT:
        return
    for (r, c), text in labels.items():
        red, green, blue, _ = cmap(norm(values[r, c]))
        dark = 0.299 * red + 0.587 * green + 0.114 * blue < 0.45
        ax.text(c, r, text, ha="center", va="center", fontsize=size,
                color="white" if dark else "black")


def value_heatmap(grid, values, title="") -> Figure:
    fig, ax = subplots(figsize=_figsize(grid.shape, 3, 1))
    k = _stride(values.shape, MAX_SHOWN)
    shown = _sub(values, k)
    norm = _norm(values)
    im = _show(ax, shown, cmap="RdYlGn", norm=norm)
    if values.size <= 400:
        cell = min(CELL_INCHES, MAX_INCHES / max(values.shape))
        _cell_labels(ax, values, cell, im.get_cmap(), norm)
    fig.colorbar(im, ax=ax, label="value (symlog)")
    _axes_ticks(ax, grid.shape, k)
    ax.set_title(title + _every(k), fontsize=9)
    return fig


def value_mesh(values, title="") -> Figure:
    """The homework's mesh plot of the value function (symlog-scaled z)."""
    fig = figure(figsize=(7, 5))
    ax = fig.add_subplot(projection="3d")
    k = _stride(values.shape, MESH_CELLS)
    shown = _sub(values, k)
    rows, cols = shown.shape
    cc, rr = np.meshgrid(np.arange(cols) * k[1] + 1, np.arange(rows) * k[0] + 1)
    z = np.sign(shown) * np.log10(1 + np.abs(shown))
    ax.plot_surface(cc, rr, z, cmap="RdYlGn", edgecolor="k" if k == (1, 1) else "none",
                    linewidth=0.3)
    ax.set_xlabel("column")
    ax.set_ylabel("row")
    ax.set_zlabel("sign(V) log10(1+|V|)")
    ax.invert_yaxis()
    ax.set_title(title + _every(k), fontsize=9)
    return fig


def horizon_panel(grid, policies: dict[int, np.ndarray], title="") -> Figure:
    """Policies at several numbers of steps left, one panel each (``policies``: steps left ->
    (rows, cols) policy)."""
    steps = sorted(policies)
    n = len(steps)
    cols = min(n, 4)
    rows = int(np.ceil(n / cols))
    w, h = _figsize(grid.shape, 0, 0)
    scale = min(4.2 / w, 3.8 / h)
    fig, axes = subplots(rows, cols, figsize=(w * scale * cols + 0.5, h * scale * rows + 0.8),
                         squeeze=False)
    for ax, k in zip(axes.ravel(), steps, strict=False):
        big = max(grid.shape) > DETAIL_CELLS
        if not big:
            draw_map(ax, grid, letters=False)
        stride = draw_policy(ax, policies[k])
        if big:
            _axes_ticks(ax, grid.shape, stride)
            if k != steps[-1]:
                ax.get_legend().remove()
        ax.set_title(f"{k} steps left", fontsize=9)
    for ax in axes.ravel()[n:]:
        ax.axis("off")
    fig.suptitle(title)
    return fig


def draw_map_fig(grid) -> Figure:
    fig, ax = subplots(figsize=_figsize(grid.shape, 2, 1))
    k = draw_map(ax, grid)
    ax.set_title("map: O danger, D dirt, W water, C cat, T toy" + _every(k), fontsize=9)
    return fig


def write_figures(out_dir: str | Path, grid, values, policy, ties=None, panels=None,
                  label="", panel_label="") -> list[str]:
    """Write map.png, policy.png, values.png, values_mesh.png (and policy_steps.png for
    ``panels``) into ``out_dir``; returns their paths."""
    out = Path(out_dir)
    paths = [
        save(draw_map_fig(grid), out / "map.png"),
        save(policy_figure(grid, policy, values, ties, f"policy {label}"), out / "policy.png"),
        save(value_heatmap(grid, values, f"values {label}"), out / "values.png"),
        save(value_mesh(values, f"values {label}"), out / "values_mesh.png"),
    ]
    if panels:
        paths.append(save(horizon_panel(grid, panels, f"policy over steps left {panel_label}"),
                          out / "policy_steps.png"))
    return paths


def write_all(folder: str | Path, sol) -> list[str]:
    """The figures and ``summary.json`` of a :class:`gridworld.problem.Solution` in
    ``folder``; returns the file names written."""
    from gridworld import report

    label = f"({sol.config.label})" + (" noisy" if sol.model.stochastic else "")
    noisy = " noisy" if sol.model.stochastic else ""
    paths = write_figures(folder, sol.grid, sol.values, sol.policy, sol.n_optimal,
                          sol.panels or None, label, f"(T={sol.config.horizon}){noisy}")
    names = [Path(p).name for p in paths]
    fits = sol.shape[0] * sol.shape[1] <= report.JSON_MAX_CELLS
    summary = report.summary(sol, grids=fits)
    summary["figures"] = names
    write_json(Path(folder) / "summary.json", summary)
    return [*names, "summary.json"]
