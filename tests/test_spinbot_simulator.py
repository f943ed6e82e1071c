"""spinbot.simulator: the batched physics logs samples that obey the rigid-body model."""

import numpy as np
import pytest

from spinbot.dynamics import inverse_dynamics
from spinbot.generation import GenerateConfig, generate_dataset
from spinbot.model import build_model, joint_ranges, read_params
from spinbot.trajectories import FAMILIES


@pytest.mark.parametrize("family", FAMILIES)
def test_logged_u_is_inverse_dynamics(family):
    ds = generate_dataset(GenerateConfig(samples=1500, trajectories=3, trajectory=family, seed=4))
    p = read_params(build_model())
    u = inverse_dynamics(ds.q, ds.qd, ds.qdd, p)
    np.testing.assert_allclose(u, ds.u, rtol=1e-8, atol=1e-8 * np.abs(ds.u).max())
    rng = joint_ranges(build_model())
    assert np.all(ds.q >= rng[:, 0]) and np.all(ds.q <= rng[:, 1])
    assert np.allclose(np.diff(ds.t[:1500]), 0.002)


def test_logged_u_with_damping_and_rotor():
    ov = dict(damping=(0.5, 0.2, 0.3), rotor_inertia=0.05, m1=0.6, g=9.0)
    ds = generate_dataset(GenerateConfig(samples=1000, trajectories=2, overrides=ov))
    p = read_params(build_model(**ov))
    np.testing.assert_allclose(inverse_dynamics(ds.q, ds.qd, ds.qdd, p), ds.u, rtol=1e-8,
                               atol=1e-8 * np.abs(ds.u).max())
