"""Grid maps: the homework's apartment, a plain-text map format, rewards per symbol.

Map files are plain text, one row per line, one symbol per cell (spaces between symbols are
allowed and ignored; ``#`` starts a comment line):

    .  empty (reward 0)      O  danger (-1e5, passable)   D  dirt (35)
    W  water (-100)          C  cat (-3000)               T  toy (1000)
"""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np

from robokit.errors import InputError

SYMBOLS = {".": "empty", "O": "danger", "D": "dirt", "W": "water", "C": "cat", "T": "toy"}
DEFAULT_REWARDS = {".": 0.0, "O": -1e5, "D": 35.0, "W": -100.0, "C": -3000.0, "T": 1000.0}

APARTMENT = """\
. O O . . O O . . .
. . . . D O . . D .
. D . . . O . . O .
O O O O . O . O O O
D . . D . O T D . .
. O D D . O W . . .
W O . O . O D O O .
W . . O D . . O D .
. . . D C O . . D .
"""


def parse_map(text: str, source: str = "<map>") -> np.ndarray:
    """Parse map text into a (rows, cols) array of one-character symbols.

    Raises InputError naming the line and column of an unknown symbol, and rejecting empty or
    ragged maps.
    """
    rows, first_len, first_line = [], None, None
    for lineno, raw in enumerate(text.splitlines(), 1):
        if raw.lstrip().startswith("#"):
            continue
        cells = []
        for col, ch in enumerate(raw, 1):
            if ch in " \t\r":
                continue
            if ch not in SYMBOLS:
                raise InputError(
                    f"{source}: line {lineno}, column {col}: unknown symbol {ch!r}; "
                    f"valid: {' '.join(SYMBOLS)} ({', '.join(SYMBOLS.values())})"
                )
            cells.append(ch)
        if not cells:
            if rows:
                rows.append(None)  # blank line inside the map: only allowed at the end
            continue
        if rows and rows[-1] is None:
            raise InputError(f"{source}: line {lineno}: blank line inside the map")
        if first_len is None:
            first_len, first_line = len(cells), lineno
        elif len(cells) != first_len:
            raise InputError(
                f"{source}: line {lineno}: {len(cells)} cells, but line {first_line} has "
                f"{first_len} (ragged map)"
            )
        rows.append(cells)
    rows = [r for r in rows if r is not None]
    if not rows:
        raise InputError(f"{source}: empty map")
    return np.array(rows, dtype="<U1")


def load_map(path: str | os.PathLike | None) -> np.ndarray:
    """The apartment (``None``) or a map file."""
    if path is None:
        return parse_map(APARTMENT, "apartment")
    path = Path(path)
    if not path.is_file():
        raise InputError(f"{path}: no such map file")
    try:
        text = path.read_text(encoding="utf-8")
    except UnicodeDecodeError as exc:
        raise InputError(f"{path}: not a text file ({exc.reason})") from exc
    return parse_map(text, str(path))


def reward_grid(grid: np.ndarray, rewards: dict | None = None) -> np.ndarray:
    """Reward per cell (rows, cols) from the symbols; ``rewards`` overrides per symbol."""
    table = dict(DEFAULT_REWARDS)
    for k, v in (rewards or {}).items():
        if k not in SYMBOLS:
            raise InputError(f"unknown symbol {k!r} in rewards; valid: {' '.join(SYMBOLS)}")
        if not np.isfinite(v):
            raise InputError(f"reward of {k!r} must be finite, got {v}")
        table[k] = float(v)
    out = np.zeros(grid.shape)
    for sym, r in table.items():
        out[grid == sym] = r
    return out


def random_map(rows: int, cols: int, rng: np.random.Generator) -> np.ndarray:
    """A random map with the apartment's symbol frequencies (for benchmarks and tests)."""
    apt = parse_map(APARTMENT)
    syms, counts = np.unique(apt, return_counts=True)
    return rng.choice(syms, size=(rows, cols), p=counts / counts.sum())
