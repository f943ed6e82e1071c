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
from chunks without holding all samples in memory (see :func:`write_chunks`).
"""

from __future__ import annotations

import io
import itertools
import json
import os
import tempfile
import zipfile
from collections.abc import Iterable, Iterator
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
    path = Path(path)
    ext = check_format(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    check_space(path, n_total)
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


def _peek(chunks: Iterable[Dataset]) -> tuple[Dataset | None, Iterator[Dataset]]:
    """The first chunk (None if there is none) and an iterator over all of them."""
    it = iter(chunks)
    first = next(it, None)
    return first, (it if first is None else itertools.chain([first], it))


def _collect(work: Path, n_total: int, chunks: Iterable[Dataset]) -> dict[str, np.ndarray]:
    first, chunks = _peek(chunks)
    names = COLUMNS + (DESIRED if first is not None and first.has_desired else ())
    big = n_total * len(names) * 8 > 256 * 2**20
    cols = {}
    for name in names:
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
        if ch.has_desired != (DESIRED[0] in cols):
            raise ValueError("some chunks have a desired trajectory and some do not")
        cols["t"][i : i + n] = ch.t
        cols["traj"][i : i + n] = ch.traj
        sig = ch.signals
        for k, name in enumerate(SIGNALS):
            cols[name][i : i + n] = sig[:, k]
        if ch.has_desired:
            des = ch.desired
            for k, name in enumerate(DESIRED):
                cols[name][i : i + n] = des[:, k]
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
    rows = [(name, "") for name in SIGNALS]  # homework layout: one signal per row
    rows += [(name, f"# {name} ") for name in DESIRED if name in cols]  # extras as comments
    with open(tmp, "w", encoding="ascii") as fh:
        for name, prefix in rows:
            col = cols[name]
            fh.write(prefix)
            for s in range(0, len(col), block):
                part = np.asarray(col[s : s + block])
                fh.write(" ".join(f"{v:.10e}" for v in part))
                if s + block < len(col):
                    fh.write(" ")
            fh.write("\n")


def _write_csv(tmp: Path, n_total: int, chunks: Iterable[Dataset], meta_json: str) -> None:
    first, chunks = _peek(chunks)
    desired = first is not None and first.has_desired
    names = COLUMNS + (DESIRED if desired else ())
    fmt = ["%.9f", "%d"] + ["%.10e"] * (len(names) - 2)
    i = 0
    with open(tmp, "w", encoding="ascii", newline="") as fh:
        fh.write(f"# meta: {meta_json}\n")
        fh.write(",".join(names) + "\n")
        for ch in chunks:
            if ch.has_desired != desired:
                raise ValueError("some chunks have a desired trajectory and some do not")
            parts = [ch.t, ch.traj, ch.signals] + ([ch.desired] if desired else [])
            np.savetxt(fh, np.column_stack(parts), delimiter=",", fmt=fmt)
            i += len(ch)
    if i != n_total:
        raise ValueError(f"chunks hold {i} samples, expected {n_total}")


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


def _open_text(src: Path | bytes):
    if isinstance(src, bytes):
        return io.TextIOWrapper(io.BytesIO(src), encoding="ascii", errors="replace")
    return open(src, encoding="ascii", errors="replace")  # noqa: SIM115 - the caller's with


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
    try:
        if fmt == ".parquet":
            from spinbot import parquet

            ds = parquet.read(src, where=str(path))
        else:
            ds = {".npz": _read_npz, ".csv": _read_csv, ".txt": _read_txt}[fmt](path, src)
    except InputError:
        raise
    except OSError as exc:
        raise InputError(f"cannot read {path}: {os_reason(exc)}") from exc
    except (ValueError, KeyError, zipfile.BadZipFile, json.JSONDecodeError) as exc:
        raise InputError(f"{path}: cannot read {fmt} dataset: {_first_line(exc)}") from exc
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


def _first_line(exc: Exception) -> str:
    """The reason in the library's message, without its advice on its own API."""
    text = str(exc).strip().splitlines()[0] if str(exc).strip() else type(exc).__name__
    for cut in ("; use `usecols`", ", use `usecols`", " use `usecols`"):
        text = text.split(cut)[0]
    return text


def _read_txt(path: Path, src: Path | bytes) -> Dataset:
    rows, desired = [], {}
    with _open_text(src) as fh:
        for lineno, line in enumerate(fh, 1):
            stripped = line.strip()
            if stripped.startswith("#"):
                parts = stripped[1:].split(None, 1)
                if parts and parts[0] in DESIRED:  # the desired trajectory, as comment rows
                    desired[parts[0]] = _txt_row(path, lineno, parts[1] if len(parts) > 1 else "")
                continue
            if not stripped:
                continue
            rows.append(_txt_row(path, lineno, line))
    if len(rows) != 12:
        raise InputError(
            f"{path}: {len(rows)} rows, expected 12 (q1..q3, qd1..qd3, qdd1..qdd3, u1..u3)"
        )
    lengths = {len(r) for r in rows}
    if len(lengths) != 1:
        raise InputError(f"{path}: rows have different lengths {sorted(lengths)}")
    des = None
    if desired:
        missing = [c for c in DESIRED if c not in desired]
        if missing:
            raise InputError(f"{path}: desired-trajectory rows lack {', '.join(missing)}")
        if {len(r) for r in desired.values()} != lengths:
            raise InputError(f"{path}: desired-trajectory rows are not {lengths.pop()} long")
        des = np.stack([desired[c] for c in DESIRED], axis=1)
    return Dataset.from_signals(np.stack(rows, axis=1), meta={"source": str(path)}, desired=des)


def _txt_row(path: Path, lineno: int, text: str) -> np.ndarray:
    try:
        return np.array(text.split(), dtype=float)
    except ValueError:
        tok = next(t for t in text.split() if not _is_float(t))
        raise InputError(f"{path}: line {lineno}: non-numeric entry {tok[:20]!r}") from None


def _is_float(tok: str) -> bool:
    try:
        float(tok)
        return True
    except ValueError:
        return False


def _meta(path: Path, text: str) -> dict:
    try:
        meta = json.loads(text)
    except json.JSONDecodeError as exc:
        raise InputError(f"{path}: metadata is not valid JSON ({exc.msg})") from None
    if not isinstance(meta, dict):
        raise InputError(f"{path}: metadata must be a JSON object, got a {type(meta).__name__}")
    return meta


def _column(path: Path, name: str, arr: np.ndarray, n: int | None) -> np.ndarray:
    """One column as a 1-D real float array of length n (InputError otherwise)."""
    arr = np.asarray(arr)
    if arr.ndim != 1:
        raise InputError(f"{path}: column {name} has shape {arr.shape}, expected one value a row")
    if np.iscomplexobj(arr):
        raise InputError(f"{path}: column {name} holds complex numbers, expected real ones")
    if arr.dtype.kind not in "biuf":
        raise InputError(f"{path}: column {name} holds {arr.dtype} values, expected numbers")
    if n is not None and len(arr) != n:
        raise InputError(f"{path}: column {name} has {len(arr)} rows, the others {n}")
    return arr.astype(float)


def _trajectory_index(path: Path, traj: np.ndarray) -> np.ndarray:
    if not np.all(np.isfinite(traj)) or np.any(traj != np.round(traj)) or np.any(traj < 0):
        bad = traj[~(np.isfinite(traj) & (traj == np.round(traj)) & (traj >= 0))][0]
        raise InputError(f"{path}: trajectory indices must be whole numbers >= 0, found {bad:g}")
    return traj.astype(np.int64)


def _assemble(path: Path, cols: dict[str, np.ndarray], meta: dict) -> Dataset:
    n = len(cols["q1"])
    arr = {c: _column(path, c, v, n) for c, v in cols.items()}
    sig = np.column_stack([arr[c] for c in SIGNALS])
    des = None
    present = [c for c in DESIRED if c in arr]
    if present:
        if len(present) != len(DESIRED):
            missing = [c for c in DESIRED if c not in arr]
            raise InputError(f"{path}: desired-trajectory columns lack {', '.join(missing)}")
        des = np.column_stack([arr[c] for c in DESIRED])
    return Dataset.from_signals(sig, t=arr["t"], traj=_trajectory_index(path, arr["traj"]),
                                meta=meta, desired=des)


def _read_npz(path: Path, src: Path | bytes) -> Dataset:
    with np.load(io.BytesIO(src) if isinstance(src, bytes) else src, allow_pickle=False) as z:
        missing = [c for c in COLUMNS if c not in z.files]
        if missing:
            raise InputError(f"{path}: missing columns {', '.join(missing)}")
        meta = {}
        if "meta" in z.files:
            m = z["meta"]
            if m.shape != () or m.dtype.kind != "U":
                raise InputError(f"{path}: meta must be one JSON string, got an array of "
                                 f"shape {m.shape} ({m.dtype})")
            meta = _meta(path, str(m))
        cols = {c: z[c] for c in COLUMNS + DESIRED if c in z.files}
    return _assemble(path, cols, meta)


def _read_csv(path: Path, src: Path | bytes) -> Dataset:
    meta = {}
    with _open_text(src) as fh:
        first = fh.readline()
        if first.startswith("# meta:"):
            meta = _meta(path, first[len("# meta:") :])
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
    return _assemble(path, {c: data[:, idx[c]] for c in COLUMNS + DESIRED if c in idx}, meta)
