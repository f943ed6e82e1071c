"""The homework's questions (5.2a-e) answered by computation."""

from __future__ import annotations

import numpy as np

from gridworld import solvers
from gridworld.mdp import ACTIONS, GridMDP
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
    counts = np.bincount(policy.ravel(), minlength=len(ACTIONS))
    return {ACTIONS[a]: int(c) for a, c in enumerate(counts)}
