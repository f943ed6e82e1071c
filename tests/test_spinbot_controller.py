"""spinbot.controller: the logged torque is the PD + gravity-compensation law, and it tracks."""

import numpy as np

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
