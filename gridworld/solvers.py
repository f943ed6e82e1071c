"""Planning and learning on grid MDPs, vectorized over states.

Conventions (homework 5.2):

* Finite horizon: J = sum_{t=1..T} r(s_t). "k steps left" means k rewards are still to be
  collected, the current state's included, so V_1(s) = r(s) (the terminal reward r(s_T)) and
  V_k(s) = r(s) + max_a E[V_{k-1}(s') | s, a]; pi_k is the maximizing action with k steps
  left (k >= 2; with 1 step left no action matters and pi_1 is reported as "stay").
* Discounted: V(s) = r(s) + gamma max_a E[V(s') | s, a].
* Ties: an action is optimal when its value is within ``tie_tol`` (relative to the value
  scale) of the best. Among optimal actions "stay" wins (a move into a wall is the same as
  staying), then the lowest ID: stay, down, right, up, left.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from gridworld.mdp import FusedBackup, GridMDP, PaddedGrid
from robokit import memory
from robokit.config import check_value
from robokit.errors import InputError

TIE_TOL = 1e-9
TIE_ORDER = (4, 0, 1, 2, 3)  # preference among equally good actions
_MASKS = range(1 << len(TIE_ORDER))
_FIRST_OPTIMAL = np.array([TIE_ORDER[(m & -m).bit_length() - 1] if m else 4 for m in _MASKS],
                          dtype=np.int8)
_N_OPTIMAL = np.array([bin(m).count("1") for m in _MASKS], dtype=np.int8)


def greedy(q: np.ndarray, tie_tol: float = TIE_TOL, count: bool = True
           ) -> tuple[np.ndarray, np.ndarray | None, np.ndarray]:
    """Greedy policy (S,) from Q (A, S) by the tie rule, the number of optimal actions (S,)
    (None unless ``count``), and the values max_a Q (S,)."""
    best = np.max(q, axis=0) if q.shape[1] < 4096 else _row_max(q)
    lo, hi = float(best.min(initial=0.0)), float(best.max(initial=0.0))
    if not (math.isfinite(lo) and math.isfinite(hi)):
        raise InputError("values overflowed to infinity: rewards times the horizon (or "
                         "divided by 1 - gamma) must stay below 1e300 in magnitude")
    threshold = best - tie_tol * max(1.0, -lo, hi)
    # bit i of mask: action TIE_ORDER[i] is optimal; tables give the first one and the count
    mask = np.zeros(q.shape[1], dtype=np.uint8)
    optimal = np.empty(q.shape[1], dtype=bool)
    bit = np.empty(q.shape[1], dtype=np.uint8)
    for i, a in enumerate(TIE_ORDER):
        np.greater_equal(q[a], threshold, out=optimal)
        np.left_shift(optimal.view(np.uint8), i, out=bit)
        mask |= bit
    pi = _FIRST_OPTIMAL[mask]
    n = _N_OPTIMAL[mask] if count else None
    return pi, n, best


def _row_max(q: np.ndarray) -> np.ndarray:
    """max over axis 0 row by row (contiguous passes; much faster than a strided reduce)."""
    best = q[0].copy()
    for row in q[1:]:
        np.maximum(best, row, out=best)
    return best


@dataclass(frozen=True)
class FiniteResult:
    """Values, greedy policy and number of optimal actions with k steps left, for the kept
    ``steps`` (ascending): ``values[i]`` belongs to ``steps[i]``. :meth:`at` looks a step up."""

    steps: tuple[int, ...]
    values: np.ndarray  # (len(steps), S)
    policy: np.ndarray  # (len(steps), S) int8
    n_optimal: np.ndarray  # (len(steps), S) int8
    horizon: int
    #: steps left from which on the policy is stationary and the values grow by the gain per
    #: step (the solver stopped there and extrapolated the kept steps beyond); None: computed
    stationary_from: int | None = None

    def index(self, k: int | None = None) -> int:
        k = self.horizon if k is None else k
        if k not in self.steps:
            kept = (f"1..{self.horizon}" if len(self.steps) == self.horizon
                    else ", ".join(map(str, self.steps)))
            raise InputError(f"steps left must be one of the kept steps ({kept}), got {k}")
        return self.steps.index(k)

    def at(self, k: int | None = None) -> tuple[np.ndarray, np.ndarray]:
        """(values, policy) with k steps left (default: T), each (S,)."""
        i = self.index(k)
        return self.values[i], self.policy[i]


def finite_horizon_bytes(n_states: int, n_kept: int, itemsize: int = 8) -> int:
    """Memory of :func:`finite_horizon`: the kept steps plus the working grids (two padded
    value grids, three scratch grids, and the (A, S) table at a kept step)."""
    return n_kept * n_states * (itemsize + 2) + n_states * itemsize * (5 + 5 + 5) + 2 * n_states


#: check for a stationary policy every this many steps
STATIONARY_EVERY = 32
#: the increments V_k - V_{k-1} count as uniform when their spread is below this many units
#: in the last place of the values
STATIONARY_ULPS = 64


def finite_horizon(mdp: GridMDP, horizon: int = 15, tie_tol: float = TIE_TOL,
                   keep_all: bool = True, *, keep=None, progress: bool = False,
                   stationary: bool = True) -> FiniteResult:
    """Finite-horizon value iteration (backward induction) for T = ``horizon`` rewards.

    Values and policies are kept at the steps left in ``keep`` (default: every step when
    ``keep_all``, else T only): O(S) memory per kept step, O(S) working memory, whatever T.
    Between kept steps a step is the fused backup of :class:`gridworld.mdp.FusedBackup`;
    at a kept step the (A, S) table gives the policy and the ties.

    ``stationary``: every :data:`STATIONARY_EVERY` steps, when the increment
    d = V_k - V_{k-1} is the same in every state (to :data:`STATIONARY_ULPS` units in the last
    place), every later step adds the same d (the rows of P sum to one, so
    max_a P_a (V + c) = max_a P_a V + c): the greedy policy and its ties no longer change and
    V_K = V_{k+1} + (K - k - 1) d. The solver stops there (``stationary_from`` = k + 1) and
    fills the kept steps beyond, so T = 1e8 costs what the first few hundred steps cost.
    A long solve shows a progress bar (``progress``).

    The loop is one step per iteration of simple array operations; a helper per phase would
    only pass the same six arrays around, so it stays one function.
    """
    horizon = int(check_value("horizon", horizon, integer=True, low=1))
    _check_tie_tol(tie_tol)
    s = mdp.n_states
    if keep is None:
        n_kept = horizon if keep_all else 1
        memory.check(finite_horizon_bytes(s, n_kept, mdp.rewards.itemsize),  # before the tuple
                     f"finite horizon T = {horizon} on {mdp.shape[0]} x {mdp.shape[1]} cells, "
                     f"keeping {n_kept} steps")
        steps = tuple(range(1, horizon + 1)) if keep_all else (horizon,)
    else:
        steps = tuple(sorted({int(k) for k in keep}))
        bad = [k for k in steps if not 1 <= k <= horizon]
        if bad or not steps:
            raise InputError(f"steps left to keep must be in 1..{horizon}, got {list(keep)}")
    memory.check(finite_horizon_bytes(s, len(steps), mdp.rewards.itemsize),
                 f"finite horizon T = {horizon} on {mdp.shape[0]} x {mdp.shape[1]} cells, "
                 f"keeping {len(steps)} steps")
    values = np.empty((len(steps), s), dtype=mdp.rewards.dtype)
    policy = np.empty((len(steps), s), dtype=np.int8)
    n_opt = np.empty((len(steps), s), dtype=np.int8)
    r2 = mdp.rewards.reshape(mdp.shape)
    pads = (PaddedGrid(mdp.shape, r2.dtype), PaddedGrid(mdp.shape, r2.dtype))
    fused = FusedBackup(mdp)
    pads[0].inner[...] = r2  # V_1 = r: with one step left no action matters
    kept = iter(enumerate(steps))
    nxt_keep = next(kept, None)
    if nxt_keep[1] == 1:
        values[0], policy[0], n_opt[0] = mdp.rewards, 4, mdp.n_actions
        nxt_keep = next(kept, None)
    bar = _progress(progress, horizon - 1, "backward induction")
    stationary_from = None
    for k in range(2, horizon + 1):
        cur, new = pads[k % 2], pads[(k + 1) % 2]
        cur.fill_border()
        if nxt_keep is not None and nxt_keep[1] == k:
            q = mdp.expected_padded(cur)
            q += mdp.rewards
            pi, n, v = greedy(q, tie_tol)
            del q
            i = nxt_keep[0]
            values[i], policy[i], n_opt[i] = v, pi, n
            new.inner[...] = v.reshape(mdp.shape)
            nxt_keep = next(kept, None)
        else:
            fused.max_expected(cur, new.inner, add=r2)
        if bar is not None:
            bar.update(1)
        if (stationary and nxt_keep is not None and k % STATIONARY_EVERY == 0
                and _uniform_increment(new.inner, cur.inner)):
            stationary_from = k + 1
            _extrapolate(mdp, new, cur, tie_tol, k, nxt_keep, kept, values, policy, n_opt)
            break
    if bar is not None:
        bar.close()
    return FiniteResult(steps, values, policy, n_opt, horizon, stationary_from)


def _uniform_increment(v_new: np.ndarray, v_old: np.ndarray) -> bool:
    """V_k - V_{k-1} the same in every state, to :data:`STATIONARY_ULPS` ulps of the values."""
    d = v_new - v_old
    scale = max(1.0, float(np.abs(v_new).max()))
    return float(d.max() - d.min()) <= STATIONARY_ULPS * np.finfo(v_new.dtype).eps * scale


def _extrapolate(mdp: GridMDP, new, cur, tie_tol: float, k: int, nxt_keep, kept,
                 values, policy, n_opt) -> None:
    """Fill the kept steps K > k from V_k (``new``) and the uniform increment d = V_k -
    V_{k-1}: the policy and ties of step k + 1, values V_{k+1} + (K - k - 1) d."""
    gain = float(np.mean(new.inner - cur.inner))
    new.fill_border()
    q = mdp.expected_padded(new)
    q += mdp.rewards
    pi, n, v = greedy(q, tie_tol)
    del q
    while nxt_keep is not None:
        i, step = nxt_keep
        values[i] = v + (step - k - 1) * gain
        policy[i], n_opt[i] = pi, n
        nxt_keep = next(kept, None)


def _progress(enabled: bool, total: int, desc: str):
    if not enabled or total < 1:
        return None
    from tqdm import tqdm

    return tqdm(total=total, desc=desc, unit="step", leave=False, mininterval=0.5)


def _check_tie_tol(tie_tol: float) -> None:
    check_value("tie_tol (the tie tolerance)", tie_tol, low=0, high=1, high_open=True)


@dataclass
class DiscountedResult:
    values: np.ndarray  # (S,)
    policy: np.ndarray  # (S,)
    n_optimal: np.ndarray
    iterations: int
    residual: float  # final Bellman residual max_s |T V - V|
    method: str
    info: dict = field(default_factory=dict)
    converged: bool = True  # False: stopped at the iteration cap (see ``info["reason"]``)


def _check_gamma(gamma: float) -> None:
    check_value("gamma", gamma, low=0, high=1, high_open=True)


def _check_count(value, name: str) -> int:
    return int(check_value(name, value, integer=True, low=1))


def discounted_bytes(n_states: int, method: str, itemsize: int = 8) -> int:
    """Estimated peak memory of a discounted solver on ``n_states`` cells."""
    table = 2 * 5 * n_states * itemsize + 3 * n_states  # (A, S) table, its reordered copy
    if method == "value":
        return 6 * n_states * itemsize + table
    if method == "qlearning":
        return 5 * n_states * (4 * itemsize + 2 * 8) + table
    # the sparse P_pi (COO, CSR, CSC: 4 outcomes per state) and, exact, the LU factors of a
    # 2-D grid Laplacian-like matrix (fill-in about 8 log2(S) entries per column, 12 B each)
    sparse = 3 * 4 * n_states * (itemsize + 8)
    lu = 8 * max(1.0, math.log2(n_states)) * 12 * n_states if method == "policy" else 0
    return int(sparse + lu + table)


def bellman_residual(mdp: GridMDP, v: np.ndarray, gamma: float) -> float:
    return float(np.abs(mdp.rewards + gamma * mdp.backup(v) - v).max())


def value_iteration(mdp: GridMDP, gamma: float = 0.8, tol: float = 1e-8,
                    max_iter: int = 100_000, tie_tol: float = TIE_TOL, *,
                    progress: bool = False) -> DiscountedResult:
    """Discounted value iteration until the sup-norm change is below ``tol``, at most
    ``max_iter`` sweeps; ``converged`` says which of the two ended it."""
    _check_gamma(gamma)
    check_value("tol", tol, low=0, low_open=True)
    max_iter = _check_count(max_iter, "max_iter")
    _check_tie_tol(tie_tol)
    memory.check(discounted_bytes(mdp.n_states, "value", mdp.rewards.itemsize),
                 f"value iteration on {mdp.shape[0]} x {mdp.shape[1]} cells")
    r2 = mdp.rewards.reshape(mdp.shape)
    pads = (PaddedGrid(mdp.shape, r2.dtype), PaddedGrid(mdp.shape, r2.dtype))
    fused = FusedBackup(mdp)
    diff = np.empty(mdp.shape, dtype=r2.dtype)
    pads[0].inner[...] = r2
    residual, it, cur = math.inf, 0, pads[0]
    bar = _progress(progress, max_iter, "value iteration")
    for it in range(1, max_iter + 1):
        cur, new = pads[(it + 1) % 2], pads[it % 2]
        cur.fill_border()
        fused.max_expected(cur, new.inner, scale=gamma, add=r2)
        np.subtract(new.inner, cur.inner, out=diff)
        residual = float(np.abs(diff, out=diff).max())
        cur = new
        if bar is not None:
            bar.update(1)
        if residual < tol:
            break
    if bar is not None:
        bar.close()
    converged = residual < tol
    v = cur.inner.reshape(-1).copy()
    q = mdp.expected(v)
    q *= gamma
    q += mdp.rewards
    pi, n, _ = greedy(q, tie_tol)
    info = {} if converged else {"reason": (
        f"stopped at the iteration cap ({max_iter}) with change {residual:.3g} >= tol {tol:g}")}
    return DiscountedResult(v, pi, n, it, bellman_residual(mdp, v, gamma), "value", info,
                            converged)


def transition_matrix(mdp: GridMDP, policy: np.ndarray):
    """Sparse P_pi (S x S, ``scipy.sparse.csr_matrix``) of a deterministic policy."""
    import scipy.sparse as sp

    s = np.arange(mdp.n_states)
    k = mdp.prob.shape[1]
    rows = np.repeat(s[None, :], k, axis=0).ravel()
    cols = mdp.next_state[policy, :, s].T.ravel()
    vals = mdp.prob[policy, :, s].T.ravel()
    return sp.csr_matrix((vals, (rows, cols)), shape=(mdp.n_states, mdp.n_states))


def evaluate_policy(mdp: GridMDP, policy: np.ndarray, gamma: float, *, exact: bool = True,
                    tol: float = 1e-10, max_iter: int = 100_000) -> np.ndarray:
    """V_pi: exact by a sparse linear solve of (I - gamma P_pi) V = r, or iteratively."""
    if exact:
        import scipy.sparse as sp
        import scipy.sparse.linalg as spla

        a = sp.identity(mdp.n_states, format="csc") - gamma * transition_matrix(mdp, policy).tocsc()
        return spla.spsolve(a, mdp.rewards)
    v = mdp.rewards.copy()
    s = np.arange(mdp.n_states)
    for _ in range(max_iter):
        v_new = mdp.rewards + gamma * np.sum(mdp.prob[policy, :, s] * v[mdp.next_state[policy, :, s]],
                                             axis=1)
        if np.abs(v_new - v).max() < tol:
            return v_new
        v = v_new
    return v


def policy_iteration(mdp: GridMDP, gamma: float = 0.8, *, exact: bool = True,
                     max_iter: int = 1000, tie_tol: float = TIE_TOL) -> DiscountedResult:
    """Howard's policy iteration; stops when the greedy policy no longer changes (converged)
    or after ``max_iter`` improvements (not converged)."""
    _check_gamma(gamma)
    max_iter = _check_count(max_iter, "max_iter")
    _check_tie_tol(tie_tol)
    method = "policy" + ("" if exact else "-iterative")
    memory.check(discounted_bytes(mdp.n_states, method, mdp.rewards.itemsize),
                 f"policy iteration on {mdp.shape[0]} x {mdp.shape[1]} cells",
                 "value iteration needs far less")
    converged = False
    policy = np.full(mdp.n_states, 4, dtype=np.int8)
    it = 0
    for it in range(1, max_iter + 1):
        v = evaluate_policy(mdp, policy, gamma, exact=exact)
        q = mdp.rewards + gamma * mdp.expected(v)
        new, _, best = greedy(q, tie_tol, count=False)
        # keep the current action where it is still optimal (prevents cycling among ties)
        tol = tie_tol * max(1.0, float(np.abs(best).max()))
        still = q[policy, np.arange(mdp.n_states)] >= best - tol
        new = np.where(still, policy, new).astype(np.int8)
        if np.array_equal(new, policy):
            converged = True
            break
        policy = new
    v = evaluate_policy(mdp, policy, gamma, exact=exact)
    q = mdp.rewards + gamma * mdp.expected(v)
    pi, n, _ = greedy(q, tie_tol)
    info = {} if converged else {
        "reason": f"the policy still changed after the iteration cap ({max_iter})"}
    return DiscountedResult(v, pi, n, it, bellman_residual(mdp, v, gamma), method, info,
                            converged)


def q_learning(mdp: GridMDP, gamma: float = 0.8, *, rng: np.random.Generator,
               sweeps: int = 3000, lr0: float = 1.0, tie_tol: float = TIE_TOL) -> DiscountedResult:
    """Model-free Q-learning from sampled transitions (the answer to 5.2e without a model).

    Synchronous ("generative model") Q-learning: each sweep samples one next state for every
    (state, action) pair from the environment and applies
    Q(s,a) += lr_n (r(s) + gamma max_a' Q(s',a') - Q(s,a)) with lr_n = lr0 / n^0.6.
    Only sampled transitions are used, never the probabilities.
    """
    _check_gamma(gamma)
    sweeps = _check_count(sweeps, "sweeps")
    _check_tie_tol(tie_tol)
    if not isinstance(rng, np.random.Generator):
        raise InputError(f"rng must be a numpy.random.Generator, got {type(rng).__name__}")
    memory.check(discounted_bytes(mdp.n_states, "qlearning", 8),
                 f"Q-learning on {mdp.shape[0]} x {mdp.shape[1]} cells")
    a_count, s_count = mdp.n_actions, mdp.n_states
    q = np.zeros((a_count, s_count))
    states = np.tile(np.arange(s_count), a_count)
    actions = np.repeat(np.arange(a_count), s_count)
    for n in range(1, sweeps + 1):
        nxt = mdp.sample(states, actions, rng)
        target = mdp.rewards[states] + gamma * q.max(axis=0)[nxt]
        lr = lr0 / n**0.6
        q += lr * (target.reshape(a_count, s_count) - q)
    pi, n_opt, _ = greedy(q, tie_tol * 1e3)
    v = q.max(axis=0)
    return DiscountedResult(v, pi, n_opt, sweeps, bellman_residual(mdp, v, gamma), "qlearning",
                            {"q": q})
