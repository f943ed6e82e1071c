"""spinbot.trajectories: analytic velocities, bounded by construction."""

import numpy as np
import pytest

from spinbot.generation import GenerateConfig, generate_dataset, trajectory_limits
from spinbot.model import build_model
from spinbot.trajectories import FAMILIES, make_excitation


@pytest.mark.parametrize("family", FAMILIES)
def test_trajectory_velocity_is_derivative(family):
    lim = np.array([[-0.4, 0.4], [-1.0, 1.0], [0.2, 0.8]])
    exc = make_excitation(family, 2, 2.0, lim, np.random.default_rng(3))
    t = np.linspace(0.1, 1.9, 50)
    h = 1e-5
    qp, _ = exc.evaluate(t + h)
    qm, _ = exc.evaluate(t - h)
    _, qd = exc.evaluate(t)
    np.testing.assert_allclose((qp - qm) / (2 * h), qd, atol=2e-2 * np.abs(qd).max())
    q, _ = exc.evaluate(np.linspace(0, 2, 2001))
    assert np.all(q >= lim[:, 0] - 1e-6) and np.all(q <= lim[:, 1] + 1e-6)


def test_recorded_desired_is_the_excitation():
    cfg = GenerateConfig(samples=500, trajectories=2, seed=0)
    ds = generate_dataset(cfg)
    m = build_model(scene=False)
    exc = make_excitation(cfg.trajectory, 2, 500 * 0.002, trajectory_limits(m, cfg.margin),
                          np.random.default_rng(0), fmax=cfg.fmax)
    q, qd = exc.evaluate(ds.t[:500], 0.002)  # the log's samples
    np.testing.assert_array_equal(ds.q_des.reshape(2, 500, 3), q)
    np.testing.assert_array_equal(ds.qd_des.reshape(2, 500, 3), qd)
