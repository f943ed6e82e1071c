"""gridworld.answers: the horizon sweep of 5.2a and the action counts of 5.2d."""

import numpy as np

from gridworld import answers, maps, solvers
from gridworld import mdp as M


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
