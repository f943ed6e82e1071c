"""Spinbot datasets in memory and on disk (.txt homework layout, .npz, .csv).

In memory a :class:`Dataset` holds one row per sample: time, trajectory index and the
12 signals q1..q3, qd1..qd3, qdd1..qdd3, u1..u3. On disk:

* ``.txt``: the homework's layout exactly, 12 rows x N columns, whitespace separated
  (``np.loadtxt`` reads it). Time, trajectory index and metadata are not stored; the desired
  trajectory, when the dataset has one, follows as six comment rows ``# q_des1 v v ...``
  (``np.loadtxt`` skips them, so the homework layout stays exact).
* ``.npz``: one named array per column plus ``meta`` (a JSON string).
* ``.csv``: ``# meta: {json}`` comment line, a header row, one row per sample.
* ``.parquet`` (read only; ``spinbot generate --shards`` writes them): the columns of
  :mod:`spinbot.parquet`, units in the field metadata, the configuration in the file's.

The desired trajectory (``q_des``, ``qd_des``: the controller's reference, recorded by
``spinbot generate``) is optional in every format: columns ``q_des1..3, qd_des1..3``.

Every write is atomic: the file appears complete or not at all. Large datasets are written
from chunks without holding all samples in memory (see :func:`write_chunks`). The formats'
writers and parsers are in :mod:`spinbot.formats`; this module checks paths, sizes and values.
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

from robokit.atomic import atomic_path, json_default, os_reason
from robokit.errors import InputError

SIGNALS = tuple(
    f"{s}{j}" for s in ("q", "qd", "qdd", "u") for j in (1, 2, 3)
)  # q1 q2 q3 qd1 ... u3
COLUMNS = ("t", "traj", *SIGNALS)
#: the optional desired-trajectory columns
DESIRED = tuple(f"{s}{j}" for s in ("q_des", "qd_des") for j in (1, 2, 3))
FORMATS = (".txt", ".npz", ".csv")
MIN_SAMPLES = 3


@dataclass
class Dataset:
    """Samples as arrays. ``q, qd, qdd, u`` are (N, 3); ``t`` (N,) [s]; ``traj`` (N,) int.

    ``q_des``, ``qd_des`` (N, 3) or None: the desired trajectory the controller tracked
    (synthetic data records it; a real log may not have it).
    """

    t: np.ndarray
    traj: np.ndarray
    q: np.ndarray
    qd: np.ndarray
    qdd: np.ndarray
    u: np.ndarray
    meta: dict = field(default_factory=dict)
    q_des: np.ndarray | None = None
    qd_des: np.ndarray | None = None

    def __post_init__(self):
        """Every field checked and made an array of its dtype (InputError otherwise)."""
        if (self.q_des is None) != (self.qd_des is None):
            raise InputError("a dataset has both q_des and qd_des or neither")
        if not isinstance(self.meta, dict):
            raise InputError(f"Dataset meta must be a dict, got {type(self.meta).__name__}")
        n = None
        for name in ("q", "qd", "qdd", "u", "q_des", "qd_des", "t", "traj"):
            v = getattr(self, name)
            if v is None and name in ("q_des", "qd_des"):
                continue
            arr = _field(name, v, n)
            n = arr.shape[0]
            setattr(self, name, arr)

    def __len__(self) -> int:
        return int(self.q.shape[0])

    @property
    def signals(self) -> np.ndarray:
        """(N, 12) array in the order of SIGNALS."""
        return np.concatenate([self.q, self.qd, self.qdd, self.u], axis=1)

    @property
    def has_desired(self) -> bool:
        return self.q_des is not None

    @property
    def desired(self) -> np.ndarray | None:
        """(N, 6) array [q_des, qd_des] in the order of DESIRED, or None."""
        if self.q_des is None:
            return None
        return np.concatenate([self.q_des, self.qd_des], axis=1)

    @classmethod
    def concatenate(cls, parts: list[Dataset]) -> Dataset:
        """Samples of several datasets one after the other (the first one's metadata)."""
        cat = {k: np.concatenate([getattr(c, k) for c in parts]) for k in
               ("t", "traj", "q", "qd", "qdd", "u")}
        if all(c.has_desired for c in parts):
            cat["q_des"] = np.concatenate([c.q_des for c in parts])
            cat["qd_des"] = np.concatenate([c.qd_des for c in parts])
        return cls(**cat, meta=dict(parts[0].meta))

    @classmethod
    def from_signals(cls, sig: np.ndarray, t=None, traj=None, meta=None,
                     desired: np.ndarray | None = None) -> Dataset:
        """From (N, 12) signals in the order of SIGNALS and (N, 6) desired [q_des, qd_des]."""
        sig = _matrix("signals", sig, len(SIGNALS))
        if desired is not None:
            desired = _matrix("desired", desired, len(DESIRED))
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
            q_des=None if desired is None else np.asarray(desired[:, 0:3], dtype=float),
            qd_des=None if desired is None else np.asarray(desired[:, 3:6], dtype=float),
        )

    def select(self, mask: np.ndarray) -> Dataset:
        return Dataset(
            self.t[mask], self.traj[mask], self.q[mask], self.qd[mask], self.qdd[mask],
            self.u[mask], dict(self.meta),
            None if self.q_des is None else self.q_des[mask],
            None if self.qd_des is None else self.qd_des[mask],
        )

    def trajectories(self) -> np.ndarray:
        return np.unique(self.traj)


def _matrix(name: str, v, width: int) -> np.ndarray:
    """An (N, width) float array, or InputError naming it."""
    try:
        arr = np.asarray(v)
    except (ValueError, TypeError) as exc:
        raise InputError(f"Dataset {name}: not an array ({exc})") from None
    if arr.dtype.kind not in "iuf" or arr.ndim != 2 or arr.shape[1] != width:
        raise InputError(f"Dataset {name}: expected an (N, {width}) array of numbers, got "
                         f"shape {arr.shape} of {arr.dtype}")
    return arr.astype(float, copy=False)


def _field(name: str, v, n: int | None) -> np.ndarray:
    """One Dataset field as an array: ``traj`` int64 (N,), ``t`` float (N,), the others float
    (N, 3); InputError naming the field otherwise."""
    try:
        arr = np.asarray(v)
    except (ValueError, TypeError) as exc:
        raise InputError(f"Dataset {name}: not an array ({exc})") from None
    shape = "(N,)" if name in ("t", "traj") else "(N, 3)"
    if arr.dtype.kind not in ("iu" if name == "traj" else "iuf"):
        raise InputError(f"Dataset {name}: expected {'integers' if name == 'traj' else 'numbers'}"
                         f", got {arr.dtype} values")
    if (arr.ndim != 1) if name in ("t", "traj") else (arr.ndim != 2 or arr.shape[1] != 3):
        raise InputError(f"Dataset {name}: expected shape {shape}, got {arr.shape}")
    if n is not None and arr.shape[0] != n:
        raise InputError(f"Dataset {name}: {arr.shape[0]} rows, the others have {n}")
    return arr.astype(np.int64 if name == "traj" else float, copy=False)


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
    from spinbot import formats

    path = Path(path)
    ext = check_format(path)
    check_space(path, n_total)  # before anything is made (parents included)
    path.parent.mkdir(parents=True, exist_ok=True)
    meta_json = json.dumps(meta, default=json_default)
    with atomic_path(path) as tmp:
        if ext == ".csv":
            formats.write_csv(tmp, n_total, chunks, meta_json)
        else:
            with tempfile.TemporaryDirectory(dir=path.parent, prefix=f".{path.name}.") as work:
                cols = formats.collect(Path(work), n_total, chunks)
                if ext == ".npz":
                    formats.write_npz(tmp, cols, meta_json)
                else:
                    formats.write_txt(tmp, cols)
                del cols
    return path


#: bytes on disk per sample and column while writing: .npz and .txt build the columns in
#: temporary arrays beside the target first (8 bytes each) and then write the file
_BYTES = {".npz": 16, ".txt": 8 + 17, ".csv": 18}


def disk_estimate(ext: str, n_total: int) -> int:
    """Bytes a dataset of ``n_total`` samples needs on disk while it is written (the
    desired trajectory included)."""
    return n_total * len(COLUMNS + DESIRED) * _BYTES[ext]


def check_space(path: Path, n_total: int) -> None:
    """InputError before any work if the target's file system cannot hold the dataset."""
    from robokit import memory

    memory.check_disk(disk_estimate(check_format(path), n_total), path.parent,
                      f"{path}: {n_total} samples", "while written")


# ---------------------------------------------------------------- reading


def detect_format(path: Path, head: bytes | None = None) -> str:
    """'.npz', '.parquet', '.csv' or '.txt', from the file's first bytes (the extension may
    lie); ``head``: those bytes, if already read."""
    if head is None:
        with open(path, "rb") as fh:
            head = fh.read(4096)
    if head.startswith(b"PK"):
        return ".npz"
    if head.startswith(b"PAR1"):
        return ".parquet"
    if path.suffix.lower() in (".npz", ".parquet") or b"\x00" in head:
        return "binary"  # not a zip archive, and no text dataset holds NUL bytes
    text = head.decode("ascii", errors="replace")
    first = next((ln for ln in text.splitlines() if ln.strip()), "")
    if first.startswith("# meta:") or (first.startswith("t,") and "," in first):
        return ".csv"
    return ".txt"


def _source(path: Path) -> Path | bytes:
    """The path of a regular file, or the bytes of anything else (a pipe such as ``<(cat f)``,
    a FIFO, a device), read once: it cannot be read twice."""
    import stat

    if stat.S_ISREG(path.stat().st_mode):
        return path
    with open(path, "rb") as fh:
        return fh.read()


def read(path: str | os.PathLike, *, min_samples: int = MIN_SAMPLES) -> Dataset:
    """Read a dataset in any of the formats (a Parquet file too: a shard of a sharded
    dataset, or one from elsewhere with the same columns); raise InputError naming the file
    and problem. A pipe or FIFO is read once, into memory."""
    path = Path(path)
    if not path.exists():
        raise InputError(f"{path}: no such file")
    if path.is_dir():
        raise InputError(f"{path}: is a folder, expected a dataset file")
    try:
        src = _source(path)
        fmt = detect_format(path, src[:4096] if isinstance(src, bytes) else None)
    except OSError as exc:
        raise InputError(f"cannot read {path}: {os_reason(exc)}") from exc
    if fmt == "binary":
        raise InputError(f"{path}: not a dataset (an .npz must be a zip archive, a .parquet a "
                         "Parquet file; .txt and .csv are text)")
    from spinbot import formats

    try:
        if fmt == ".parquet":
            from spinbot import parquet

            ds = parquet.read(src, where=str(path))
        else:
            ds = {".npz": formats.read_npz, ".csv": formats.read_csv,
                  ".txt": formats.read_txt}[fmt](path, src)
    except InputError:
        raise
    except OSError as exc:
        raise InputError(f"cannot read {path}: {os_reason(exc)}") from exc
    except (ValueError, KeyError, zipfile.BadZipFile, json.JSONDecodeError) as exc:
        raise InputError(f"{path}: cannot read {fmt} dataset: {formats.first_line(exc)}") from exc
    sig, names = ds.signals, SIGNALS
    if ds.has_desired:
        sig, names = np.concatenate([sig, ds.desired], axis=1), SIGNALS + DESIRED
    if not np.all(np.isfinite(sig)):
        bad = np.argwhere(~np.isfinite(sig))[0]
        raise InputError(
            f"{path}: non-finite value in signal {names[bad[1]]} at sample {bad[0]}"
        )
    if not np.all(np.isfinite(ds.t)):
        raise InputError(f"{path}: non-finite time at sample {int(np.argmax(~np.isfinite(ds.t)))}")
    if len(ds) < min_samples:
        raise InputError(f"{path}: {len(ds)} samples, at least {min_samples} are needed")
    return ds
