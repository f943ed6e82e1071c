"""thrower.experiments and thrower.exploration: the sweeps, their summaries and figures."""

import numpy as np
import pytest

from thrower.task import ThrowTask


@pytest.fixture(scope="module")
def task():
    return ThrowTask()


def test_exploration_comparison_runs(task):
    from thrower.exploration import compare, matched_noise

    s = matched_noise(task, 10.0, np.random.default_rng(0))
    assert 0 < s < 1
    r = compare(task, iterations=3, episodes=8, trials=1)
    for c in r["curves"].values():
        assert c.shape == (1, 3) and np.all(np.isfinite(c))
