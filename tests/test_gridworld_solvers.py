"""gridworld.solvers: planners against brute force, VI against PI, the tie rule, the limits."""

import itertools

import numpy as np
import pytest

from gridworld import maps, solvers
from gridworld import mdp as M
from robokit import memory
from robokit.errors import InputError

TINY = ". D\nO T\n"
TINY3 = ". O T\nD . C\n"


def brute_force_finite(m: M.GridMDP, horizon: int) -> np.ndarray:
    """Best expected sum of T rewards from every state, by enumerating all action sequences
    (open-loop for deterministic MDPs) or all time-dependent deterministic policies (noisy)."""
    s_count = m.n_states
    best = np.full(s_count, -np.inf)
    if m.noise is None:
        for seq in itertools.product(range(5), repeat=horizon - 1):
            for s0 in range(s_count):
                s, total = s0, m.rewards[s0]
                for a in seq:
                    s = m.next_state[a, 0, s]
                    total += m.rewards[s]
                best[s0] = max(best[s0], total)
        return best
    policies = list(itertools.product(range(5), repeat=s_count))
    for plan in itertools.product(policies, repeat=horizon - 1):
        v = m.rewards.copy()
        for pol in reversed(plan):
            pol = np.array(pol)
            ev = np.sum(m.prob[pol, :, np.arange(s_count)] *
                        v[m.next_state[pol, :, np.arange(s_count)]], axis=1)
            v = m.rewards + ev
        best = np.maximum(best, v)
    return best


def brute_force_discounted(m: M.GridMDP, gamma: float) -> np.ndarray:
    """max over every deterministic stationary policy of its exact value."""
    best = np.full(m.n_states, -np.inf)
    for pol in itertools.product(range(5), repeat=m.n_states):
        best = np.maximum(best, solvers.evaluate_policy(m, np.array(pol, dtype=np.int8), gamma))
    return best


@pytest.mark.parametrize("text,T", [(TINY, 1), (TINY, 3), (TINY, 5), (TINY3, 4)])
def test_finite_horizon_equals_brute_force_deterministic(text, T):
    m = M.build(maps.parse_map(text))
    res = solvers.finite_horizon(m, T)
    np.testing.assert_allclose(res.at(T)[0], brute_force_finite(m, T))


@pytest.mark.parametrize("noise", [M.Noise(), M.Noise(0.5, 0.2, 0.1)])
def test_finite_horizon_equals_brute_force_noisy(noise):
    m = M.build(maps.parse_map(". T\n"), noise=noise)
    for T in (2, 3):
        res = solvers.finite_horizon(m, T)
        np.testing.assert_allclose(res.at(T)[0], brute_force_finite(m, T))


@pytest.mark.parametrize("noise", [None, M.Noise()])
def test_discounted_solvers_equal_brute_force(noise):
    m = M.build(maps.parse_map(". D\nO T\n"), noise=noise)
    best = brute_force_discounted(m, 0.8)
    for res in (solvers.value_iteration(m, 0.8, tol=1e-12), solvers.policy_iteration(m, 0.8)):
        np.testing.assert_allclose(res.values, best, rtol=1e-9)


@pytest.mark.parametrize("noise", [None, M.Noise()])
@pytest.mark.parametrize("gamma", [0.0, 0.5, 0.8, 0.95])
def test_policy_iteration_equals_value_iteration(noise, gamma):
    m = M.build(maps.load_map(None), noise=noise)
    vi = solvers.value_iteration(m, gamma, tol=1e-10)
    pi = solvers.policy_iteration(m, gamma)
    pit = solvers.policy_iteration(m, gamma, exact=False)
    assert vi.converged and pi.converged and pit.converged
    assert vi.residual < 1e-9 * (1 + np.abs(vi.values).max())
    np.testing.assert_allclose(pi.values, vi.values, rtol=1e-8, atol=1e-6)
    np.testing.assert_allclose(pit.values, vi.values, rtol=1e-7, atol=1e-4)
    np.testing.assert_array_equal(pi.policy, vi.policy)
    assert solvers.bellman_residual(m, pi.values, gamma) < 1e-6  # V = r + gamma max_a E V


def test_value_iteration_on_a_large_map_equals_policy_iteration():
    m = M.build(maps.random_map(40, 60, np.random.default_rng(2)), noise=M.Noise())
    vi = solvers.value_iteration(m, 0.9, tol=1e-9)
    pi = solvers.policy_iteration(m, 0.9)
    np.testing.assert_allclose(pi.values, vi.values, rtol=1e-9, atol=1e-6)
    np.testing.assert_array_equal(pi.policy, vi.policy)


def test_finite_horizon_kept_steps_equal_the_full_run():
    m = M.build(maps.random_map(30, 41, np.random.default_rng(4)), noise=M.Noise())
    full = solvers.finite_horizon(m, 12)
    part = solvers.finite_horizon(m, 12, keep=[12, 5, 2])
    last = solvers.finite_horizon(m, 12, keep_all=False)
    assert part.steps == (2, 5, 12) and last.steps == (12,)
    for k in (2, 5, 12):
        np.testing.assert_array_equal(part.at(k)[0], full.at(k)[0])
        np.testing.assert_array_equal(part.at(k)[1], full.at(k)[1])
    np.testing.assert_array_equal(last.values[0], full.at(12)[0])
    # the finite-horizon recursion, by explicit transitions
    v = m.rewards.copy()
    for _ in range(11):
        v = m.rewards + np.einsum("aks,aks->as", m.prob, v[m.next_state]).max(axis=0)
    np.testing.assert_allclose(full.at(12)[0], v, rtol=1e-12)
    with pytest.raises(InputError, match="kept steps"):
        part.at(7)


def test_discounted_matches_long_finite_horizon():
    m = M.build(maps.load_map(None))
    gamma = 0.8
    vi = solvers.value_iteration(m, gamma, tol=1e-12)
    v = np.zeros(m.n_states)
    for _ in range(400):
        v = m.rewards + gamma * m.expected(v).max(axis=0)
    np.testing.assert_allclose(vi.values, v, rtol=1e-9, atol=1e-6)


def test_q_learning_reaches_value_iteration_policy():
    m = M.build(maps.load_map(None))
    vi = solvers.value_iteration(m, 0.8)
    ql = solvers.q_learning(m, 0.8, rng=np.random.default_rng(0))
    np.testing.assert_array_equal(ql.policy, vi.policy)
    again = solvers.q_learning(m, 0.8, rng=np.random.default_rng(0))
    np.testing.assert_array_equal(again.values, ql.values)


def test_apartment_answers():
    noisy = solvers.finite_horizon(M.build(maps.load_map(None), noise=M.Noise()), 15)
    counts = np.bincount(noisy.at(15)[1], minlength=5)
    assert counts.tolist() == [20, 17, 11, 19, 23]  # docs/gridworld.md, 5.2d
    vi = solvers.value_iteration(M.build(maps.load_map(None)), 0.8)
    assert vi.iterations == 114 and vi.residual < 1e-8  # docs, 5.2c


def test_ties_are_broken_by_rule_and_counted():
    m = M.build(maps.parse_map("...\n"))  # all rewards 0: every action ties everywhere
    res = solvers.finite_horizon(m, 3)
    assert np.all(res.at(3)[1] == 4)  # stay wins ties
    assert np.all(res.n_optimal[res.index(3)] == 5)
    q = np.array([[1.0, 0.0], [1.0, 2.0], [0.0, 2.0], [0.0, 0.0], [0.5, 0.0]])
    pi, n, best = solvers.greedy(q)
    assert pi.tolist() == [0, 1] and n.tolist() == [2, 2] and best.tolist() == [1.0, 2.0]


def test_non_convergence_is_reported():
    m = M.build(maps.load_map(None))
    res = solvers.value_iteration(m, 0.9999999999, max_iter=200)
    assert not res.converged and res.iterations == 200
    assert "iteration cap (200)" in res.info["reason"]
    res = solvers.policy_iteration(m, 0.8, max_iter=1)
    assert not res.converged


@pytest.mark.parametrize("call,msg", [
    (lambda m: solvers.value_iteration(m, 1.0), "gamma"),
    (lambda m: solvers.value_iteration(m, float("nan")), "gamma"),
    (lambda m: solvers.value_iteration(m, 0.8, tol=-1), "tol"),
    (lambda m: solvers.value_iteration(m, 0.8, tol=float("nan")), "tol"),
    (lambda m: solvers.value_iteration(m, 0.8, max_iter=0), "max_iter"),
    (lambda m: solvers.value_iteration(m, 0.8, tie_tol=-1e-9), "tie tolerance"),
    (lambda m: solvers.finite_horizon(m, 0), "horizon"),
    (lambda m: solvers.finite_horizon(m, 2.5), "horizon"),
    (lambda m: solvers.finite_horizon(m, 3, float("nan")), "tie tolerance"),
    (lambda m: solvers.finite_horizon(m, 3, keep=[4]), "1..3"),
    (lambda m: solvers.q_learning(m, 0.8, rng=np.random.default_rng(0), sweeps=-5), "sweeps"),
    (lambda m: solvers.q_learning(m, 0.8, rng=0), "Generator"),
])
def test_bad_arguments(call, msg):
    with pytest.raises(InputError, match=msg):
        call(M.build(maps.load_map(None)))


def test_memory_is_checked_before_allocating(monkeypatch):
    m = M.build(maps.load_map(None))
    monkeypatch.setattr(memory, "available_bytes", lambda: 10_000)
    with pytest.raises(InputError, match=r"finite horizon T = 100000000 .* needs about 83.8 GiB"):
        solvers.finite_horizon(m, 100_000_000)
    with pytest.raises(InputError, match="value iteration .* needs about"):
        solvers.value_iteration(m, 0.8)
