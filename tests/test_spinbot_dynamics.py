"""spinbot.dynamics: the analytic inverse dynamics against MuJoCo's mj_inverse."""

import mujoco
import numpy as np
import pytest

from spinbot.dynamics import gravity_compensation, inverse_dynamics
from spinbot.model import build_model, joint_ranges, read_params


def _random_states(rng, n, m):
    rng_box = joint_ranges(m)
    q = rng.uniform(rng_box[:, 0] + 0.05, rng_box[:, 1] - 0.05, (n, 3))
    qd = rng.uniform(-3, 3, (n, 3))
    qdd = rng.uniform(-20, 20, (n, 3))
    return q, qd, qdd


def _mj_inverse(m, q, qd, qdd):
    d = mujoco.MjData(m)
    out = np.empty_like(q)
    for i in range(len(q)):
        d.qpos[:], d.qvel[:], d.qacc[:] = q[i], qd[i], qdd[i]
        mujoco.mj_inverse(m, d)
        out[i] = d.qfrc_inverse
    return out


@pytest.mark.parametrize("kw", [
    {},
    dict(m1=0.3, m2=2.5, g=7.0),
    dict(damping=(0.4, 0.15, 0.7), rotor_inertia=0.08),
])
def test_analytic_inverse_dynamics_matches_mj_inverse(kw):
    m = build_model(**kw)
    p = read_params(m)
    rng = np.random.default_rng(1)
    q, qd, qdd = _random_states(rng, 1000, m)
    ref = _mj_inverse(m, q, qd, qdd)
    ana = inverse_dynamics(q, qd, qdd, p)
    np.testing.assert_allclose(ana, ref, rtol=1e-8, atol=1e-9 * np.abs(ref).max())


def test_inverse_dynamics_with_coulomb_friction_matches_mj_inverse():
    # MuJoCo's dry friction is a (soft) constraint; away from zero velocity it is F sign(qd)
    m = build_model(friction=(0.8, 0.3, 1.2), damping=(0.1, 0.1, 0.1))
    p = read_params(m)
    rng = np.random.default_rng(2)
    q, qd, qdd = _random_states(rng, 1000, m)
    qd = np.sign(qd) * (0.5 + np.abs(qd))  # clearly sliding
    qdd = qdd * 0.01
    ref = _mj_inverse(m, q, qd, qdd)
    np.testing.assert_allclose(inverse_dynamics(q, qd, qdd, p), ref, rtol=1e-8, atol=1e-8)


def test_gravity_compensation_is_the_static_force():
    m = build_model(m1=0.7, g=3.0)
    d = mujoco.MjData(m)
    d.qpos[:] = [0.1, 0.3, 0.6]
    mujoco.mj_inverse(m, d)  # qvel = qacc = 0: the force that holds the pose
    np.testing.assert_allclose(gravity_compensation(read_params(m)), d.qfrc_inverse, atol=1e-9)
