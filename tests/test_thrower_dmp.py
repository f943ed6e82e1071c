"""thrower.dmp: the course's discrete DMP against its recursion written out by hand."""

import numpy as np
import pytest

from robokit.errors import InputError
from thrower import DMP, desired_trajectory


def test_zero_weights_stay_at_goal():
    q, qd = desired_trajectory(np.zeros(10))
    assert q.shape == (100, 2) and qd.shape == (100, 2)
    np.testing.assert_allclose(q, np.broadcast_to([-np.pi, 0.0], (100, 2)))
    np.testing.assert_allclose(qd, 0.0)
    qb, _ = desired_trajectory(np.zeros((3, 10)))
    assert qb.shape == (3, 100, 2)


def test_dmp_follows_the_recursion_by_hand():
    dmp = DMP()
    w = np.arange(10.0) * 7 - 20
    q, qd = desired_trajectory(w)
    n = 5
    c = np.exp(-8 / 3 * np.arange(n) / (n - 1))
    h = np.empty(n)
    h[:-1] = 0.5 / (0.65 * np.diff(c) ** 2)
    h[-1] = h[-2]
    g = np.array([-np.pi, 0.0])
    x, qq, vv = 1.0, g.copy(), np.zeros(2)
    for k in range(3):
        psi = np.exp(-h * (x - c) ** 2)
        f = np.array([x * psi @ w[j * 5:(j + 1) * 5] / psi.sum() for j in range(2)])
        acc = 25 * (25 / 4 * (g - qq) - vv) + f
        vv = vv + acc * 0.01
        qq = qq + vv * 0.01
        x = x - 8 / 3 * x * 0.01
        np.testing.assert_allclose(q[k + 1], qq, rtol=1e-12)
        np.testing.assert_allclose(qd[k + 1], vv, rtol=1e-12)
    assert dmp.n_weights == 10


def test_the_batched_rollout_is_the_plain_loop_bit_for_bit():
    """rollout's step-major, in-place loop gives the bits of the textbook loop over (B, steps)."""
    dmp = DMP()
    w = np.random.default_rng(3).normal(0, 300, (37, dmp.n_weights))
    f = np.einsum("kn,bjn->bkj", dmp.features(), w.reshape(37, 2, 5))
    g = np.array(dmp.goal)
    q = np.empty((37, dmp.steps, 2))
    qd = np.empty_like(q)
    q[:, 0], qd[:, 0] = g, 0.0
    for k in range(dmp.steps - 1):
        qdd = dmp.tau**2 * (dmp.alpha * (dmp.beta * (g - q[:, k]) - qd[:, k] / dmp.tau) + f[:, k])
        qd[:, k + 1] = qd[:, k] + qdd * dmp.dt
        q[:, k + 1] = q[:, k] + qd[:, k + 1] * dmp.dt
    got_q, got_qd = dmp.rollout(w)
    np.testing.assert_array_equal(got_q, q)
    np.testing.assert_array_equal(got_qd, qd)
    assert got_q.flags.c_contiguous and got_qd.flags.c_contiguous


def test_dmp_imitation_recovers_weights():
    dmp = DMP()
    w = np.random.default_rng(0).normal(0, 50, 10)
    q, _ = desired_trajectory(w)
    np.testing.assert_allclose(dmp.imitate(q), w, rtol=1e-5, atol=1e-4)


def test_bad_weights():
    with pytest.raises(InputError):
        desired_trajectory(np.zeros(9))


@pytest.mark.parametrize("weights,words", [
    (np.zeros(9), ["(10,)", "(9,)"]),
    (np.zeros((2, 5)), ["(2, 5)"]),
    (np.r_[np.zeros(9), np.nan], ["non-finite"]),
    (np.r_[np.zeros(9), np.inf], ["non-finite"]),
    ([["a"] * 10], ["numbers"]),
])
def test_bad_weights_say_what_is_wrong(weights, words):
    with pytest.raises(InputError) as exc:
        desired_trajectory(weights)
    assert all(w in str(exc.value) for w in words), str(exc.value)
    with pytest.raises(InputError):
        DMP().rollout(np.atleast_2d(weights) if np.ndim(weights) == 1 else weights)
