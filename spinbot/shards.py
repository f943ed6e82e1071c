"""Sharded Spinbot datasets: Parquet shards and a manifest, streamed, resumable, local or Ray.

A sharded dataset is a folder::

    DIR/manifest.json                 provenance: model parameters, generator config, shard
                                      plan (trajectories, seeds, rows), checksums, versions
    DIR/shards/shard-00000.parquet    one row per sample: t, trajectory, q1..q3, qd1..qd3,
    DIR/shards/shard-00001.parquet    qdd1..qdd3, u1..u3 and, where recorded, q_des1..3,
    ...                               qd_des1..3

Each shard holds whole trajectories and is simulated from its own seed (``SeedSequence(seed)
.spawn(shards)``), so a shard depends only on the command, never on where or in which order it
was made: the same command gives byte-identical shards locally or on Ray. Generation streams
(a shard is written chunk by chunk as row groups; memory does not grow with the dataset), every
shard is written atomically, and ``resume`` checks the manifest and the checksums and makes
only the shards that are missing.

Read the shards without this project::

    pandas.read_parquet("DIR/shards")     polars.read_parquet("DIR/shards/*.parquet")
    ray.data.read_parquet("DIR/shards")
"""

from __future__ import annotations

import contextlib
import dataclasses
import hashlib
import json
import math
import os
import shutil
from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from robokit.config import option
from robokit.errors import InputError
from spinbot.dataset import Dataset

FORMAT = "spinbot-shards/1"
MANIFEST = "manifest.json"
SIGNAL_COLUMNS = tuple(f"{s}{j}" for s in ("q", "qd", "qdd", "u") for j in (1, 2, 3))
DESIRED_COLUMNS = tuple(f"{s}{j}" for s in ("q_des", "qd_des") for j in (1, 2, 3))
#: rows per Parquet row group
ROW_GROUP = 1 << 18
#: default shard size when only the folder is given
DEFAULT_SHARD_SAMPLES = 1 << 20
#: package versions that must agree for the bytes of a shard to be reproducible
_PINNED = ("hw5-robot-learning", "mujoco", "numpy", "scipy", "pyarrow")


def _pyarrow():
    try:
        import pyarrow
        import pyarrow.parquet
    except ImportError:  # pragma: no cover - pyarrow is in the cluster and test extras
        raise InputError("sharded datasets need pyarrow: pip install "
                         "hw5-robot-learning[cluster]") from None
    return pyarrow, pyarrow.parquet


@dataclass(frozen=True)
class ShardConfig:
    """How to cut a generated dataset into Parquet shards (options of ``spinbot generate``)."""

    shards: int | None = option(None, help="write a sharded dataset (--out is a folder) of this "
                                "many Parquet shards of whole trajectories",
                                default_text="one shard per about 1M samples")
    shard_samples: int | None = option(None, unit="samples",
                                       help="instead of --shards: samples per shard (rounded "
                                            "down to whole trajectories)",
                                       default_text="none")
    resume: bool = option(False, help="complete an interrupted sharded generation into --out: "
                          "checks the manifest and checksums and makes only the missing shards")
    compression: str = option("zstd", choices=("zstd", "snappy", "none"),
                              help="Parquet compression of the shards")

    def __post_init__(self):
        for name in ("shards", "shard_samples"):
            v = getattr(self, name)
            if v is not None and (isinstance(v, bool) or not isinstance(v, (int, np.integer))
                                  or v < 1):
                raise InputError(f"{name.replace('_', '-')} must be an integer >= 1, got {v!r}")
        if self.shards is not None and self.shard_samples is not None:
            raise InputError("give --shards or --shard-samples, not both")

    @property
    def sharded(self) -> bool:
        return self.shards is not None or self.shard_samples is not None or self.resume


# ---------------------------------------------------------------- the plan


def _shard_seed(seed: int, k: int, n: int) -> int:
    child = np.random.SeedSequence(seed).spawn(n)[k]
    return int(child.generate_state(1, np.uint64)[0] >> np.uint64(1))


#: the shards' folder inside the dataset folder (only Parquet files: readers take it whole)
SHARD_DIR = "shards"


def shard_name(k: int) -> str:
    return f"{SHARD_DIR}/shard-{k:05d}.parquet"


def plan(gen, shard_cfg: ShardConfig) -> list[dict]:
    """The shards of a generation: file, trajectory range [lo, hi), seed, rows."""
    trajs, samples = gen.trajectories, gen.samples
    if shard_cfg.shards is not None:
        n = shard_cfg.shards
        if n > trajs:
            raise InputError(f"{n} shards need at least {n} trajectories (a shard holds whole "
                             f"trajectories), got --trajectories {trajs}")
    else:
        size = shard_cfg.shard_samples or DEFAULT_SHARD_SAMPLES
        per = max(1, size // samples)
        n = math.ceil(trajs / per)
    bounds = [k * trajs // n for k in range(n + 1)]
    return [{"file": shard_name(k), "trajectories": [bounds[k], bounds[k + 1]],
             "rows": (bounds[k + 1] - bounds[k]) * samples,
             "seed": _shard_seed(gen.seed, k, n)} for k in range(n)]


def _manifest(gen, shard_cfg: ShardConfig, shards: list[dict]) -> dict:
    from robokit import provenance
    from robokit.atomic import to_jsonable
    from robokit.config import to_dict
    from spinbot.generation import metadata
    from spinbot.model import build_model, read_params

    model = build_model(gen.overrides, scene=False)
    meta = metadata(gen, read_params(model))
    gen_dict = to_dict(gen)
    gen_dict.pop("threads", None)  # results do not depend on it
    return to_jsonable({
        "format": FORMAT,
        "complete": False,
        "rows": sum(s["rows"] for s in shards),
        "samples_per_trajectory": gen.samples,
        "trajectories": gen.trajectories,
        "log_dt": float(model.opt.timestep),
        "model": read_params(model).as_dict(),
        "controller": meta.get("controller"),
        "integrator": meta.get("integrator"),
        "generator": gen_dict,
        "compression": shard_cfg.compression,
        "shard_seeds": "SeedSequence(generator.seed).spawn(len(shards))[k], first 63 bits",
        "versions": provenance.versions(),
        "shards": shards,
    })


# ---------------------------------------------------------------- writing one shard


def _columns(ds: Dataset) -> dict[str, np.ndarray]:
    cols = {"t": ds.t, "trajectory": ds.traj.astype(np.int64)}
    for k, name in enumerate(SIGNAL_COLUMNS):
        group = (ds.q, ds.qd, ds.qdd, ds.u)[k // 3]
        cols[name] = group[:, k % 3]
    q_des = getattr(ds, "q_des", None)
    if q_des is not None:
        for k, name in enumerate(DESIRED_COLUMNS):
            cols[name] = (ds.q_des, ds.qd_des)[k // 3][:, k % 3]
    return cols


def sha256(path: str | os.PathLike, block: int = 1 << 22) -> str:
    h = hashlib.sha256()
    with open(path, "rb") as fh:
        while chunk := fh.read(block):
            h.update(chunk)
    return h.hexdigest()


def make_shard(task: dict) -> dict:
    """Simulate one shard and write it atomically; returns its manifest entry (with the
    checksum). ``task``: out, entry (from :func:`plan`), generator config, compression,
    threads. Runs anywhere (a Ray worker too): it depends only on ``task``."""
    from robokit.atomic import atomic_path
    from spinbot.generation import generate

    pa, pq = _pyarrow()
    out, entry = Path(task["out"]), dict(task["entry"])
    lo, hi = entry["trajectories"]
    gen = dataclasses.replace(task["generator"], trajectories=hi - lo, seed=entry["seed"],
                              threads=task.get("threads", 0))
    compression = None if task["compression"] == "none" else task["compression"]
    rows = 0
    with atomic_path(out / entry["file"], suffix=".tmp") as tmp:
        writer = None
        try:
            for chunk in generate(gen):
                cols = _columns(chunk)
                cols["trajectory"] = cols["trajectory"] + lo
                # row groups of at most ROW_GROUP rows: the Arrow copy of a piece stays small
                for a in range(0, len(chunk), ROW_GROUP):
                    table = pa.table({k: v[a : a + ROW_GROUP] for k, v in cols.items()})
                    if writer is None:
                        writer = pq.ParquetWriter(tmp, table.schema, compression=compression)
                    writer.write_table(table)
                rows += len(chunk)
                del cols, chunk, table
        finally:
            if writer is not None:
                writer.close()
    if rows != entry["rows"]:  # pragma: no cover - generate() yields what it was asked
        raise RuntimeError(f"{entry['file']}: {rows} rows, planned {entry['rows']}")
    entry["sha256"] = sha256(out / entry["file"])
    entry["bytes"] = (out / entry["file"]).stat().st_size
    from robokit.atomic import write_json

    write_json(out / _sidecar(entry["file"]), entry)
    return entry


def _sidecar(file: str) -> str:
    """The record of a written shard, until the manifest holds it (hidden: readers skip it)."""
    p = Path(file)
    return str(p.parent / f".{p.name}.json")


# ---------------------------------------------------------------- the whole dataset


Mapper = Callable[[Callable[[dict], dict], list[dict]], list[dict]]


def _local_map(fn, items, progress: bool = False):
    if progress:
        from tqdm import tqdm

        items = tqdm(items, unit="shard", desc="generate")
    return [fn(x) for x in items]


def _lock(out: Path):
    """The folder's lock (a hidden file inside it): one generation at a time."""
    from robokit.runfolder import exclusive_lock

    out.mkdir(parents=True, exist_ok=True)
    return exclusive_lock(out / ".lock", f"{out}: another generation is writing this folder "
                          "now; wait for it to finish")


def read_manifest(out: str | os.PathLike) -> dict:
    out = Path(out)
    path = out / MANIFEST
    if not path.is_file():
        raise InputError(f"{out}: no {MANIFEST}: not a sharded Spinbot dataset")
    try:
        man = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, ValueError) as exc:
        raise InputError(f"{path}: cannot read the manifest: {exc}") from exc
    if not isinstance(man, dict) or man.get("format") != FORMAT:
        raise InputError(f"{path}: not a {FORMAT} manifest")
    return man


def _differences(a: dict, b: dict, prefix: str = "") -> list[str]:
    out = []
    for k in sorted(set(a) | set(b)):
        va, vb = a.get(k), b.get(k)
        if isinstance(va, dict) and isinstance(vb, dict):
            out += _differences(va, vb, f"{prefix}{k}.")
        elif va != vb:
            if k == "shards":
                out.append("the shard plan (trajectories, rows or seeds per shard)")
            else:
                out.append(f"{prefix}{k}: {_short(vb)} in the folder, {_short(va)} now")
    return out


def _short(v) -> str:
    text = json.dumps(v)
    return text if len(text) <= 60 else text[:57] + "..."


def _check_same_plan(new: dict, old: dict, out: Path) -> None:
    keys = ("format", "rows", "samples_per_trajectory", "trajectories", "log_dt", "model",
            "controller", "integrator", "generator", "compression", "shards")
    strip = [{k: v for k, v in s.items() if k in ("file", "trajectories", "rows", "seed")}
             for s in old.get("shards", [])]
    a = {k: new[k] for k in keys}
    b = {k: (strip if k == "shards" else old.get(k)) for k in keys}
    a["versions"] = {k: new["versions"].get(k) for k in _PINNED}
    b["versions"] = {k: (old.get("versions") or {}).get(k) for k in _PINNED}
    diff = _differences(a, b)
    if diff:
        shown = "; ".join(diff[:3]) + (f"; and {len(diff) - 3} more" if len(diff) > 3 else "")
        raise InputError(f"--resume: {out} holds a different dataset ({shown}); run the "
                         "command that made it, or choose another --out")


def _existing(out: Path, entry: dict, recorded: dict | None) -> dict | None:
    """The entry of a shard already on disk, checked; None if it must be made."""
    path = out / entry["file"]
    if not path.exists():
        return None
    side = out / _sidecar(entry["file"])
    if recorded is None and side.is_file():
        with contextlib.suppress(OSError, ValueError):
            recorded = json.loads(side.read_text(encoding="utf-8"))
    digest = sha256(path)
    if recorded is not None and recorded.get("sha256"):
        if recorded["sha256"] != digest:
            raise InputError(f"{path}: does not match its checksum in the manifest (changed or "
                             "damaged since it was written); remove it and run with --resume "
                             "again to make it anew")
    else:
        # written (atomically) but the run stopped before it was recorded: check it is whole
        _, pq = _pyarrow()
        try:
            rows = pq.ParquetFile(path).metadata.num_rows
        except Exception as exc:  # noqa: BLE001 - any unreadable file is the same problem
            raise InputError(f"{path}: not a readable Parquet shard ({exc}); remove it and "
                             "run with --resume again") from None
        if rows != entry["rows"]:
            raise InputError(f"{path}: {rows} rows, the plan has {entry['rows']}; remove it "
                             "and run with --resume again")
    return {**entry, "sha256": digest, "bytes": path.stat().st_size}


def generate_shards(out: str | os.PathLike, gen, shard_cfg: ShardConfig, *,
                    mapper: Mapper | None = None, threads: int | None = None,
                    progress: bool = False) -> dict:
    """Generate a sharded dataset into folder ``out``; returns the manifest.

    ``mapper(fn, tasks)`` runs :func:`make_shard` on each task and returns the results in
    order (default: one after the other here; ``robokit.cluster.map_ordered`` for Ray).
    Without ``shard_cfg.resume`` the folder must be new or empty; with it, the folder's
    manifest must describe the same dataset, and only missing shards are made.
    """
    from robokit.atomic import check_writable

    out = Path(out)
    if out.exists() and not out.is_dir():
        raise InputError(f"{out}: exists and is a file; a sharded dataset is a folder")
    shards = plan(gen, shard_cfg)
    manifest = _manifest(gen, shard_cfg, shards)
    created = not out.exists()
    check_writable(out / MANIFEST)
    try:
        return _generate_into(out, gen, shard_cfg, shards, manifest, mapper, threads, progress)
    except BaseException:
        # a folder this call created and that holds no complete shard goes again
        if created and out.is_dir():
            with contextlib.suppress(OSError):
                leftovers = [p for p in out.iterdir() if p.name != ".lock"]
                if not leftovers:
                    shutil.rmtree(out)
        raise


def _generate_into(out: Path, gen, shard_cfg: ShardConfig, shards: list[dict], manifest: dict,
                   mapper, threads, progress) -> dict:
    from robokit.atomic import write_json

    with _lock(out):
        old = None
        if (out / MANIFEST).exists():
            if not shard_cfg.resume:
                raise InputError(f"{out}: holds a sharded dataset already ({MANIFEST}); add "
                                 "--resume to complete it, or choose another --out")
            old = read_manifest(out)
            _check_same_plan(manifest, old, out)
        else:
            others = [p.name for p in out.iterdir() if p.name != ".lock"] if out.is_dir() \
                else []
            if others:
                raise InputError(f"{out}: folder is not empty and holds no {MANIFEST} "
                                 f"({others[0]}, ...); choose a new or empty folder")
            write_json(out / MANIFEST, manifest)
        recorded = {s["file"]: s for s in (old or {}).get("shards", []) if s.get("sha256")}
        done, todo = {}, []
        for entry in shards:
            have = _existing(out, entry, recorded.get(entry["file"])) if old else None
            if have is not None:
                done[entry["file"]] = have
            else:
                todo.append({"out": str(out), "entry": entry, "generator": gen,
                             "compression": shard_cfg.compression,
                             "threads": gen.threads if threads is None else threads})
        made = (mapper or (lambda f, xs: _local_map(f, xs, progress)))(make_shard, todo)
        for entry in made:
            done[entry["file"]] = entry
        manifest["shards"] = [done[s["file"]] for s in shards]
        manifest["complete"] = True
        manifest["made_now"] = [e["file"] for e in made]
        write_json(out / MANIFEST, {k: v for k, v in manifest.items() if k != "made_now"})
        for s in shards:
            with contextlib.suppress(OSError):
                (out / _sidecar(s["file"])).unlink()
    return manifest


# ---------------------------------------------------------------- reading


def is_sharded(path: str | os.PathLike) -> bool:
    return Path(path).is_dir()


def select(manifest: dict, names: str | Sequence[str] | None) -> list[str]:
    """Shard files named by index ('3'), file name, or a comma list of those."""
    files = [s["file"] for s in manifest["shards"]]
    if names is None:
        return []
    parts = [p.strip() for p in names.split(",") if p.strip()] if isinstance(names, str) \
        else [str(p) for p in names]
    out = []
    for p in parts:
        candidates = (p, f"{SHARD_DIR}/{p}", f"{SHARD_DIR}/{p}.parquet", f"{p}.parquet")
        hit = next((c for c in candidates if c in files), None)
        if p.isdigit() and int(p) < len(files):
            out.append(files[int(p)])
        elif hit is not None:
            out.append(hit)
        else:
            raise InputError(f"no shard {p!r}: give indices 0..{len(files) - 1} or names "
                             f"like {Path(files[0]).stem}")
    return list(dict.fromkeys(out))


def iter_shard(path: str | os.PathLike, *, log_dt: float | None = None,
               batch_rows: int = ROW_GROUP) -> Iterator[Dataset]:
    """The samples of one shard as Dataset chunks (record batches), without loading it whole."""
    _, pq = _pyarrow()
    path = Path(path)
    if not path.is_file():
        raise InputError(f"{path}: missing shard; run the generate command again with --resume "
                         "to make it")
    try:
        pf = pq.ParquetFile(path)
    except Exception as exc:  # noqa: BLE001
        raise InputError(f"{path}: not a readable Parquet shard ({exc})") from None
    names = pf.schema_arrow.names
    missing = [c for c in ("t", "trajectory", *SIGNAL_COLUMNS) if c not in names]
    if missing:
        raise InputError(f"{path}: missing columns {', '.join(missing)}")
    has_des = all(c in names for c in DESIRED_COLUMNS)
    meta = {"log_dt": log_dt} if log_dt else {}
    for batch in pf.iter_batches(batch_size=batch_rows):
        col = {n: batch.column(n).to_numpy(zero_copy_only=False) for n in batch.schema.names}
        sig = np.column_stack([col[c] for c in SIGNAL_COLUMNS]).astype(float)
        ds = Dataset(t=col["t"].astype(float), traj=col["trajectory"].astype(np.int64),
                     q=sig[:, 0:3], qd=sig[:, 3:6], qdd=sig[:, 6:9], u=sig[:, 9:12],
                     meta=dict(meta))
        if has_des:
            des = np.column_stack([col[c] for c in DESIRED_COLUMNS]).astype(float)
            ds = dataclasses.replace(ds, q_des=des[:, 0:3], qd_des=des[:, 3:6])
        if not np.all(np.isfinite(sig)):
            raise InputError(f"{path}: non-finite values in the signals")
        yield ds


def read_all(out: str | os.PathLike, files: Sequence[str] | None = None) -> Dataset:
    """Every sample of the named shards (default all) in memory, in shard order."""
    man = read_manifest(out)
    files = files if files is not None else [s["file"] for s in man["shards"]]
    parts = [c for f in files for c in iter_shard(Path(out) / f, log_dt=man.get("log_dt"))]
    if len(parts) == 1:
        return parts[0]
    cat = {k: np.concatenate([getattr(p, k) for p in parts])
           for k in ("t", "traj", "q", "qd", "qdd", "u")}
    ds = Dataset(**cat, meta={"log_dt": man.get("log_dt")})
    if all(getattr(p, "q_des", None) is not None for p in parts):
        ds = dataclasses.replace(ds, q_des=np.concatenate([p.q_des for p in parts]),
                                 qd_des=np.concatenate([p.qd_des for p in parts]))
    return ds
