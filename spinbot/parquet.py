"""Spinbot samples as Parquet: one schema that says what every column is, read and written.

Every column's unit and meaning are in its Arrow field metadata (``unit``, ``description``),
and a file's key-value metadata (key ``spinbot``, a JSON object) holds the configuration that
generated it, so one file copied alone describes itself::

    pq.read_schema(path).field("q2").metadata    # {b'unit': b'rad', b'description': ...}
    json.loads(pq.read_schema(path).metadata[b"spinbot"])

The columns are named as the :class:`~spinbot.dataset.Dataset` fields and the ``.csv`` / ``.npz``
columns are: ``t``, ``traj``, ``q1..q3``, ``qd1..qd3``, ``qdd1..qdd3``, ``u1..u3`` and, where
recorded, ``q_des1..3``, ``qd_des1..3``.
"""

from __future__ import annotations

import io
import json
import os
from collections.abc import Iterator

import numpy as np

from robokit.errors import InputError
from spinbot.dataset import COLUMNS, DESIRED, SIGNALS, Dataset

#: the key of the generating configuration in a file's key-value metadata
META_KEY = b"spinbot"
#: rows per record batch when streaming
BATCH_ROWS = 1 << 18

_JOINT_UNITS = {"q": ("m", "rad", "m"), "qd": ("m/s", "rad/s", "m/s"),
                "qdd": ("m/s^2", "rad/s^2", "m/s^2"), "u": ("N", "N m", "N")}
_JOINT = ("joint 1 (prismatic, vertical)", "joint 2 (revolute)", "joint 3 (prismatic, radial)")
_WHAT = {"q": "position", "qd": "velocity", "qdd": "acceleration", "u": "force or torque applied",
         "q_des": "desired position (the PD controller's reference)",
         "qd_des": "desired velocity (the PD controller's reference)"}


def _describe(name: str) -> tuple[str, str]:
    """(unit, meaning) of a column."""
    if name == "t":
        return "s", "time since the start of the trajectory"
    if name == "traj":
        return "1", "trajectory index (int64, global over a sharded dataset)"
    group, j = name[:-1], int(name[-1]) - 1
    unit = _JOINT_UNITS[group.replace("_des", "")][j]
    return unit, f"{_JOINT[j]} {_WHAT[group]}"


UNITS = {c: _describe(c)[0] for c in COLUMNS + DESIRED}


def _pa():
    try:
        import pyarrow as pa
        import pyarrow.parquet as pq
    except ImportError:  # pragma: no cover - pyarrow is in the cluster and test extras
        raise InputError("Parquet needs pyarrow: pip install hw5-robot-learning[cluster]") from None
    return pa, pq


def schema(desired: bool, metadata: dict | None = None):
    """The Arrow schema of Spinbot samples (float64, ``traj`` int64), units in each field."""
    pa, _ = _pa()
    fields = []
    for name in COLUMNS + (DESIRED if desired else ()):
        unit, what = _describe(name)
        fields.append(pa.field(name, pa.int64() if name == "traj" else pa.float64(),
                               nullable=False, metadata={"unit": unit, "description": what}))
    meta = None if metadata is None else {META_KEY: json.dumps(metadata, sort_keys=True)}
    return pa.schema(fields, metadata=meta)


def table(ds: Dataset, sch, lo: int = 0, hi: int | None = None):
    """Rows [lo, hi) of a dataset as an Arrow table of schema ``sch``."""
    pa, _ = _pa()
    cols = {"t": ds.t, "traj": ds.traj}
    for k, name in enumerate(SIGNALS):
        cols[name] = (ds.q, ds.qd, ds.qdd, ds.u)[k // 3][:, k % 3]
    if DESIRED[0] in sch.names:
        for k, name in enumerate(DESIRED):
            cols[name] = (ds.q_des, ds.qd_des)[k // 3][:, k % 3]
    return pa.Table.from_arrays([pa.array(np.ascontiguousarray(cols[n][lo:hi])) for n in sch.names],
                                schema=sch)


def file_metadata(sch) -> dict | None:
    """The generating configuration recorded in a file's schema (None if it has none)."""
    raw = (sch.metadata or {}).get(META_KEY)
    if raw is None:
        return None
    try:
        meta = json.loads(raw)
    except ValueError:
        return None
    return meta if isinstance(meta, dict) else None


def check_schema(sch, where: str, *, exact: bool) -> bool:
    """InputError unless ``sch`` holds the Spinbot columns; returns whether it has the desired
    trajectory. ``exact``: the types must be those :func:`schema` writes (shards of a dataset);
    otherwise any integer or real column is read (a file from elsewhere)."""
    pa, _ = _pa()
    names = sch.names
    missing = [c for c in COLUMNS if c not in names]
    if missing:
        hint = " (an older layout named it trajectory)" if missing == ["traj"] and \
            "trajectory" in names else ""
        raise InputError(f"{where}: missing columns {', '.join(missing)}{hint}")
    present = [c for c in DESIRED if c in names]
    if present and len(present) != len(DESIRED):
        raise InputError(f"{where}: desired-trajectory columns lack "
                         f"{', '.join(c for c in DESIRED if c not in names)}")
    for name in COLUMNS + tuple(present):
        typ = sch.field(name).type
        want = pa.int64() if name == "traj" else pa.float64()
        ok = typ == want if exact else (pa.types.is_integer(typ) or
                                        (name != "traj" and pa.types.is_floating(typ)))
        if not ok:
            raise InputError(f"{where}: column {name} holds {typ}, expected {want}")
    return bool(present)


def _open(source, where: str):
    """A ParquetFile on a path or on bytes (a pipe read once)."""
    _, pq = _pa()
    try:
        if isinstance(source, (bytes, bytearray)):
            return pq.ParquetFile(io.BytesIO(source))
        import pyarrow.dataset as pds

        return pds.dataset(os.fspath(source), format="parquet")
    except OSError as exc:
        raise InputError(f"{where}: cannot read it ({exc})") from None
    except Exception as exc:  # noqa: BLE001 - any unreadable file is the same problem
        raise InputError(f"{where}: not a readable Parquet file "
                         f"({str(exc).splitlines()[0] if str(exc) else type(exc).__name__})") from None


def iter_batches(source, *, where: str | None = None, exact: bool = False, log_dt: float | None = None,
                 batch_rows: int = BATCH_ROWS) -> Iterator[Dataset]:
    """The samples of one Parquet file as Dataset chunks (record batches), without loading it
    whole. ``source``: a path, or the bytes of a file. Nulls, non-finite signals, non-whole or
    negative trajectory indices are refused (InputError naming the file)."""
    where = where or str(source)
    f = _open(source, where)
    sch = f.schema_arrow if hasattr(f, "schema_arrow") else f.schema
    has_des = check_schema(sch, where, exact=exact)
    meta = file_metadata(sch) or {}
    if log_dt is None:
        log_dt = meta.get("log_dt")
    info = {"log_dt": log_dt} if log_dt else {}
    names = list(COLUMNS + (DESIRED if has_des else ()))
    batches = f.iter_batches(batch_size=batch_rows, columns=names) if hasattr(f, "iter_batches") \
        else f.to_batches(batch_size=batch_rows, columns=names)
    try:
        for batch in batches:
            yield _dataset(batch, names, has_des, info, where)
    except InputError:
        raise
    except Exception as exc:  # noqa: BLE001 - a damaged page or footer
        raise InputError(f"{where}: cannot read the samples ({str(exc).splitlines()[0]})") from None


def _dataset(batch, names: list[str], has_des: bool, info: dict, where: str) -> Dataset:
    nulls = [n for n in names if batch.column(n).null_count]
    if nulls:
        raise InputError(f"{where}: null values in column {nulls[0]}")
    col = {n: batch.column(n).to_numpy(zero_copy_only=False) for n in names}
    traj = col["traj"]
    if traj.size and traj.min() < 0:
        raise InputError(f"{where}: trajectory indices must be >= 0, found {int(traj.min())}")
    sig = np.column_stack([col[c] for c in SIGNALS]).astype(float)
    if not np.all(np.isfinite(sig)) or not np.all(np.isfinite(col["t"])):
        raise InputError(f"{where}: non-finite values in the samples")
    des = np.column_stack([col[c] for c in DESIRED]).astype(float) if has_des else None
    return Dataset.from_signals(sig, t=col["t"].astype(float), traj=traj.astype(np.int64),
                                meta=dict(info), desired=des)


def read(source, *, where: str | None = None) -> Dataset:
    """One Parquet file (a path, or its bytes) in memory, its metadata in ``meta``."""
    where = where or str(source)
    parts = list(iter_batches(source, where=where))
    f = _open(source, where)
    meta = file_metadata(f.schema_arrow if hasattr(f, "schema_arrow") else f.schema) or {}
    if not parts:
        raise InputError(f"{where}: holds no samples")
    ds = parts[0] if len(parts) == 1 else Dataset.concatenate(parts)
    ds.meta = {**meta, **ds.meta, "source": where}
    return ds

