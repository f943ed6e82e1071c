"""gridworld.answers and the report's 5.2 part: every fact computed from the run's own data.

The report's 5.2 text is built from summaries of real solves; on a modified map the text
changes with the map (the cells that change, the routes, the horizon sweep)."""

import json
import re

import numpy as np
import pytest

from gridworld import answers, maps, problem, report, solvers
from gridworld import mdp as M
from gridworld import results as R
from gridworld.config import HorizonConfig, ModelConfig, SolveConfig
from robolearn.report.page import Page


def test_horizon_sweep_state_9_4():
    m = M.build(maps.load_map(None))
    sweep = answers.horizon_sweep(m, 8, 3, 30)
    assert sweep["state_1based"] == [9, 4]
    assert len(sweep["actions"]) == 30 and sweep["changes_at"] == [11]
    # consistency: each T's first action is the finite_horizon(T) policy
    for T in (2, 7, 15):
        assert solvers.finite_horizon(m, T).at(T)[1][m.state(8, 3)] == sweep["actions"][T - 1]


def test_action_counts():
    assert answers.action_counts(np.array([4, 4, 0, 1])) == {
        "down": 1, "right": 1, "up": 0, "left": 0, "stay": 2}


def write_results(root, map_path=None):
    """The summaries the demo writes (no figures), solved here."""
    model = ModelConfig(map=map_path)
    runs = {"finite": (model, SolveConfig(horizon=15)),
            "discounted": (model, SolveConfig(gamma=0.8)),
            "noisy": (ModelConfig(map=map_path, stochastic=True), SolveConfig(horizon=15)),
            "policy_iteration": (model, SolveConfig(gamma=0.8, method="policy"))}
    for key, (mc, sc) in runs.items():
        folder = root / R.LAYOUT[key]
        folder.mkdir(parents=True)
        (folder / "summary.json").write_text(report.dumps(report.summary(problem.solve(mc, sc))))
    sweep = problem.horizon_sweep(model, HorizonConfig(state=R.STATE))
    (root / R.LAYOUT["horizon"]).write_text(report.dumps(sweep))
    return root


def section(root) -> str:
    page = Page(root)
    R.section(page)
    return page.markdown


def changed_rows(md: str) -> list[str]:
    return re.findall(r"^\| \((\d+,\d+)\) \|", md.split("### 5.2c")[1].split("### 5.2d")[0], re.M)


def brute_force_changes(root) -> list[str]:
    a = json.loads((root / R.LAYOUT["finite"] / "summary.json").read_text())
    c = json.loads((root / R.LAYOUT["discounted"] / "summary.json").read_text())
    diff = np.argwhere(np.array(a["policy"]) != np.array(c["policy"])) + 1
    return [f"{r},{k}" for r, k in diff]


@pytest.fixture(scope="module")
def apartment(tmp_path_factory):
    root = write_results(tmp_path_factory.mktemp("apartment"))
    return root, section(root)


def test_the_apartments_answers(apartment):
    root, md = apartment
    # 5.2c: exactly the cells whose action differs, (9,4)'s detour and its Q values
    assert changed_rows(md) == brute_force_changes(root) == ["8,9", "9,3", "9,4", "9,10"]
    assert ("| (9,4) | dirt | right | left | -1308.8 | 337.69 | 7 moves, through the cat and the "
            "water | 13 moves, through the water |") in md
    assert "Its route takes 13 moves to (5,7) (toy)" in md and "The detour avoids the cat" in md
    # 5.2a: the T = 15 route from (9,4) crosses the cat and the water
    assert re.search(r"From \(9,4\) with 15 steps left the route .* takes 7 moves to \(5,7\) \(toy\), "
                     r"passing the cat at \(9,5\).* the water at \(6,7\)", md)
    assert "It first changes at T = 11: stay with 10 steps left, right with 11" in md
    # 5.2b: the bound from the map's largest reward and gamma, met by the run's values
    assert "1000 / 0.2 = 5000, and the run's largest value is 5000 (the bound itself" in md
    # 5.2d: the most common noisy action, counted
    assert "The most common action is **stay**" in md
    # 5.2e: the two assumptions
    assert "**a known model**" in md and "**discrete, tabular state and action spaces**" in md
    assert "differs from value iteration's in 0 of 90 cells" in md


def test_the_text_changes_with_the_map(tmp_path, apartment):
    grid = maps.load_map(None)
    grid[8, 4] = "."  # no cat beside (9,4): the short way is free
    grid[5, 6] = "."  # and no water below the toy
    path = tmp_path / "m.txt"
    path.write_text(maps.map_text(grid))
    root = write_results(tmp_path / "r", str(path))
    md = section(root)
    assert changed_rows(md) == brute_force_changes(root) != changed_rows(apartment[1])
    assert "(9,4) | dirt | right | left" not in md
    assert "the cat at (9,5)" not in md and "the water at (6,7)" not in md
    sweep = json.loads((root / R.LAYOUT["horizon"]).read_text())
    t = sweep["changes_at"][0]
    assert t != 11 and f"It first changes at T = {t}:" in md


def test_routes_and_crossings():
    m = M.build(maps.load_map(None))
    sol = answers.finite_policies(m, 15)
    path = answers.route(m, m.state(8, 3), lambda k: sol.at(k)[1], 15)
    assert answers.cell(path[0], m) == "(9,4)" and answers.cell(path[-1], m) == "(5,7)"
    assert set(answers.crossed(m, path)) == {"cat", "dirt", "water", "toy"}
    assert all(abs(a - b) in (1, m.shape[1]) for a, b in zip(path, path[1:], strict=False))
    with pytest.raises(Exception, match="noisy"):
        answers.route(M.build(maps.load_map(None), noise=M.Noise()), 0, lambda k: sol.at(k)[1], 3)
