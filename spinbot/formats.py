"""The file formats of Spinbot datasets, written and read (.txt homework layout, .npz, .csv):
the work behind :func:`spinbot.dataset.write_chunks` and :func:`spinbot.dataset.read`, which
check paths, sizes and the values read."""

from __future__ import annotations

import io
import itertools
import json
import zipfile
from collections.abc import Iterable, Iterator
from pathlib import Path

import numpy as np

from robokit.errors import InputError
from spinbot.dataset import COLUMNS, DESIRED, SIGNALS, Dataset

# ---------------------------------------------------------------- writing

def _peek(chunks: Iterable[Dataset]) -> tuple[Dataset | None, Iterator[Dataset]]:
    """The first chunk (None if there is none) and an iterator over all of them."""
    it = iter(chunks)
    first = next(it, None)
    return first, (it if first is None else itertools.chain([first], it))


def collect(work: Path, n_total: int, chunks: Iterable[Dataset]) -> dict[str, np.ndarray]:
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


def write_npz(tmp: Path, cols: dict[str, np.ndarray], meta_json: str) -> None:
    with zipfile.ZipFile(tmp, "w", compression=zipfile.ZIP_STORED, allowZip64=True) as zf:
        for name, arr in cols.items():
            with zf.open(f"{name}.npy", "w", force_zip64=True) as fh:
                np.lib.format.write_array(fh, np.asarray(arr), allow_pickle=False)
        with zf.open("meta.npy", "w") as fh:
            np.lib.format.write_array(fh, np.array(meta_json), allow_pickle=False)


def write_txt(tmp: Path, cols: dict[str, np.ndarray], block: int = 1 << 16) -> None:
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


def write_csv(tmp: Path, n_total: int, chunks: Iterable[Dataset], meta_json: str) -> None:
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


def _open_text(src: Path | bytes):
    if isinstance(src, bytes):
        return io.TextIOWrapper(io.BytesIO(src), encoding="ascii", errors="replace")
    return open(src, encoding="ascii", errors="replace")  # noqa: SIM115 - the caller's with


def first_line(exc: Exception) -> str:
    """The reason in the library's message, without its advice on its own API."""
    text = str(exc).strip().splitlines()[0] if str(exc).strip() else type(exc).__name__
    for cut in ("; use `usecols`", ", use `usecols`", " use `usecols`"):
        text = text.split(cut)[0]
    return text


def read_txt(path: Path, src: Path | bytes) -> Dataset:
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


def read_npz(path: Path, src: Path | bytes) -> Dataset:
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


def read_csv(path: Path, src: Path | bytes) -> Dataset:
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
            raise InputError(f"{path}: non-numeric entry ({first_line(exc)})") from exc
    if data.shape[1] != len(names):
        raise InputError(f"{path}: {data.shape[1]} columns per row, header has {len(names)}")
    idx = {n: i for i, n in enumerate(names)}
    return _assemble(path, {c: data[:, idx[c]] for c in COLUMNS + DESIRED if c in idx}, meta)
