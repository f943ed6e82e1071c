"""spinbot.controller: the logged torque is the PD + gravity-compensation law, and it tracks."""

import numpy as np
import pytest

from spinbot.controller import PDController
from spinbot.generation import GenerateConfig, generate_dataset
from spinbot.model import build_model, joint_ranges, read_params


def test_logged_u_is_the_control_law():
    ds = generate_dataset(GenerateConfig(samples=800, trajectories=2, seed=6))
    ctl = PDController(read_params(build_model()))
    u = ctl.torque(ds.q, ds.qd, ds.q_des, ds.qd_des)
    np.testing.assert_allclose(u, ds.u, rtol=1e-9, atol=1e-9 * np.abs(ds.u).max())


def test_pd_tracks_desired_trajectory():
    ds = generate_dataset(GenerateConfig(samples=2000))
    w = np.diff(joint_ranges(build_model()), axis=1)[:, 0]
    err = np.abs(ds.q - ds.q_des).max(axis=0)
    assert np.all(err < 0.1 * w), err  # tracking error well below the range


def test_default_gains_are_stable_and_damped_over_the_whole_q3_range():
    from spinbot.controller import loop_margins

    m = build_model()
    margins = {mm.joint: mm for mm in loop_margins(m, read_params(m))}
    q2 = margins["q2"]
    lo, hi = joint_ranges(m)[2]
    assert q2.inertia == pytest.approx((1.5 * lo**2, 1.5 * hi**2), rel=1e-6)
    assert q2.kd_t_over_i < 1.0  # the sampled loop's rule of thumb at the smallest inertia
    for mm in margins.values():
        assert mm.radius < 1 and mm.radius_slow < 1 and mm.zeta >= 0.5, mm


def test_margin_analysis_matches_the_discrete_loop():
    """The analysed poles are those of the sampled double integrator: simulate it exactly."""
    from spinbot.controller import _poles

    kp, kd, inertia, t = 30.0, 7.0, 0.02, 0.002
    x = np.array([1.0, 0.0])
    traj = []
    for _ in range(200):
        u = -kp * x[0] - kd * x[1]
        x = np.array([x[0] + t * x[1] + 0.5 * t * t * u / inertia, x[1] + t * u / inertia])
        traj.append(x[0])
    rate = np.abs(np.array(traj[150:])).max() / np.abs(np.array(traj[100:150])).max()
    radius = np.abs(_poles(kp, kd, inertia, t)).max()
    assert rate == pytest.approx(radius**50, rel=0.2)
