"""The grid MDP: a map, rewards per cell and a transition model, stored without any S x S matrix.

Actions (IDs): 0 down (row + 1), 1 right (col + 1), 2 up (row - 1), 3 left (col - 1), 4 stay.
A move into the outer wall leaves the robot where it is. The reward of the state an action
starts in is collected at that instant (rewards depend on the state only).

The transition model is the same in every cell: action a ends in the move ``outcome[a, k]``
with probability ``prob_ak[a, k]`` (K = 1 outcome deterministic, 4 noisy: intended, the two
perpendicular slips, no move). So a Bellman backup needs no transition table at all: the
expected next value of every move is a shifted copy of the value grid (a stencil), with the
edge rows and columns repeated for the walls (:meth:`GridMDP.expected`, :meth:`GridMDP.backup`).
The general sparse form (``targets`` (5, S) next-state indices, ``prob`` (A, K, S),
``next_state`` (A, K, S)) is available on demand for code that wants explicit transitions
(policy evaluation's sparse matrix, sampling, tests); it is built on first use.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import cached_property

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
        if any(not isinstance(v, (int, float)) or isinstance(v, bool) for v in vals):
            raise InputError(f"transition probabilities must be numbers, got {vals!r}")
        if any(not math.isfinite(v) or v < 0 for v in vals):
            raise InputError("transition probabilities must be finite and >= 0, got intended "
                             f"{self.intended:g}, perpendicular {self.perpendicular:g}, stay "
                             f"{self.stay:g}")
        total = self.intended + 2 * self.perpendicular + self.stay
        if abs(total - 1.0) > 1e-9:
            raise InputError(
                f"transition probabilities must sum to 1: intended {self.intended:g} + "
                f"2 x perpendicular {self.perpendicular:g} + stay {self.stay:g} = {total:.6g}"
            )


@dataclass(frozen=True, eq=False)
class GridMDP:
    """A grid MDP: the map ``grid`` (rows, cols), ``rewards`` (S,) and the ``noise`` model
    (None: deterministic). States are cells in row-major order, ``s = row * cols + col``."""

    shape: tuple[int, int]
    grid: np.ndarray
    rewards: np.ndarray
    noise: Noise | None

    @property
    def n_states(self) -> int:
        return self.shape[0] * self.shape[1]

    @property
    def n_actions(self) -> int:
        return len(ACTIONS)

    def state(self, row: int, col: int) -> int:
        return row * self.shape[1] + col

    # -- the transition model, the same in every cell ------------------------------------------
    @cached_property
    def outcome(self) -> np.ndarray:
        """(A, K) the move (an action ID) of outcome k of action a."""
        if self.noise is None:
            return np.arange(len(ACTIONS))[:, None]
        out = np.empty((len(ACTIONS), 4), dtype=np.int64)
        for a in range(4):
            out[a] = (a, *PERPENDICULAR[a], 4)
        out[4] = 4  # stay is deterministic
        return out

    @cached_property
    def prob_ak(self) -> np.ndarray:
        """(A, K) probability of outcome k of action a (the same in every state)."""
        if self.noise is None:
            return np.ones((len(ACTIONS), 1), dtype=self.rewards.dtype)
        n = self.noise
        p = np.empty((len(ACTIONS), 4), dtype=self.rewards.dtype)
        p[:4] = (n.intended, n.perpendicular, n.perpendicular, n.stay)
        p[4] = (1.0, 0.0, 0.0, 0.0)
        return p

    @property
    def prob(self) -> np.ndarray:
        """(A, K, S) probabilities per state: a read-only broadcast view, no memory per state."""
        return np.broadcast_to(self.prob_ak[:, :, None], (*self.prob_ak.shape, self.n_states))

    @cached_property
    def targets(self) -> np.ndarray:
        """(5, S) int32 next state of each deterministic move, walls keeping the robot in place
        (built on first use: 20 bytes per state)."""
        rows, cols = self.shape
        r, c = np.divmod(np.arange(rows * cols), cols)
        out = np.empty((len(ACTIONS), rows * cols), dtype=np.int32)
        for a, (dr, dc) in ARROWS.items():
            nr, nc = r + dr, c + dc
            inside = (nr >= 0) & (nr < rows) & (nc >= 0) & (nc < cols)
            out[a] = np.where(inside, nr * cols + nc, r * cols + c)
        return out

    @property
    def next_state(self) -> np.ndarray:
        """(A, K, S) next-state indices (materialized on demand)."""
        return self.targets[self.outcome]

    # -- Bellman backups by stencils ---------------------------------------------------------
    def expected(self, v: np.ndarray) -> np.ndarray:
        """E[v(s') | s, a] for every action and state: (A, S)."""
        pad = PaddedGrid(self.shape, np.result_type(v, self.rewards))
        pad.inner[...] = v.reshape(self.shape)
        pad.fill_border()
        return self.expected_padded(pad)

    def expected_padded(self, pad: PaddedGrid) -> np.ndarray:
        """:meth:`expected` of the values in a :class:`PaddedGrid` whose border is filled.

        Noisy: Q_a = p_i v_a + (p_p (v_left + v_right) + p_s v) for the vertical moves a, and
        the same with up/down slips for the horizontal ones (the bracket computed once)."""
        out = np.empty((self.n_actions, self.n_states), dtype=pad.inner.dtype)
        q = out.reshape(self.n_actions, *self.shape)
        down, right, up, left = pad.moves()
        v, n = pad.inner, self.noise
        if n is None:
            for a, mv in enumerate((down, right, up, left, v)):
                q[a] = mv
            return out
        side = q[4]  # scratch until the end
        stay_term = v * n.stay if n.stay else None
        for (a1, m1), (a2, m2), (s1, s2) in (((0, down), (2, up), (left, right)),
                                             ((1, right), (3, left), (down, up))):
            _slips(s1, s2, stay_term, n, side)
            np.multiply(m1, n.intended, out=q[a1])
            q[a1] += side
            np.multiply(m2, n.intended, out=q[a2])
            q[a2] += side
        q[4] = v
        return out

    def backup(self, v: np.ndarray) -> np.ndarray:
        """max_a E[v(s') | s, a]: (S,), without forming the (A, S) table."""
        pad = PaddedGrid(self.shape, np.result_type(v, self.rewards))
        pad.inner[...] = v.reshape(self.shape)
        pad.fill_border()
        out = np.empty(self.shape, dtype=pad.inner.dtype)
        FusedBackup(self).max_expected(pad, out)
        return out.reshape(-1)

    def sample(self, state: np.ndarray, action: np.ndarray, rng: np.random.Generator) -> np.ndarray:
        """Sample next states for arrays of (state, action) pairs."""
        p = self.prob_ak[action]  # (n, K)
        u = rng.random(len(state))[:, None]
        k = np.minimum((u > np.cumsum(p, axis=1)).sum(axis=1), p.shape[1] - 1)
        return self.targets[self.outcome[action, k], state]


class PaddedGrid:
    """A (rows + 2, cols + 2) buffer whose border repeats the edge cells: the shifted views of
    the interior are the next-state values of the four moves (a wall keeps the robot)."""

    def __init__(self, shape: tuple[int, int], dtype):
        rows, cols = shape
        self.buf = np.empty((rows + 2, cols + 2), dtype=dtype)
        self.inner = self.buf[1:-1, 1:-1]

    def fill_border(self) -> None:
        b = self.buf
        b[0, 1:-1] = b[1, 1:-1]
        b[-1, 1:-1] = b[-2, 1:-1]
        b[1:-1, 0] = b[1:-1, 1]
        b[1:-1, -1] = b[1:-1, -2]

    def moves(self):
        b = self.buf
        return b[2:, 1:-1], b[1:-1, 2:], b[:-2, 1:-1], b[1:-1, :-2]  # down, right, up, left


#: cells per block of the fused backup: its few scratch arrays stay in the CPU's cache
BLOCK_CELLS = 1 << 14


class FusedBackup:
    """The fused backup max_a E[v(s')] of the homework's noise model with scratch buffers.

    Down and up share their slips (left/right) and no-move term, so
    max(Q_down, Q_up) = p_i max(v_down, v_up) + p_p (v_left + v_right) + p_s v, and the same
    for left/right: two maxima and two sums of shifted views instead of the (A, S) table.
    The grid is swept in blocks of rows (about :data:`BLOCK_CELLS` cells) so that the
    intermediate arrays stay in cache instead of streaming through memory."""

    def __init__(self, mdp: GridMDP, block_cells: int = BLOCK_CELLS):
        self.mdp = mdp
        rows, cols = mdp.shape
        self.block = max(1, min(rows, block_cells // cols))
        self.t = [np.empty((self.block, cols), dtype=mdp.rewards.dtype) for _ in range(4)]

    def max_expected(self, pad: PaddedGrid, out: np.ndarray, scale: float | None = None,
                     add: np.ndarray | None = None) -> np.ndarray:
        """``out`` (rows, cols) = max_a E[v(s') | s, a] of the values in ``pad`` (border
        filled), times ``scale``, plus ``add`` (rows, cols) where given. The maximum equals,
        bit for bit, the maximum over :meth:`GridMDP.expected_padded` (rounding is monotone,
        so p_i max(x, y) + c = max(p_i x + c, p_i y + c) exactly)."""
        b, n = pad.buf, self.mdp.noise
        rows = out.shape[0]
        for r0 in range(0, rows, self.block):
            r1 = min(rows, r0 + self.block)
            t1, t2, t3, sv = (t[:r1 - r0] for t in self.t)
            down, up = b[r0 + 2:r1 + 2, 1:-1], b[r0:r1, 1:-1]
            right, left, v = b[r0 + 1:r1 + 1, 2:], b[r0 + 1:r1 + 1, :-2], b[r0 + 1:r1 + 1, 1:-1]
            o = out[r0:r1]
            if n is None:
                np.maximum(down, up, out=t1)
                np.maximum(left, right, out=t2)
                np.maximum(t1, t2, out=t1)
            else:
                np.maximum(down, up, out=t1)  # vertical moves: the better intended move
                t1 *= n.intended
                stay_term = np.multiply(v, n.stay, out=sv) if n.stay else None
                t1 += _slips(left, right, stay_term, n, t3)
                np.maximum(left, right, out=t2)  # horizontal moves
                t2 *= n.intended
                t2 += _slips(down, up, stay_term, n, t3)
                np.maximum(t1, t2, out=t1)
            np.maximum(t1, v, out=o)  # stay
            if scale is not None:
                o *= scale
            if add is not None:
                o += add[r0:r1]
        return out


def _slips(a: np.ndarray, b: np.ndarray, stay_term: np.ndarray | None, n: Noise,
           out: np.ndarray) -> np.ndarray:
    """``out`` = p_p (a + b) + p_s v (``stay_term`` = p_s v, None when p_s = 0): the
    perpendicular slips and the no-move outcome, with no temporary arrays."""
    np.add(a, b, out=out)
    out *= n.perpendicular
    if stay_term is not None:
        out += stay_term
    return out


def build(grid: np.ndarray, *, noise: Noise | None = None, rewards: dict | None = None,
          dtype=np.float64) -> GridMDP:
    """The MDP of a map: deterministic when ``noise`` is None, else the homework's noisy model."""
    grid = np.asarray(grid)
    if grid.ndim != 2 or grid.size == 0:
        raise InputError(f"a map is a non-empty 2-D grid of symbols, got shape {grid.shape}")
    if noise is not None and not isinstance(noise, Noise):
        raise InputError(f"noise must be a gridworld Noise or None, got {type(noise).__name__}")
    shape = (int(grid.shape[0]), int(grid.shape[1]))
    r = reward_grid(grid, rewards).reshape(-1).astype(dtype)
    return GridMDP(shape, grid, r, noise)
