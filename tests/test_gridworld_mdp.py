"""gridworld.mdp: the transition model, the stencil backups against explicit transitions."""

import numpy as np
import pytest

from gridworld import maps, solvers
from gridworld import mdp as M
from robokit.errors import InputError

NOISES = [None, M.Noise(), M.Noise(0.5, 0.2, 0.1), M.Noise(0.0, 0.5, 0.0), M.Noise(1.0, 0.0, 0.0)]


def explicit_expected(m: M.GridMDP, v: np.ndarray) -> np.ndarray:
    """E[v(s')] from the explicit sparse transitions (A, K, S)."""
    return np.einsum("aks,aks->as", m.prob, v[m.next_state])


@pytest.mark.parametrize("noise", NOISES)
@pytest.mark.parametrize("shape", [(1, 1), (1, 7), (6, 1), (9, 10), (23, 17)])
def test_stencil_backups_equal_explicit_transitions(noise, shape):
    rng = np.random.default_rng(0)
    m = M.build(maps.random_map(*shape, rng), noise=noise)
    v = rng.normal(scale=1e3, size=m.n_states)
    q = m.expected(v)
    np.testing.assert_allclose(q, explicit_expected(m, v), rtol=1e-14, atol=1e-10)
    # the fused backup is the maximum of the table, bit for bit
    np.testing.assert_array_equal(m.backup(v), q.max(axis=0))


def test_transition_rows_sum_to_one():
    for noise in NOISES:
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


def test_sampling_follows_the_probabilities():
    m = M.build(maps.parse_map("...\n...\n...\n"), noise=M.Noise())
    n = 200_000
    centre = np.full(n, m.state(1, 1))
    nxt = m.sample(centre, np.full(n, 1), np.random.default_rng(0))  # right
    freq = np.bincount(nxt, minlength=9) / n
    expect = np.zeros(9)
    expect[[m.state(1, 2), m.state(0, 1), m.state(2, 1), m.state(1, 1)]] = [0.7, 0.1, 0.1, 0.1]
    np.testing.assert_allclose(freq, expect, atol=4e-3)


def test_memory_is_linear_and_nothing_per_state_in_the_model():
    m = M.build(maps.random_map(200, 300, np.random.default_rng(1)), noise=M.Noise())
    assert m.prob.shape == (5, 4, m.n_states) and m.prob.base is not None  # a broadcast view
    assert m.prob_ak.nbytes == 5 * 4 * 8
    assert "targets" not in vars(m)  # the sparse form is built only on request


@pytest.mark.parametrize("args,msg", [
    ((0.7, 0.1, 0.2), "sum to 1"),
    ((-0.1, 0.5, 0.1), ">= 0"),
    ((float("nan"), 0.1, 0.1), ">= 0"),
    (("0.7", 0.1, 0.1), "numbers"),
])
def test_bad_noise(args, msg):
    with pytest.raises(InputError, match=msg):
        M.Noise(*args)


def test_bad_build_arguments():
    with pytest.raises(InputError, match="2-D grid"):
        M.build(np.array(["."]))
    with pytest.raises(InputError, match="Noise"):
        M.build(maps.load_map(None), noise=(0.7, 0.1, 0.1))


@pytest.mark.parametrize("noise", [None, M.Noise()])
@pytest.mark.parametrize("block_cells", [1, 17, 40, 10**6])
def test_blocked_fused_backup_equals_the_table(noise, block_cells):
    """Blocks of rows (one row, a remainder block, the whole grid) change nothing."""
    rng = np.random.default_rng(1)
    m = M.build(maps.random_map(13, 9, rng), noise=noise)
    v = rng.normal(scale=1e3, size=m.n_states)
    pad = M.PaddedGrid(m.shape, np.float64)
    pad.inner[...] = v.reshape(m.shape)
    pad.fill_border()
    fused = M.FusedBackup(m, block_cells)
    out = np.empty(m.shape)
    fused.max_expected(pad, out, scale=0.9, add=m.rewards.reshape(m.shape))
    table = m.expected(v).max(axis=0)
    np.testing.assert_array_equal(out.ravel(), table * 0.9 + m.rewards)
