"""thrower.exploration's measurements at mu = 0: the DMP's span and the noise energy in it."""

import numpy as np
import pytest

from thrower import exploration
from thrower.task import ThrowTask


@pytest.fixture(scope="module")
def task():
    return ThrowTask()


def test_the_span_is_the_dmps_linear_map(task):
    basis = exploration.dmp_span(task)
    d, steps = task.dmp.n_weights, task.dmp.steps
    assert basis.shape == (2 * (steps - 1), d)
    np.testing.assert_allclose(basis.T @ basis, np.eye(d), atol=1e-10)
    # any weight vector's deviation lies in the span, all of its energy
    rng = np.random.default_rng(1)
    q0, _ = task.dmp.rollout(np.zeros((1, d)))
    q, _ = task.dmp.rollout(rng.normal(0, 10, (3, d)))
    assert exploration.energy_in_span(basis, q - q0) == pytest.approx(1.0, abs=1e-9)
    # a perturbation orthogonal to it has none
    flat = rng.normal(size=(1, 2 * (steps - 1)))
    flat -= (flat @ basis) @ basis.T
    eps = np.concatenate([np.zeros((1, 1, 2)), flat.reshape(1, steps - 1, 2)], axis=1)
    assert exploration.energy_in_span(basis, eps) == pytest.approx(0.0, abs=1e-12)


def test_white_noise_puts_d_over_n_of_its_energy_in_the_span(task):
    basis = exploration.dmp_span(task)
    eps = np.random.default_rng(2).normal(size=(2000, task.dmp.steps, 2))
    expected = basis.shape[1] / basis.shape[0]  # isotropic noise: k of D dimensions
    assert exploration.energy_in_span(basis, eps) == pytest.approx(expected, rel=0.05)


def test_measurements_are_recorded_and_reproducible(task):
    cfg = exploration.ExploreConfig(trials=1, iterations=1, episodes=4, probe=8)
    a = exploration.measure(task, cfg, 0.0159)
    assert a == exploration.measure(task, cfg, 0.0159)
    assert a["episodes"] == 8 and 0 < a["action_energy_in_span"] < 1
    for key in ("landing_spread_mm", "return_std"):
        assert set(a[key]) == {"parameter", "action"} and min(a[key].values()) > 0
    with pytest.raises(Exception, match="probe"):
        exploration.ExploreConfig(probe=1)
