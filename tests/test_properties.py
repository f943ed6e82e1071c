"""Property-based checks (hypothesis) of invariants that must hold for any input."""

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from gridworld import maps, solvers
from gridworld import mdp as M
from spinbot.trajectories import FAMILIES, make_excitation


@settings(max_examples=40, deadline=None)
@given(family=st.sampled_from(FAMILIES), seed=st.integers(0, 2**31 - 1),
       fmax=st.floats(0.1, 5.0), lo=st.floats(-1.0, 0.5), width=st.floats(0.05, 2.0))
def test_trajectories_stay_in_their_box(family, seed, fmax, lo, width):
    lim = np.array([[lo, lo + width]] * 3)
    exc = make_excitation(family, 3, 4.0, lim, np.random.default_rng(seed), fmax=fmax)
    q, qd = exc.evaluate(np.linspace(0, 4.0, 801))
    tol = 1e-6 * max(1.0, abs(lo) + width)
    assert np.all(q >= lim[:, 0] - tol) and np.all(q <= lim[:, 1] + tol)
    assert np.all(np.isfinite(qd))


@settings(max_examples=30, deadline=None)
@given(rows=st.integers(1, 6), cols=st.integers(1, 6), seed=st.integers(0, 10**6),
       p_int=st.floats(0.0, 1.0), gamma=st.floats(0.0, 0.95))
def test_noisy_models_are_stochastic_and_solvers_agree(rows, cols, seed, p_int, gamma):
    rest = 1.0 - p_int
    noise = M.Noise(p_int, rest / 3, 1.0 - p_int - 2 * rest / 3)
    grid = maps.random_map(rows, cols, np.random.default_rng(seed))
    m = M.build(grid, noise=noise)
    np.testing.assert_allclose(m.prob.sum(axis=1), 1.0)
    vi = solvers.value_iteration(m, gamma, tol=1e-9)
    pi = solvers.policy_iteration(m, gamma)
    scale = 1 + np.abs(vi.values).max()
    np.testing.assert_allclose(pi.values, vi.values, atol=1e-6 * scale)


@settings(max_examples=60, deadline=None)
@given(kp=st.floats(0.1, 1e5), kd=st.floats(0.0, 1e3), inertia=st.floats(1e-3, 10.0))
def test_sampled_loop_analysis_agrees_with_brute_force(kp, kd, inertia):
    """spinbot.controller's poles of the held PD predict whether the exact sampled double
    integrator decays or grows."""
    from spinbot.controller import _poles

    t = 0.002
    radius = float(np.abs(_poles(kp, kd, inertia, t)).max())
    if abs(radius - 1.0) < 1e-3:
        return  # too slow to tell in a few thousand samples
    a = np.array([[1 - kp * t * t / (2 * inertia), t - kd * t * t / (2 * inertia)],
                  [-kp * t / inertia, 1 - kd * t / inertia]])
    x, growth = np.array([1.0, 0.0]), 0.0
    for _ in range(4000):  # normalized each sample: the log of the growth, without overflow
        x = a @ x
        norm = np.linalg.norm(x)
        growth += np.log(norm)
        x /= norm
    assert (growth > 0) == (radius > 1.0), (radius, growth)
