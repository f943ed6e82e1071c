import itertools
import json

import numpy as np
import pytest

from gridworld import answers, maps, solvers
from gridworld import mdp as M
from robokit.errors import InputError
from tests.conftest import run_cli

TINY = ". D\nO T\n"
TINY3 = ". O T\nD . C\n"


def brute_force_finite(m: M.GridMDP, horizon: int) -> np.ndarray:
    """Best expected sum of T rewards from every state, by enumerating all action sequences
    (open-loop for deterministic MDPs) or all deterministic Markov policies (noisy)."""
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
    # stochastic: enumerate time-dependent deterministic policies for horizon 2..3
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


@pytest.mark.parametrize("text,T", [(TINY, 1), (TINY, 3), (TINY, 5), (TINY3, 4)])
def test_finite_horizon_equals_brute_force_deterministic(text, T):
    m = M.build(maps.parse_map(text))
    res = solvers.finite_horizon(m, T)
    np.testing.assert_allclose(res.values[T], brute_force_finite(m, T))


def test_finite_horizon_equals_brute_force_noisy():
    m = M.build(maps.parse_map(". T\n"), noise=M.Noise())
    for T in (2, 3):
        res = solvers.finite_horizon(m, T)
        np.testing.assert_allclose(res.values[T], brute_force_finite(m, T))


def test_transition_rows_sum_to_one():
    for noise in (None, M.Noise(), M.Noise(0.5, 0.2, 0.1)):
        m = M.build(maps.load_map(None), noise=noise)
        np.testing.assert_allclose(m.prob.sum(axis=1), 1.0)
        assert m.next_state.min() >= 0 and m.next_state.max() < m.n_states
        P = solvers.transition_matrix(m, np.full(m.n_states, 2, dtype=np.int8))
        np.testing.assert_allclose(np.asarray(P.sum(axis=1)).ravel(), 1.0)


def test_walls_and_noise_model():
    m = M.build(maps.parse_map("...\n...\n...\n"), noise=M.Noise())
    corner = m.state(0, 0)
    # up from the top-left corner: intended and the left slip hit walls, right slip moves
    P = solvers.transition_matrix(m, np.full(9, 2, dtype=np.int8)).toarray()
    assert P[corner, corner] == pytest.approx(0.7 + 0.1 + 0.1)
    assert P[corner, m.state(0, 1)] == pytest.approx(0.1)
    centre = m.state(1, 1)
    P = solvers.transition_matrix(m, np.full(9, 1, dtype=np.int8)).toarray()  # right
    assert P[centre, m.state(1, 2)] == pytest.approx(0.7)
    assert P[centre, m.state(0, 1)] == pytest.approx(0.1)  # up slip
    assert P[centre, m.state(2, 1)] == pytest.approx(0.1)  # down slip
    assert P[centre, centre] == pytest.approx(0.1)
    P = solvers.transition_matrix(m, np.full(9, 4, dtype=np.int8)).toarray()
    np.testing.assert_allclose(P, np.eye(9))  # stay is deterministic


@pytest.mark.parametrize("noise", [None, M.Noise()])
@pytest.mark.parametrize("gamma", [0.0, 0.5, 0.8, 0.95])
def test_policy_iteration_equals_value_iteration(noise, gamma):
    m = M.build(maps.load_map(None), noise=noise)
    vi = solvers.value_iteration(m, gamma, tol=1e-10)
    pi = solvers.policy_iteration(m, gamma)
    pit = solvers.policy_iteration(m, gamma, exact=False)
    assert vi.residual < 1e-9 * (1 + np.abs(vi.values).max())
    np.testing.assert_allclose(pi.values, vi.values, rtol=1e-8, atol=1e-6)
    np.testing.assert_allclose(pit.values, vi.values, rtol=1e-7, atol=1e-4)
    np.testing.assert_array_equal(pi.policy, vi.policy)
    # the fixed point: V = r + gamma max_a E V
    assert solvers.bellman_residual(m, pi.values, gamma) < 1e-6


def test_discounted_matches_long_finite_horizon():
    m = M.build(maps.load_map(None))
    gamma = 0.8
    vi = solvers.value_iteration(m, gamma, tol=1e-12)
    # the discounted value is the limit of discounted finite sums: check by brute Bellman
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


def test_apartment_results_are_stable():
    a = solvers.finite_horizon(M.build(maps.load_map(None), noise=M.Noise()), 15)
    b = solvers.finite_horizon(M.build(maps.load_map(None), noise=M.Noise()), 15)
    np.testing.assert_array_equal(a.values, b.values)
    np.testing.assert_array_equal(a.policy, b.policy)


def test_ties_are_broken_by_rule_and_listed():
    m = M.build(maps.parse_map("...\n"))  # all rewards 0: every action ties everywhere
    res = solvers.finite_horizon(m, 3)
    assert np.all(res.policy[3] == 4)  # stay wins ties
    assert np.all(res.n_optimal[3] == 5)


def test_horizon_sweep_state_9_4():
    m = M.build(maps.load_map(None))
    sweep = answers.horizon_sweep(m, 8, 3, 30)
    assert sweep["state_1based"] == [9, 4]
    assert len(sweep["actions"]) == 30 and sweep["changes_at"]
    # consistency: each T's first action is the finite_horizon(T) policy
    for T in (2, 7, 15):
        assert solvers.finite_horizon(m, T).policy[T][m.state(8, 3)] == sweep["actions"][T - 1]


@pytest.mark.parametrize("text,msg", [
    ("", "empty map"),
    ("...\n..\n", "line 2: 2 cells"),
    ("..\n.X\n", "line 2, column 2: unknown symbol 'X'"),
    ("..\n\n..\n", "blank line"),
])
def test_bad_maps(text, msg):
    with pytest.raises(InputError, match=msg):
        maps.parse_map(text, "m.txt")


def test_bad_noise():
    with pytest.raises(InputError, match="sum to 1"):
        M.Noise(0.7, 0.1, 0.2)
    with pytest.raises(InputError):
        solvers.value_iteration(M.build(maps.load_map(None)), 1.0)
    with pytest.raises(InputError):
        solvers.finite_horizon(M.build(maps.load_map(None)), 0)


def test_large_map_memory_is_linear():
    m = M.build(maps.random_map(200, 300, np.random.default_rng(1)), noise=M.Noise())
    nbytes = m.targets.nbytes + m.prob.nbytes
    assert nbytes < 60 * m.n_states * m.n_actions  # no dense S x S anywhere
    res = solvers.finite_horizon(m, 5, keep_all=False)
    assert res.values.shape == (2, m.n_states)


def test_cli_solve_json(tmp_path):
    r = run_cli("gridworld", "solve", "--horizon", "15", "--json", check=True)
    out = json.loads(r.stdout)
    assert np.array(out["values"]).shape == (9, 10)
    assert np.array(out["policy"]).shape == (9, 10)
    assert out["actions"] == ["down", "right", "up", "left", "stay"]
    assert out["settings"]["horizon"] == 15
    r = run_cli("gridworld", "solve", "--gamma", "0.8", "--stochastic", "--method", "policy",
                "--json", check=True)
    out = json.loads(r.stdout)
    assert out["settings"]["gamma"] == 0.8 and out["settings"]["stochastic"]


def test_cli_user_map_and_plots(tmp_path):
    p = tmp_path / "m.txt"
    p.write_text("# a small flat\n. . T\nO . D\n")
    r = run_cli("gridworld", "solve", "--map", str(p), "--gamma", "0.9", "--plot",
                str(tmp_path / "fig"), check=True)
    assert "policy" in r.stdout
    for name in ("map.png", "policy.png", "values.png", "values_mesh.png", "summary.json"):
        assert (tmp_path / "fig" / name).stat().st_size > 1000
    run_cli("gridworld", "plot", "--horizon", "6", "--out", str(tmp_path / "fin"), check=True)
    assert (tmp_path / "fin" / "policy_steps.png").is_file()


def test_cli_horizon():
    r = run_cli("gridworld", "horizon", "--state", "9,4", "--json", check=True)
    out = json.loads(r.stdout)
    assert out["state_1based"] == [9, 4] and out["changes_at"]


@pytest.mark.parametrize("args,word", [
    (["solve"], "exactly one"),
    (["solve", "--horizon", "3", "--gamma", "0.5"], "exactly one"),
    (["solve", "--gamma", "1.0"], "[0, 1)"),
    (["solve", "--gamma", "-0.1"], "[0, 1)"),
    (["solve", "--horizon", "0"], ">= 1"),
    (["solve", "--horizon", "5", "--stochastic", "--p-stay", "0.3"], "sum to 1"),
    (["horizon", "--state", "10,1"], "outside"),
    (["horizon", "--state", "0,3"], "outside"),
    (["solve", "--gamma", "0.5", "--map", "/nonexistent/map.txt"], "no such map"),
])
def test_cli_bad_arguments(args, word):
    r = run_cli("gridworld", *args)
    assert r.returncode == 2
    assert "Traceback" not in r.stderr
    assert word in r.stderr


def test_cli_bad_map_file(tmp_path):
    p = tmp_path / "bad.txt"
    p.write_text("..\n.Z\n")
    r = run_cli("gridworld", "solve", "--gamma", "0.5", "--map", str(p))
    assert r.returncode == 2 and "line 2, column 2" in r.stderr and "Traceback" not in r.stderr
