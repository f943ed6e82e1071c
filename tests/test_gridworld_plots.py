"""gridworld.plots: figures are bounded whatever the map, and written for small maps."""

import numpy as np
import pytest

from gridworld import maps, plots, problem
from gridworld.config import ModelConfig, SolveConfig

MAX_PIXELS = (plots.MAX_INCHES + 3) * 120  # the largest side plus colorbar/legend margins


@pytest.mark.parametrize("shape", [(1, 2001), (2001, 1), (700, 900)])
def test_figures_are_bounded(shape, tmp_path):
    grid = np.full(shape, ".")
    grid[0, 0] = "T"
    values = np.linspace(-1e5, 1e4, grid.size).reshape(shape)
    policy = np.random.default_rng(0).integers(0, 5, shape).astype(np.int8)
    for fig in (plots.draw_map_fig(grid), plots.policy_figure(grid, policy, values, policy),
                plots.value_heatmap(grid, values), plots.value_mesh(values),
                plots.horizon_panel(grid, {2: policy, 5: policy})):
        w, h = fig.get_size_inches() * 120
        assert w <= MAX_PIXELS and h <= MAX_PIXELS
    path = plots.save(plots.policy_figure(grid, policy), tmp_path / "p.png")
    from PIL import Image

    with Image.open(path) as im:
        assert max(im.size) <= MAX_PIXELS


def test_strides_and_titles():
    assert plots._stride((1, 2001), plots.MAX_SHOWN) == (1, 4)
    assert plots._every((1, 4)) == " (1 column in 4 shown)"
    assert plots._every((1, 1)) == ""


def test_run_figures_of_a_small_map(tmp_path):
    sol = problem.solve(ModelConfig(map=None), SolveConfig(horizon=6), panels=True)
    assert sorted(sol.panels) == problem.panel_steps(6) == [2, 3, 4, 5, 6]
    names = plots.write_all(tmp_path, sol)
    assert names == ["map.png", "policy.png", "values.png", "values_mesh.png",
                     "policy_steps.png", "summary.json"]
    for n in names:
        assert (tmp_path / n).stat().st_size > 1000


def test_maps_draw_their_symbols():
    fig, ax = plots.subplots()
    plots.draw_map(ax, maps.load_map(None))
    assert sum(t.get_text() == "T" for t in ax.texts) == 1


def test_heatmap_numbers_are_readable_at_half_a_page():
    sol = problem.solve(ModelConfig(stochastic=True), SolveConfig(horizon=15))
    fig = plots.value_heatmap(sol.grid, sol.values)
    texts = fig.axes[0].texts
    assert len(texts) == sol.values.size
    # shown 450 px wide (half of the report's 60em column), the digits are at least ~7 px tall
    width_px = fig.get_size_inches()[0] * 120
    assert min(t.get_fontsize() for t in texts) * 120 / 72 * 450 / width_px >= 7
    assert {t.get_text() for t in texts} >= {"15k", "525", "-111k"}


@pytest.mark.parametrize("v, text", [(0, "0"), (525, "525"), (-100000, "-100k"), (15000, "15k"),
                                     (3012.5, "3.01k"), (0.95, "0.95"), (-281430, "-281k"),
                                     (2.5e6, "2.5M")])
def test_value_labels_are_short(v, text):
    assert plots.value_label(v) == text
