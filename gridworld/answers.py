"""The homework's questions (5.2a-e) answered by computation on a run's own data.

Everything here works on the map, values and policies a run wrote (``summary.json``, see
:func:`mdp_of`), so the report's sentences stay true when the map, the rewards or the noise
change: which cells change between two policies, the route a policy takes and what it
crosses, the Q values behind a choice, the horizon at which a state's action changes, why
noisy actions stay.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from gridworld import solvers
from gridworld.maps import SYMBOLS
from gridworld.mdp import ACTIONS, GridMDP, Noise, build
from robokit.errors import InputError


def horizon_sweep(mdp: GridMDP, row: int, col: int, max_horizon: int = 30,
                  tie_tol: float = solvers.TIE_TOL) -> dict:
    """Action in state (row, col) (0-based) for every T = 1..max_horizon, and where it changes.

    One backward induction to max_horizon gives every shorter horizon's first action: the
    policy with T steps left is the first action of a T-step problem.
    """
    rows, cols = mdp.shape
    if not (0 <= row < rows and 0 <= col < cols):
        raise InputError(f"state ({row + 1},{col + 1}) is outside the {rows} x {cols} map (rows "
                         "and columns count from 1)")
    res = solvers.finite_horizon(mdp, max_horizon, tie_tol)
    s = mdp.state(row, col)
    actions = [int(a) for a in res.policy[:, s]]  # steps 1..max_horizon
    ties = [int(n) for n in res.n_optimal[:, s]]
    changes = [k for k in range(2, max_horizon + 1) if actions[k - 1] != actions[k - 2]]
    return {
        "state_1based": [row + 1, col + 1],
        "horizons": list(range(1, max_horizon + 1)),
        "actions": actions,
        "action_names": [ACTIONS[a] for a in actions],
        "n_optimal": ties,
        "changes_at": changes,
        "values": [float(v) for v in res.values[:, s]],
    }


def action_counts(policy: np.ndarray) -> dict:
    counts = np.bincount(np.asarray(policy).ravel(), minlength=len(ACTIONS))
    return {ACTIONS[a]: int(c) for a, c in enumerate(counts)}


# ---------------------------------------------------------------- a run's data
def mdp_of(summary: dict) -> GridMDP:
    """The MDP a run solved, rebuilt from its summary (map rows, reward overrides, noise)."""
    st = summary["settings"]
    grid = np.array([list(row) for row in summary["grid"]])
    noise = Noise(**st["noise"]) if st["noise"] else None
    return build(grid, noise=noise, rewards=st["rewards_override"])


def cell(s: int | tuple[int, int], mdp: GridMDP) -> str:
    """'(row,col)' counted from 1, of a state index or a 0-based (row, col)."""
    r, c = divmod(s, mdp.shape[1]) if isinstance(s, (int, np.integer)) else s
    return f"({r + 1},{c + 1})"


def q_values(mdp: GridMDP, next_values: np.ndarray, gamma: float = 1.0) -> np.ndarray:
    """Q(s, a) = r(s) + gamma E[V(s') | s, a], (A, S): with V the discounted values (gamma), or
    the values with one step fewer left (finite horizon, gamma 1)."""
    return mdp.rewards[None, :] + gamma * mdp.expected(np.asarray(next_values, float).ravel())


@dataclass(frozen=True)
class Change:
    """A cell whose action differs between two policies, with the Q values of both actions
    under the second policy's problem."""

    state: int
    before: int
    after: int
    q_before: float
    q_after: float


def changes(mdp: GridMDP, before: np.ndarray, after: np.ndarray, q_after: np.ndarray
            ) -> list[Change]:
    """Every cell whose action differs between the policies ``before`` and ``after`` (each
    (rows, cols) or (S,)), with ``q_after`` (A, S) of the problem ``after`` solves."""
    b, a = np.asarray(before).ravel(), np.asarray(after).ravel()
    return [Change(int(s), int(b[s]), int(a[s]), float(q_after[b[s], s]), float(q_after[a[s], s]))
            for s in np.flatnonzero(a != b)]


def finite_policies(mdp: GridMDP, horizon: int) -> solvers.FiniteResult:
    """The finite-horizon solution at every step left 1..horizon (for routes and Q values)."""
    return solvers.finite_horizon(mdp, horizon)


def route(mdp: GridMDP, start: int, policy_at, steps: int) -> list[int]:
    """States visited from ``start`` when every move succeeds: ``policy_at(k)`` is the (S,)
    policy with k steps left (k = steps, steps - 1, ..., 1). Stops when the robot stays."""
    if mdp.noise is not None:
        raise InputError("a route is traced with deterministic moves; this MDP is noisy")
    path, s = [start], start
    for k in range(steps, 0, -1):
        a = int(policy_at(k)[s])
        if a == ACTIONS.index("stay"):
            break
        s = int(mdp.targets[a, s])
        path.append(s)
    return path


def crossed(mdp: GridMDP, path: list[int]) -> dict[str, list[int]]:
    """The states of ``path`` (after the start) by the name of their symbol, empty cells left
    out."""
    out: dict[str, list[int]] = {}
    for s in path[1:]:
        sym = str(mdp.grid.ravel()[s])
        if sym != ".":
            out.setdefault(SYMBOLS[sym], []).append(s)
    return out


def stay_profile(mdp: GridMDP, policy: np.ndarray) -> dict[str, int]:
    """How many cells stay, and how many of those are dirt or border a danger cell."""
    grid = mdp.grid
    stay = np.asarray(policy) == ACTIONS.index("stay")
    danger = grid == "O"
    pad = np.pad(danger, 1)
    near = pad[:-2, 1:-1] | pad[2:, 1:-1] | pad[1:-1, :-2] | pad[1:-1, 2:]
    return {"stay": int(stay.sum()), "stay_on_dirt": int((stay & (grid == "D")).sum()),
            "stay_near_danger": int((stay & near & ~danger).sum()),
            "cells": int(grid.size)}


def discounted_bound(mdp: GridMDP, gamma: float) -> float:
    """The largest discounted return: the largest reward collected forever, r_max / (1 - g)."""
    return float(mdp.rewards.max() / (1.0 - gamma))
