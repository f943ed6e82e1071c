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
import scipy.sparse as sp
import scipy.sparse.linalg as spla

from gridworld.mdp import GridMDP
from robokit.errors import InputError

TIE_TOL = 1e-9
TIE_ORDER = (4, 0, 1, 2, 3)  # preference among equally good actions


def greedy(q: np.ndarray, tie_tol: float = TIE_TOL, count: bool = True
           ) -> tuple[np.ndarray, np.ndarray | None, np.ndarray]:
    """Greedy policy (S,) from Q (A, S) by the tie rule, the number of optimal actions (S,)
    (None unless ``count``), and the values max_a Q (S,)."""
    q_ord = q[list(TIE_ORDER)]
    best = q_ord.max(axis=0)
    tol = tie_tol * max(1.0, float(np.abs(best).max(initial=0.0)))
    optimal = q_ord >= best - tol
    pi = np.asarray(TIE_ORDER, dtype=np.int8)[np.argmax(optimal, axis=0)]
    n = optimal.sum(axis=0).astype(np.int8) if count else None
    return pi, n, best


@dataclass
class FiniteResult:
    """values[k] and policy[k] for k = 0..T steps left (index 0 unused, all zeros)."""

    values: np.ndarray  # (T+1, S)
    policy: np.ndarray  # (T+1, S) int8
    n_optimal: np.ndarray  # (T+1, S)
    horizon: int
    steps_left: int | None = None  # set when only the last step was kept

    def at(self, k: int | None = None) -> tuple[np.ndarray, np.ndarray]:
        k = self.horizon if k is None else k
        if not 1 <= k <= self.horizon:
            raise InputError(f"steps left must be in 1..{self.horizon}, got {k}")
        return self.values[k], self.policy[k]


def finite_horizon(mdp: GridMDP, horizon: int = 15, tie_tol: float = TIE_TOL,
                   keep_all: bool = True) -> FiniteResult:
    """Finite-horizon value iteration (backward induction) for T = ``horizon`` rewards.

    ``keep_all=False`` keeps only the last step (T steps left) and computes the policy there
    alone: O(S) memory instead of O(T S).
    """
    if horizon < 1:
        raise InputError(f"horizon must be >= 1, got {horizon}")
    s = mdp.n_states
    rows = horizon + 1 if keep_all else 2
    values = np.zeros((rows, s), dtype=mdp.rewards.dtype)
    policy = np.full((rows, s), 4, dtype=np.int8)
    n_opt = np.full((rows, s), mdp.n_actions, dtype=np.int8)
    v = mdp.rewards.copy()
    values[1] = v
    for k in range(2, horizon + 1):
        q = mdp.expected(v)
        q += mdp.rewards
        if keep_all or k == horizon:
            pi, n, v = greedy(q, tie_tol)
            i = k if keep_all else 1
            values[i], policy[i], n_opt[i] = v, pi, n
        else:
            v = q.max(axis=0)
    if not keep_all:  # only T steps left, stored at index 1
        out = FiniteResult(values, policy, n_opt, 1)
        out.steps_left = horizon
        return out
    return FiniteResult(values, policy, n_opt, horizon)


@dataclass
class DiscountedResult:
    values: np.ndarray  # (S,)
    policy: np.ndarray  # (S,)
    n_optimal: np.ndarray
    iterations: int
    residual: float  # final Bellman residual max_s |T V - V|
    method: str
    info: dict = field(default_factory=dict)


def _check_gamma(gamma: float) -> None:
    if not (math.isfinite(gamma) and 0 <= gamma < 1):
        raise InputError(f"gamma must be in [0, 1), got {gamma}")


def bellman_residual(mdp: GridMDP, v: np.ndarray, gamma: float) -> float:
    return float(np.abs(mdp.rewards + gamma * mdp.expected(v).max(axis=0) - v).max())


def value_iteration(mdp: GridMDP, gamma: float = 0.8, tol: float = 1e-8,
                    max_iter: int = 100_000, tie_tol: float = TIE_TOL) -> DiscountedResult:
    """Discounted value iteration until the Bellman residual is below ``tol`` (sup norm)."""
    _check_gamma(gamma)
    v = mdp.rewards.copy()
    residual, it = math.inf, 0
    for it in range(1, max_iter + 1):
        v_new = mdp.rewards + gamma * mdp.expected(v).max(axis=0)
        residual = float(np.abs(v_new - v).max())
        v = v_new
        if residual < tol:
            break
    q = mdp.rewards + gamma * mdp.expected(v)
    pi, n, _ = greedy(q, tie_tol)
    return DiscountedResult(v, pi, n, it, bellman_residual(mdp, v, gamma), "value")


def transition_matrix(mdp: GridMDP, policy: np.ndarray) -> sp.csr_matrix:
    """Sparse P_pi (S x S) of a deterministic policy."""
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
    """Howard's policy iteration; stops when the greedy policy no longer changes."""
    _check_gamma(gamma)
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
            break
        policy = new
    v = evaluate_policy(mdp, policy, gamma, exact=exact)
    q = mdp.rewards + gamma * mdp.expected(v)
    pi, n, _ = greedy(q, tie_tol)
    return DiscountedResult(v, pi, n, it, bellman_residual(mdp, v, gamma),
                            "policy" + ("" if exact else "-iterative"))


def q_learning(mdp: GridMDP, gamma: float = 0.8, *, rng: np.random.Generator,
               sweeps: int = 3000, lr0: float = 1.0, tie_tol: float = TIE_TOL) -> DiscountedResult:
    """Model-free Q-learning from sampled transitions (the answer to 5.2e without a model).

    Synchronous ("generative model") Q-learning: each sweep samples one next state for every
    (state, action) pair from the environment and applies
    Q(s,a) += lr_n (r(s) + gamma max_a' Q(s',a') - Q(s,a)) with lr_n = lr0 / n^0.6.
    Only sampled transitions are used, never the probabilities.
    """
    _check_gamma(gamma)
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
