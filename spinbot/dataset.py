"""Spinbot datasets in memory and on disk (.txt homework layout, .npz, .csv).

In memory a :class:`Dataset` holds one row per sample: time, trajectory index and the
12 signals q1..q3, qd1..qd3, qdd1..qdd3, u1..u3. On disk:

* ``.txt``: the homework's layout exactly, 12 rows x N columns, whitespace separated
  (``np.loadtxt`` reads it). Time, trajectory index and metadata are not stored.
* ``.npz``: one named array per column plus ``meta`` (a JSON string).
* ``.csv``: ``# meta: {json}`` comment line, a header row, one row per sample.

Every write is atomic: the file appears complete or not at all. Large datasets are written
from chunks without holding all samples in memory (see :func:`write_chunks`).
"""

from __future__ import annotations

import json
import os
import tempfile
import zipfile
from collections.abc import Iterable
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from robokit.atomic import atomic_path, json_default
from robokit.errors import InputError

SIGNALS = tuple(
    f"{s}{j}" for s in ("q", "qd", "qdd", "u") for j in (1, 2, 3)
)  # q1 q2 q3 qd1 ... u3
COLUMNS = ("t", "traj", *SIGNALS)
FORMATS = (".txt", ".npz", ".csv")
MIN_SAMPLES = 3


@dataclass
class Dataset:
    """Samples as arrays. ``q, qd, qdd, u`` are (N, 3); ``t`` (N,) [s]; ``traj`` (N,) int."""

    t: np.ndarray
    traj: np.ndarray
    q: np.ndarray
    qd: np.ndarray
    qdd: np.ndarray
    u: np.ndarray
    meta: dict = field(default_factory=dict)

    def __len__(self) -> int:
        return int(self.q.shape[0])

    @property
    def signals(self) -> np.ndarray:
        """(N, 12) array in the order of SIGNALS."""
        return np.concatenate([self.q, self.qd, self.qdd, self.u], axis=1)

    @classmethod
    def from_signals(cls, sig: np.ndarray, t=None, traj=None, meta=None) -> Dataset:
        sig = np.asarray(sig, dtype=float)
        n = sig.shape[0]
        if t is None:
            dt = float((meta or {}).get("log_dt", 0.002))
            t = np.arange(n) * dt
        if traj is None:
            traj = np.zeros(n, dtype=np.int64)
        return cls(
            t=np.asarray(t, dtype=float),
            traj=np.asarray(traj, dtype=np.int64),
            q=sig[:, 0:3],
            qd=sig[:, 3:6],
            qdd=sig[:, 6:9],
            u=sig[:, 9:12],
            meta=dict(meta or {}),
        )

    def select(self, mask: np.ndarray) -> Dataset:
        return Dataset(
            self.t[mask], self.traj[mask], self.q[mask], self.qd[mask], self.qdd[mask],
            self.u[mask], dict(self.meta),
        )

    def trajectories(self) -> np.ndarray:
        return np.unique(self.traj)


# ---------------------------------------------------------------- writing


def check_format(path: Path) -> str:
    """The dataset format of a path from its extension; InputError if unknown."""
    ext = path.suffix.lower()
    if ext not in FORMATS:
        raise InputError(f"{path}: unknown dataset format {ext!r}; use one of {', '.join(FORMATS)}")
    return ext


def write(path: str | os.PathLike, ds: Dataset) -> Path:
    """Write a dataset atomically; the format comes from the extension."""
    return write_chunks(path, len(ds), [ds], ds.meta)


def write_chunks(
    path: str | os.PathLike, n_total: int, chunks: Iterable[Dataset], meta: dict
) -> Path:
    """Write ``n_total`` samples arriving as chunks, without holding them all in memory.

    .csv streams rows; .npz and .txt go through disk-backed arrays in a temporary folder
    beside the target. Nothing is left at ``path`` if any chunk fails.
    """
    path = Path(path)
    ext = check_format(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    meta_json = json.dumps(meta, default=json_default)
    with atomic_path(path) as tmp:
        if ext == ".csv":
            _write_csv(tmp, n_total, chunks, meta_json)
        else:
            with tempfile.TemporaryDirectory(dir=path.parent, prefix=f".{path.name}.") as work:
                cols = _collect(Path(work), n_total, chunks)
                if ext == ".npz":
                    _write_npz(tmp, cols, meta_json)
                else:
                    _write_txt(tmp, cols)
                del cols
    return path


def _collect(work: Path, n_total: int, chunks: Iterable[Dataset]) -> dict[str, np.ndarray]:
    big = n_total * len(COLUMNS) * 8 > 256 * 2**20
    cols = {}
    for name in COLUMNS:
        dtype = np.int64 if name == "traj" else np.float64
        if big:
            cols[name] = np.lib.format.open_memmap(
                work / f"{name}.npy", mode="w+", dtype=dtype, shape=(n_total,)
            )
        else:
            cols[name] = np.empty(n_total, dtype=dtype)
    i = 0
    for ch in chunks:
        n = len(ch)
        if i + n > n_total:
            raise ValueError("chunks hold more samples than announced")
        cols["t"][i : i + n] = ch.t
        cols["traj"][i : i + n] = ch.traj
        sig = ch.signals
        for k, name in enumerate(SIGNALS):
            cols[name][i : i + n] = sig[:, k]
        i += n
    if i != n_total:
        raise ValueError(f"chunks hold {i} samples, expected {n_total}")
    return cols


def _write_npz(tmp: Path, cols: dict[str, np.ndarray], meta_json: str) -> None:
    with zipfile.ZipFile(tmp, "w", compression=zipfile.ZIP_STORED, allowZip64=True) as zf:
        for name, arr in cols.items():
            with zf.open(f"{name}.npy", "w", force_zip64=True) as fh:
                np.lib.format.write_array(fh, np.asarray(arr), allow_pickle=False)
        with zf.open("meta.npy", "w") as fh:
            np.lib.format.write_array(fh, np.array(meta_json), allow_pickle=False)


def _write_txt(tmp: Path, cols: dict[str, np.ndarray], block: int = 1 << 16) -> None:
    with open(tmp, "w", encoding="ascii") as fh:
        for name in SIGNALS:  # homework layout: one signal per row
            col = cols[name]
            for s in range(0, len(col), block):
                part = np.asarray(col[s : s + block])
                fh.write(" ".join(f"{v:.10e}" for v in part))
                if s + block < len(col):
                    fh.write(" ")
            fh.write("\n")


def _write_csv(tmp: Path, n_total: int, chunks: Iterable[Dataset], meta_json: str) -> None:
    i = 0
    with open(tmp, "w", encoding="ascii", newline="") as fh:
        fh.write(f"# meta: {meta_json}\n")
        fh.write(",".join(COLUMNS) + "\n")
        for ch in chunks:
            block = np.column_stack([ch.t, ch.traj, ch.signals])
            fmt = ["%.9f", "%d"] + ["%.10e"] * len(SIGNALS)
            np.savetxt(fh, block, delimiter=",", fmt=fmt)
            i += len(ch)
    if i != n_total:
        raise ValueError(f"chunks hold {i} samples, expected {n_total}")


# ---------------------------------------------------------------- reading


def detect_format(path: Path) -> str:
    """'.npz', '.csv' or '.txt', from the file's first bytes (the extension may lie)."""
    with open(path, "rb") as fh:
        head = fh.read(4096)
    if head.startswith(b"PK"):
        return ".npz"
    text = head.decode("ascii", errors="replace")
    first = next((ln for ln in text.splitlines() if ln.strip()), "")
    if first.startswith("# meta:") or (first.startswith("t,") and "," in first):
        return ".csv"
    return ".txt"


def read(path: str | os.PathLike, *, min_samples: int = MIN_SAMPLES) -> Dataset:
    """Read a dataset in any of the formats; raise InputError naming the file and problem."""
    path = Path(path)
    if not path.exists():
        raise InputError(f"{path}: no such file")
    if path.is_dir():
        raise InputError(f"{path}: is a folder, expected a dataset file")
    fmt = detect_format(path)
    try:
        if fmt == ".npz":
            ds = _read_npz(path)
        elif fmt == ".csv":
            ds = _read_csv(path)
        else:
            ds = _read_txt(path)
    except InputError:
        raise
    except (ValueError, KeyError, OSError, zipfile.BadZipFile, json.JSONDecodeError) as exc:
        raise InputError(f"{path}: cannot read {fmt} dataset: {_first_line(exc)}") from exc
    sig = ds.signals
    if not np.all(np.isfinite(sig)):
        bad = np.argwhere(~np.isfinite(sig))[0]
        raise InputError(
            f"{path}: non-finite value in signal {SIGNALS[bad[1]]} at sample {bad[0]}"
        )
    if len(ds) < min_samples:
        raise InputError(f"{path}: {len(ds)} samples, at least {min_samples} are needed")
    return ds


def _first_line(exc: Exception) -> str:
    return str(exc).strip().splitlines()[0] if str(exc).strip() else type(exc).__name__


def _read_txt(path: Path) -> Dataset:
    rows = []
    with open(path, encoding="ascii", errors="replace") as fh:
        for lineno, line in enumerate(fh, 1):
            if not line.strip() or line.lstrip().startswith("#"):
                continue
            try:
                rows.append(np.array(line.split(), dtype=float))
            except ValueError:
                tok = next(t for t in line.split() if not _is_float(t))
                raise InputError(f"{path}: line {lineno}: non-numeric entry {tok[:20]!r}") from None
    if len(rows) != 12:
        raise InputError(
            f"{path}: {len(rows)} rows, expected 12 (q1..q3, qd1..qd3, qdd1..qdd3, u1..u3)"
        )
    lengths = {len(r) for r in rows}
    if len(lengths) != 1:
        raise InputError(f"{path}: rows have different lengths {sorted(lengths)}")
    return Dataset.from_signals(np.stack(rows, axis=1), meta={"source": str(path)})


def _is_float(tok: str) -> bool:
    try:
        float(tok)
        return True
    except ValueError:
        return False


def _read_npz(path: Path) -> Dataset:
    with np.load(path, allow_pickle=False) as z:
        missing = [c for c in COLUMNS if c not in z.files]
        if missing:
            raise InputError(f"{path}: missing columns {', '.join(missing)}")
        meta = json.loads(str(z["meta"])) if "meta" in z.files else {}
        sig = np.column_stack([z[c] for c in SIGNALS]).astype(float)
        return Dataset.from_signals(sig, t=z["t"], traj=z["traj"], meta=meta)


def _read_csv(path: Path) -> Dataset:
    meta = {}
    with open(path, encoding="ascii", errors="replace") as fh:
        first = fh.readline()
        if first.startswith("# meta:"):
            meta = json.loads(first[len("# meta:") :])
            header = fh.readline()
        else:
            header = first
        names = [h.strip() for h in header.strip().split(",")]
        missing = [c for c in COLUMNS if c not in names]
        if missing:
            raise InputError(f"{path}: header lacks columns {', '.join(missing)}")
        try:
            data = np.loadtxt(fh, delimiter=",", ndmin=2)
        except ValueError as exc:
            raise InputError(f"{path}: non-numeric entry ({_first_line(exc)})") from exc
    if data.shape[1] != len(names):
        raise InputError(f"{path}: {data.shape[1]} columns per row, header has {len(names)}")
    idx = {n: i for i, n in enumerate(names)}
    sig = data[:, [idx[c] for c in SIGNALS]]
    return Dataset.from_signals(
        sig, t=data[:, idx["t"]], traj=data[:, idx["traj"]].astype(np.int64), meta=meta
    )
