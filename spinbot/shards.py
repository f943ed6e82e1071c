"""Sharded Spinbot datasets: Parquet shards and a manifest, streamed, resumable, local or Ray.

A sharded dataset is a folder that any Parquet reader opens as it is (see
:mod:`spinbot.manifest`)::

    DIR/shard-00000.parquet        one row per sample: t, traj, q1..q3, qd1..qd3, qdd1..qdd3,
    DIR/shard-00001.parquet        u1..u3 and, where recorded, q_des1..3, qd_des1..3
    ...
    DIR/__spinbot__/manifest.json  provenance, the shard plan, rows and checksums

    pandas.read_parquet("DIR")     pyarrow.dataset.dataset("DIR")     ray.data.read_parquet("DIR")
    polars.scan_parquet("DIR/*.parquet")     duckdb: read_parquet('DIR/*.parquet')

Every column carries its unit and meaning in the Arrow field metadata and every shard its
generating configuration in the file's key-value metadata (:mod:`spinbot.parquet`), so a shard
copied alone describes itself. Each shard holds whole trajectories and is simulated from its own
seed (``SeedSequence(seed).spawn(shards)``): the same command gives byte-identical shards locally
or on Ray. Generation streams (a shard is written chunk by chunk as row groups), each shard is
staged inside ``__spinbot__/``, recorded there, then renamed into place, and ``resume`` checks
the manifest and the checksums and makes only the shards that are missing. A generation that is
refused or fails before any shard is whole leaves nothing behind.
"""

from __future__ import annotations

import contextlib
import dataclasses
import json
import os
import shutil
from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from robokit.config import check_fields, option
from robokit.errors import InputError
from spinbot import manifest as mf
from spinbot import parquet
from spinbot.dataset import Dataset
from spinbot.manifest import MANIFEST, MAX_SHARDS, META_DIR, plan, sha256, shard_name  # noqa: F401

FORMAT = mf.FORMAT
#: rows per Parquet row group
ROW_GROUP = 1 << 18
#: where a shard is written before it is renamed into place (inside META_DIR)
STAGING = f"{META_DIR}/staging"
#: bytes on disk per sample and column, an upper estimate (measured: 9.1 uncompressed, 8.4 zstd)
BYTES_PER_VALUE = 9.5

read_manifest = mf.read
verify = mf.verify


@dataclass(frozen=True)
class ShardConfig:
    """How to cut a generated dataset into Parquet shards (options of ``spinbot generate``)."""

    shards: int | None = option(None, help="write a sharded dataset (--out is a folder) of this "
                                "many Parquet shards of whole trajectories",
                                default_text="one shard per about 1M samples",
                                integer=True, low=1, high=MAX_SHARDS, nullable=True)
    shard_samples: int | None = option(None, unit="samples",
                                       help="instead of --shards: samples per shard (rounded "
                                            "down to whole trajectories)",
                                       default_text="none", integer=True, low=1, nullable=True)
    resume: bool = option(False, help="complete an interrupted sharded generation into --out: "
                          "checks the manifest and checksums, makes only the missing shards "
                          "and refuses shards it did not write")
    compression: str = option("zstd", choices=("zstd", "snappy", "none"),
                              help="Parquet compression of the shards")

    def __post_init__(self):
        check_fields(self)
        if self.shards is not None and self.shard_samples is not None:
            raise InputError("give --shards or --shard-samples, not both")

    @property
    def sharded(self) -> bool:
        return self.shards is not None or self.shard_samples is not None or self.resume


@dataclass(frozen=True)
class ShardTask:
    """One shard to simulate and write: all :func:`make_shard` needs, wherever it runs."""

    out: str  #: the dataset folder
    file: str  #: the shard's file name in it
    trajectories: tuple[int, int]  #: global trajectory range [lo, hi)
    rows: int
    seed: int
    generator: object  #: the dataset's GenerateConfig
    compression: str
    threads: int
    record: dict  #: the shard's place in the dataset, for its key-value metadata


# ---------------------------------------------------------------- writing one shard


def make_shard(task: ShardTask) -> dict:
    """Simulate one shard and write it atomically; returns its manifest entry (with the
    checksum). The shard is staged in ``__spinbot__/staging``, its record (checksum) written
    beside the manifest, then it is renamed into place: a shard in the folder always has a
    record. Runs anywhere (a Ray worker too): it depends only on ``task``."""
    from robokit.atomic import atomic_path, write_json
    from spinbot.generation import generate

    _, pq = parquet._pa()
    out = Path(task.out)
    lo, hi = task.trajectories
    gen = dataclasses.replace(task.generator, trajectories=hi - lo, seed=task.seed,
                              threads=task.threads)
    compression = None if task.compression == "none" else task.compression
    staged, rows = out / STAGING / f"{task.file}.part", 0  # no reader's *.parquet
    with atomic_path(staged, suffix=".tmp") as tmp:
        writer = None
        try:
            for chunk in generate(gen):
                chunk = dataclasses.replace(chunk, traj=chunk.traj + lo)
                if writer is None:
                    sch = parquet.schema(chunk.has_desired, {**chunk.meta, **task.record})
                    writer = pq.ParquetWriter(tmp, sch, compression=compression)
                # row groups of at most ROW_GROUP rows: the Arrow copy of a piece stays small
                for a in range(0, len(chunk), ROW_GROUP):
                    writer.write_table(parquet.table(chunk, sch, a, a + ROW_GROUP))
                rows += len(chunk)
                del chunk
        finally:
            if writer is not None:
                writer.close()
    if rows != task.rows:  # pragma: no cover - generate() yields what it was asked
        raise RuntimeError(f"{task.file}: {rows} rows, planned {task.rows}")
    entry = {"file": task.file, "trajectories": [lo, hi], "rows": rows, "seed": task.seed,
             "sha256": sha256(staged), "bytes": staged.stat().st_size}
    write_json(_record(out, task.file), entry)
    os.replace(staged, out / task.file)
    return entry


def _record(out: Path, file: str) -> Path:
    """The record of a written shard, until the manifest holds it."""
    return out / META_DIR / f"{file}.json"


# ---------------------------------------------------------------- the whole dataset


Mapper = Callable[[Callable[[ShardTask], dict], list[ShardTask]], list[dict]]


def _local_map(fn, items, progress: bool = False):
    if progress:
        from tqdm import tqdm

        items = tqdm(items, unit="shard", desc="generate")
    return [fn(x) for x in items]


@contextlib.contextmanager
def _lock(out: Path):
    """The folder's lock (inside __spinbot__/): one generation at a time. The lock file is
    removed by its holder only (a refused second generation leaves the holder's file)."""
    from robokit.runfolder import exclusive_lock

    (out / META_DIR).mkdir(parents=True, exist_ok=True)
    path = out / META_DIR / "lock"
    with exclusive_lock(path, f"{out}: another generation is writing this folder now; wait for "
                        "it to finish", remove=False):
        try:
            yield
        finally:
            with contextlib.suppress(OSError):
                path.unlink()


def _preflight(out: Path, gen, shards: list[dict]) -> None:
    """Refuse, before anything is written, what cannot be made: too many shards, a shard's
    simulation that cannot fit in memory or cannot be stable, more data than the disk holds."""
    from robokit import memory
    from spinbot.generation import check_feasible, trajectory_limits
    from spinbot.model import build_model, read_params

    model = build_model(gen.overrides, scene=False)
    widest = max(s["trajectories"][1] - s["trajectories"][0] for s in shards)
    check_feasible(dataclasses.replace(gen, trajectories=widest), model, read_params(model))
    trajectory_limits(model, gen.margin)
    todo = [s for s in shards if not (out / s["file"]).exists()]
    need = sum(s["rows"] for s in todo) * 20 * BYTES_PER_VALUE
    memory.check_disk(need, out, f"{sum(s['rows'] for s in todo)} samples in Parquet shards",
                      "fewer --samples or --trajectories, or another --out")


def _fresh(out: Path, resume: bool) -> bool:
    """Whether ``out`` is new (or empty); InputError if it holds anything but a dataset of ours
    to resume. Nothing is deleted."""
    if not out.exists():
        return True
    if not out.is_dir():
        raise InputError(f"{out}: exists and is a file; a sharded dataset is a folder")
    if (out / MANIFEST).exists():
        if not resume:
            raise InputError(f"{out}: holds a sharded dataset already ({MANIFEST}); add "
                             "--resume to complete it, or choose another --out")
        return False
    if (out / mf.OLD_MANIFEST).is_file():
        mf.read(out)  # refused in one line
    others = mf.foreign_entries(out, None)
    if others:
        raise InputError(f"{out}: folder is not empty and holds no sharded Spinbot dataset "
                         f"({others[0]}{', ...' if len(others) > 1 else ''}); choose a new or "
                         "empty folder")
    return True


def generate_shards(out: str | os.PathLike, gen, shard_cfg: ShardConfig, *,
                    mapper: Mapper | None = None, threads: int | None = None,
                    progress: bool = False) -> dict:
    """Generate a sharded dataset into folder ``out``; returns the manifest.

    ``mapper(fn, tasks)`` runs :func:`make_shard` on each :class:`ShardTask` and returns the
    results in order (default: one after the other here; ``robokit.cluster.Backend.mapper`` for
    Ray). Without ``shard_cfg.resume`` the folder must be new or empty; with it, the folder's
    manifest must describe the same dataset, and only missing shards are made. Everything is
    checked before anything is written; a fresh generation that is refused, or stopped before
    a shard is whole, removes what it wrote.
    """
    from robokit.atomic import check_writable
    from spinbot.generation import GenerateConfig

    if not isinstance(gen, GenerateConfig) or not isinstance(shard_cfg, ShardConfig):
        raise InputError("generate_shards takes a GenerateConfig and a ShardConfig")
    out = Path(out)
    fresh = _fresh(out, shard_cfg.resume)
    shards = plan(gen, shard_cfg)
    man = mf.build(gen, shard_cfg, shards)
    _preflight(out, gen, shards)
    created = not out.exists()
    check_writable(out / ".probe" if out.exists() else out, folder=not out.exists())
    with _lock(out):
        try:
            fresh = _fresh(out, shard_cfg.resume)  # again, holding the lock
            return _generate_into(out, gen, shard_cfg, shards, man, fresh, mapper, threads,
                                  progress)
        except BaseException as exc:
            if fresh and (_refused(exc) or not _any_whole(out, shards)):
                _remove_written(out, created, shards)
            raise


def _refused(exc: BaseException) -> bool:
    """An error that the same command meets again: the project's own (bad input, a numerical
    failure), not an interruption or a cluster's failure (after which --resume goes on)."""
    from robokit import errors
    from robokit.cluster import TaskFailed

    cluster = (TaskFailed, getattr(errors, "ClusterError", TaskFailed))
    return isinstance(exc, errors.RobokitError) and not isinstance(exc, cluster)


def _any_whole(out: Path, shards: list[dict]) -> bool:
    return any((out / s["file"]).exists() for s in shards)


def _remove_written(out: Path, created: bool, shards: list[dict]) -> None:
    """Remove what a fresh generation wrote (the folder itself if it made it)."""
    with contextlib.suppress(OSError):
        if created:
            shutil.rmtree(out)
            return
        for s in shards:
            with contextlib.suppress(FileNotFoundError):
                (out / s["file"]).unlink()
        shutil.rmtree(out / META_DIR)


def _generate_into(out: Path, gen, shard_cfg: ShardConfig, shards: list[dict], man: dict,
                   fresh: bool, mapper, threads, progress) -> dict:
    from robokit.atomic import write_json

    old = None
    if fresh:
        for p in (out / META_DIR).iterdir():  # ours, from a run stopped before its manifest
            if p.name != "lock":
                shutil.rmtree(p) if p.is_dir() else p.unlink()
        write_json(out / MANIFEST, man)
    else:
        old = mf.read(out)
        mf.check_same_plan(man, old, out)
        foreign = mf.foreign_entries(out, man)
        if foreign:
            raise InputError(f"--resume: {out} holds {foreign[0]}, which is not a shard of this "
                             "dataset; move it elsewhere")
    recorded = {s["file"]: s for s in (old or {}).get("shards", []) if s.get("sha256")}
    done, todo = {}, []
    for k, entry in enumerate(shards):
        have = _existing(out, entry, recorded.get(entry["file"])) if old else None
        if have is not None:
            done[entry["file"]] = have
        else:
            todo.append(ShardTask(
                out=str(out), file=entry["file"], trajectories=tuple(entry["trajectories"]),
                rows=entry["rows"], seed=entry["seed"], generator=gen,
                compression=shard_cfg.compression, record=mf.shard_record(man, k),
                threads=gen.threads if threads is None else threads))
    shutil.rmtree(out / STAGING, ignore_errors=True)  # a shard a killed worker was writing
    made = (mapper or (lambda f, xs: _local_map(f, xs, progress)))(make_shard, todo)
    for entry in made:
        done[entry["file"]] = entry
    man["shards"] = [done[s["file"]] for s in shards]
    man["complete"] = True
    write_json(out / MANIFEST, man)
    for s in shards:
        with contextlib.suppress(OSError):
            _record(out, s["file"]).unlink()
    shutil.rmtree(out / STAGING, ignore_errors=True)
    return {**man, "made_now": [e["file"] for e in made]}


def _existing(out: Path, entry: dict, recorded: dict | None) -> dict | None:
    """The entry of a shard already on disk, checked against its record; None if it must be
    made. A shard with no record (in the manifest or beside it) was not written by this
    generation and is refused."""
    path = out / entry["file"]
    if not path.exists():
        return None
    if recorded is None:
        with contextlib.suppress(OSError, ValueError):
            side = json.loads(_record(out, entry["file"]).read_text(encoding="utf-8"))
            same = isinstance(side, dict) and all(side.get(k) == entry[k] for k in
                                                  ("file", "trajectories", "rows", "seed"))
            recorded = side if same else None
    if recorded is None or not isinstance(recorded.get("sha256"), str):
        raise InputError(f"--resume: {path} was not written by this generation (it has no "
                         "record); remove it and run with --resume again")
    digest = sha256(path)
    if recorded["sha256"] != digest:
        raise InputError(f"{path}: does not match its checksum in the manifest (changed or "
                         "damaged since it was written); remove it and run with --resume "
                         "again to make it anew")
    return {**entry, "sha256": digest, "bytes": path.stat().st_size}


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
        hit = next((c for c in (p, f"{p}.parquet", Path(p).name) if c in files), None)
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
    """The samples of one shard as Dataset chunks (record batches through pyarrow.dataset),
    without loading it whole; the columns must have exactly the types the shards are written
    with, and hold no nulls and no non-finite values."""
    path = Path(path)
    if not path.is_file():
        raise InputError(f"{path}: missing shard; run the generate command again with --resume "
                         "to make it")
    yield from parquet.iter_batches(path, exact=True, log_dt=log_dt, batch_rows=batch_rows)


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
