"""Grid maps: the homework's apartment, a plain-text map format, rewards per symbol.

Map files are plain text, one row per line, one symbol per cell (spaces between symbols are
allowed and ignored; ``#`` starts a comment line):

    .  empty (reward 0)      O  danger (-1e5, passable)   D  dirt (35)
    W  water (-100)          C  cat (-3000)               T  toy (1000)
"""

from __future__ import annotations

import os
import stat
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


_SKIP = str.maketrans("", "", " \t\r")
_VALID = np.zeros(256, dtype=bool)
_VALID[[ord(c) for c in SYMBOLS]] = True


def parse_map(text: str, source: str = "<map>") -> np.ndarray:
    """Parse map text into a (rows, cols) array of one-character symbols.

    Raises InputError naming the line and column of an unknown symbol, and rejecting empty or
    ragged maps, and text that is not a string.
    """
    if not isinstance(text, str):
        raise InputError(f"{source}: map text must be a string, got {type(text).__name__}")
    grid = _parse_fast(text)
    if grid is not None:
        return grid
    return _parse_checked(text, source)


def _parse_fast(text: str) -> np.ndarray | None:
    """The common case in whole-array operations (a 1000 x 1000 map in milliseconds); None
    when the text has anything unusual, which :func:`_parse_checked` then reports."""
    rows = [ln.translate(_SKIP) for ln in text.splitlines() if not ln.lstrip().startswith("#")]
    while rows and not rows[-1]:
        rows.pop()
    first = next((i for i, r in enumerate(rows) if r), None)
    if first is None:
        return None
    rows = rows[first:]
    width = len(rows[0])
    if any(len(r) != width for r in rows):
        return None  # ragged, or a blank line inside the map
    try:
        data = "".join(rows).encode("ascii")
    except UnicodeEncodeError:
        return None
    codes = np.frombuffer(data, dtype=np.uint8)
    if not _VALID[codes].all():
        return None
    return codes.view("S1").astype("<U1").reshape(len(rows), width)


def _parse_checked(text: str, source: str) -> np.ndarray:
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
    """The apartment (``None``) or a map file. A pipe, a FIFO or a process substitution
    (``--map <(cat m.txt)``) is read once, as it comes; a regular file is size-checked first."""
    if path is None:
        return parse_map(APARTMENT, "apartment")
    if not isinstance(path, (str, os.PathLike)):
        raise InputError(f"a map is a file path, got {type(path).__name__} {path!r}")
    path = Path(path)
    try:
        st = path.stat()
    except FileNotFoundError:
        raise InputError(f"{path}: no such map file") from None
    except OSError as exc:
        raise InputError(f"{path}: cannot read the map ({exc.strerror})") from exc
    if stat.S_ISDIR(st.st_mode):
        raise InputError(f"{path}: is a folder, not a map file")
    return parse_map(_read_text(path, st), str(path))


def _read_text(path: Path, st: os.stat_result) -> str:
    """The text of ``path``, read once (a pipe cannot be read twice), within the memory the
    machine has: parsing holds the text, its cells and the grid, about 10 bytes per byte."""
    from robokit import memory

    what = f"reading the map {path}"
    if stat.S_ISREG(st.st_mode):
        memory.check(10 * st.st_size, what)
    limit = int(memory.FRACTION * memory.available_bytes() / 10)
    try:
        with open(path, "rb") as fh:
            data = fh.read(limit + 1)
    except OSError as exc:
        raise InputError(f"{path}: cannot read the map ({exc.strerror})") from exc
    if len(data) > limit:
        memory.check(10 * len(data), what)  # refuses, naming the size
    try:
        return data.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise InputError(f"{path}: not a text file ({exc.reason})") from exc


def reward_grid(grid: np.ndarray, rewards: dict | None = None) -> np.ndarray:
    """Reward per cell (rows, cols) from the symbols; ``rewards`` overrides per symbol."""
    table = dict(DEFAULT_REWARDS)
    for k, v in (rewards or {}).items():
        if k not in SYMBOLS:
            raise InputError(f"unknown symbol {k!r} in rewards; valid: {' '.join(SYMBOLS)}")
        if not np.isfinite(v):
            raise InputError(f"reward of {k!r} must be finite, got {v}")
        table[k] = float(v)
    codes = np.zeros(256)
    for sym, r in table.items():
        codes[ord(sym)] = r
    grid = np.asarray(grid)
    if grid.dtype.kind != "U" or grid.dtype.itemsize != 4:
        grid = grid.astype("<U1")
    cp = grid.view(np.uint32)  # one-character strings are UCS-4 code points
    valid = (cp < 256) & _VALID[np.minimum(cp, 255)]
    if not valid.all():
        bad = str(grid[tuple(np.argwhere(~valid)[0])])
        raise InputError(f"unknown symbol {bad!r} in the map; valid: {' '.join(SYMBOLS)}")
    return codes[cp]


def random_map(rows: int, cols: int, rng: np.random.Generator) -> np.ndarray:
    """A random map with the apartment's symbol frequencies (for benchmarks and tests)."""
    apt = parse_map(APARTMENT)
    syms, counts = np.unique(apt, return_counts=True)
    return rng.choice(syms, size=(rows, cols), p=counts / counts.sum())


def map_text(grid: np.ndarray) -> str:
    """The map file text of a grid (symbols separated by spaces, one row per line)."""
    return "\n".join(" ".join(row) for row in np.asarray(grid)) + "\n"


def write_random_map(cfg) -> Path:
    """Write the random map of a :class:`gridworld.config.RandomMapConfig` to ``cfg.out``."""
    from robokit import memory
    from robokit.atomic import atomic_open, check_writable

    memory.check(cfg.rows * cfg.cols * 16, f"a {cfg.rows} x {cfg.cols} map")
    check_writable(cfg.out)
    grid = random_map(cfg.rows, cfg.cols, np.random.default_rng(cfg.seed))
    with atomic_open(cfg.out, "w", encoding="ascii") as fh:
        fh.write(f"# random map {cfg.rows} x {cfg.cols}, seed {cfg.seed} (gridworld random-map)\n")
        fh.write(map_text(grid))
    return Path(cfg.out)
