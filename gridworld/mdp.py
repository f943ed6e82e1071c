"""The grid MDP with sparse transitions.

Actions (IDs): 0 down (row + 1), 1 right (col + 1), 2 up (row - 1), 3 left (col - 1), 4 stay.
A move into the outer wall leaves the robot where it is. The reward of the state an action
starts in is collected at that instant (rewards depend on the state only).

Transitions are stored sparsely, never as a dense S x S matrix: for every action a and outcome
k = 0..K-1 (K = 1 deterministic, 4 noisy) the probability ``prob[a, k, s]`` and the next state
``next_state[a, k, s] = targets[outcome[a, k], s]``. Outcomes that several actions share (the
five moves) are stored once in ``targets`` (U, S), so a Bellman backup gathers U arrays instead
of A K. Memory is O((U + A K) S).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from gridworld.maps import reward_grid
from robokit.errors import InputError

ACTIONS = ("down", "right", "up", "left", "stay")
ARROWS = {0: (1, 0), 1: (0, 1), 2: (-1, 0), 3: (0, -1), 4: (0, 0)}  # (d_row, d_col)
PERPENDICULAR = {0: (1, 3), 1: (0, 2), 2: (1, 3), 3: (0, 2)}  # left/right for up/down, ...


@dataclass(frozen=True)
class Noise:
    """The homework's noisy model: intended move, each perpendicular move, no move.

    ``stay`` itself is always deterministic. Probabilities must be >= 0 and sum to 1.
    """

    intended: float = 0.7
    perpendicular: float = 0.1  # each of the two
    stay: float = 0.1

    def __post_init__(self):
        vals = (self.intended, self.perpendicular, self.stay)
        if any(not math.isfinite(v) or v < 0 for v in vals):
            raise InputError(f"transition probabilities must be >= 0, got {vals}")
        total = self.intended + 2 * self.perpendicular + self.stay
        if abs(total - 1.0) > 1e-9:
            raise InputError(
                f"transition probabilities must sum to 1: intended {self.intended} + "
                f"2 x perpendicular {self.perpendicular} + stay {self.stay} = {total:.6g}"
            )


@dataclass(frozen=True)
class GridMDP:
    """A grid MDP: rewards (S,), targets (U, S) int32, outcome (A, K) int, prob (A, K, S)."""

    shape: tuple[int, int]
    grid: np.ndarray
    rewards: np.ndarray
    targets: np.ndarray
    outcome: np.ndarray
    prob: np.ndarray
    noise: Noise | None

    @property
    def next_state(self) -> np.ndarray:
        """(A, K, S) next-state indices (materialized on demand)."""
        return self.targets[self.outcome]

    @property
    def n_states(self) -> int:
        return self.shape[0] * self.shape[1]

    @property
    def n_actions(self) -> int:
        return len(ACTIONS)

    def state(self, row: int, col: int) -> int:
        return row * self.shape[1] + col

    def expected(self, v: np.ndarray) -> np.ndarray:
        """E[v(s') | s, a] for every action and state: (A, S)."""
        g = v[self.targets]  # (U, S): one gather per distinct outcome
        out = np.empty((self.n_actions, self.n_states), dtype=np.result_type(v, self.prob))
        for a in range(self.n_actions):
            ks = self.active[a]
            acc = self.prob[a, ks[0]] * g[self.outcome[a, ks[0]]]
            for k in ks[1:]:
                acc += self.prob[a, k] * g[self.outcome[a, k]]
            out[a] = acc
        return out

    @property
    def active(self) -> list[list[int]]:
        """Per action, the outcomes with nonzero probability somewhere."""
        return [[k for k in range(self.prob.shape[1]) if self.prob[a, k].any()] or [0]
                for a in range(self.n_actions)]

    def sample(self, state: np.ndarray, action: np.ndarray, rng: np.random.Generator) -> np.ndarray:
        """Sample next states for arrays of (state, action) pairs."""
        p = self.prob[action, :, state]  # (n, K)
        u = rng.random(len(state))[:, None]
        k = np.minimum((u > np.cumsum(p, axis=1)).sum(axis=1), p.shape[1] - 1)
        return self.targets[self.outcome[action, k], state]


def _moves(shape: tuple[int, int]) -> np.ndarray:
    """Next state of each deterministic move, (5, S), walls keeping the robot in place."""
    rows, cols = shape
    r, c = np.divmod(np.arange(rows * cols), cols)
    out = np.empty((len(ACTIONS), rows * cols), dtype=np.int32)
    for a, (dr, dc) in ARROWS.items():
        nr, nc = r + dr, c + dc
        inside = (nr >= 0) & (nr < rows) & (nc >= 0) & (nc < cols)
        out[a] = np.where(inside, nr * cols + nc, r * cols + c)
    return out


def build(grid: np.ndarray, *, noise: Noise | None = None, rewards: dict | None = None,
          dtype=np.float64) -> GridMDP:
    """The MDP of a map: deterministic when ``noise`` is None, else the homework's noisy model."""
    grid = np.asarray(grid)
    shape = (int(grid.shape[0]), int(grid.shape[1]))
    r = reward_grid(grid, rewards).reshape(-1).astype(dtype)
    moves = _moves(shape)
    s_count = moves.shape[1]
    if noise is None:
        outcome = np.arange(len(ACTIONS))[:, None]
        prob = np.ones((len(ACTIONS), 1, s_count), dtype=dtype)
    else:
        outcome = np.empty((len(ACTIONS), 4), dtype=np.int64)
        prob = np.empty((len(ACTIONS), 4, s_count), dtype=dtype)
        for a in range(4):
            p1, p2 = PERPENDICULAR[a]
            outcome[a] = (a, p1, p2, 4)
            prob[a] = np.array([noise.intended, noise.perpendicular, noise.perpendicular,
                                noise.stay], dtype=dtype)[:, None]
        outcome[4] = 4  # stay is deterministic
        prob[4] = 0.0
        prob[4, 0] = 1.0
    return GridMDP(shape, grid, r, moves, outcome, prob, noise)
