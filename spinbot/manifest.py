"""The manifest of a sharded Spinbot dataset: the shard plan, provenance, and the checks that a
folder is what its manifest says, before anything is fitted to it.

A sharded dataset is a folder that every Parquet reader opens as it is::

    DIR/shard-00000.parquet        whole trajectories, one row per sample
    DIR/shard-00001.parquet
    DIR/__spinbot__/manifest.json  provenance, the shard plan, row counts and checksums

Readers skip ``__spinbot__/`` (pyarrow, pandas, Ray skip names that start with ``_`` or
``.``; Hugging Face ``datasets`` skips folders that start with ``__``; duckdb's and polars'
``DIR/*.parquet`` do not match it). The folder also holds, while a generation runs, its lock,
the record of each finished shard and the shard being written.
"""

from __future__ import annotations

import hashlib
import json
import math
import os
import re
from pathlib import Path

import numpy as np

from robokit.config import is_int, is_real
from robokit.errors import InputError

FORMAT = "spinbot-shards/2"
#: the folder of everything in a dataset that is not a shard (readers skip it)
META_DIR = "__spinbot__"
MANIFEST = f"{META_DIR}/manifest.json"
#: the manifest of the first layout (DIR/manifest.json, DIR/shards/), refused in one line
OLD_MANIFEST = "manifest.json"
#: most shards in one dataset (a plan beyond it is a mistake, refused up front)
MAX_SHARDS = 100_000
#: default shard size when only the folder is given
DEFAULT_SHARD_SAMPLES = 1 << 20
#: package versions that must agree for the bytes of a shard to be reproducible
PINNED = ("hw5-robot-learning", "mujoco", "numpy", "scipy", "pyarrow")
_SHA = re.compile(r"[0-9a-f]{64}")


def shard_name(k: int) -> str:
    return f"shard-{k:05d}.parquet"


def shard_seeds(seed: int, n: int) -> list[int]:
    """The seeds of n shards: ``SeedSequence(seed).spawn(n)[k]``, first 63 bits."""
    return [int(child.generate_state(1, np.uint64)[0] >> np.uint64(1))
            for child in np.random.SeedSequence(seed).spawn(n)]


def plan(gen, shard_cfg) -> list[dict]:
    """The shards of a generation: file, trajectory range [lo, hi), seed, rows."""
    trajs, samples = gen.trajectories, gen.samples
    if shard_cfg.shards is not None:
        n = shard_cfg.shards
        if n > trajs:
            raise InputError(f"{n} shards need at least {n} trajectories (a shard holds whole "
                             f"trajectories), got --trajectories {trajs}")
    else:
        size = shard_cfg.shard_samples or DEFAULT_SHARD_SAMPLES
        n = math.ceil(trajs / max(1, size // samples))
        if n > MAX_SHARDS:
            raise InputError(f"{trajs} trajectories of {samples} samples make {n} shards of "
                             f"--shard-samples {size}, more than {MAX_SHARDS}; give a larger "
                             "--shard-samples or fewer trajectories")
    bounds = [k * trajs // n for k in range(n + 1)]
    seeds = shard_seeds(gen.seed, n)
    return [{"file": shard_name(k), "trajectories": [bounds[k], bounds[k + 1]],
             "rows": (bounds[k + 1] - bounds[k]) * samples,
             "seed": seeds[k]} for k in range(n)]


def build(gen, shard_cfg, shards: list[dict]) -> dict:
    """The manifest of a planned generation (``complete`` False until every shard is made)."""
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


def shard_record(manifest: dict, k: int) -> dict:
    """What shard k records about its dataset in its Parquet key-value metadata, beside the
    metadata of a single-file dataset made with the shard's own configuration (which
    ``spinbot identify`` reads as it reads a file's): its place and the dataset's configuration."""
    entry = manifest["shards"][k]
    return {"versions": {p: manifest["versions"].get(p) for p in PINNED},
            "shard": {key: entry[key] for key in ("file", "trajectories", "rows", "seed")}
            | {"index": k, "of": len(manifest["shards"])},
            "dataset": {key: manifest[key] for key in ("format", "rows", "trajectories",
                                                       "samples_per_trajectory", "log_dt",
                                                       "generator")}}


def sha256(path: str | os.PathLike, block: int = 1 << 22) -> str:
    h = hashlib.sha256()
    with open(path, "rb") as fh:
        while chunk := fh.read(block):
            h.update(chunk)
    return h.hexdigest()


# ---------------------------------------------------------------- reading and checking


def read(out: str | os.PathLike) -> dict:
    """The manifest of folder ``out``, checked for shape and for agreement with its own plan
    (seeds, trajectory ranges, rows); InputError in one line otherwise."""
    out = Path(out)
    path = out / MANIFEST
    if not path.is_file():
        if (out / OLD_MANIFEST).is_file():
            raise InputError(f"{out}: a sharded dataset of an older layout (manifest.json and "
                             "shards/); make it anew with spinbot generate")
        raise InputError(f"{out}: no {MANIFEST}: not a sharded Spinbot dataset")
    try:
        man = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError, ValueError) as exc:
        raise InputError(f"{path}: cannot read the manifest: {' '.join(str(exc).split())}") \
            from None
    if not isinstance(man, dict) or man.get("format") != FORMAT:
        raise InputError(f"{path}: not a {FORMAT} manifest")
    _check_shape(man, path)
    return man


def _check_shape(man: dict, path: Path) -> None:
    def bad(what: str):
        raise InputError(f"{path}: damaged manifest: {what}")

    for key, low in (("rows", 0), ("samples_per_trajectory", 1), ("trajectories", 1)):
        if not (is_int(man.get(key)) and man[key] >= low):
            bad(f"{key} must be an integer >= {low}, got {_short(man.get(key))}")
    if not isinstance(man.get("complete"), bool):
        bad("complete must be true or false")
    if not (is_real(man.get("log_dt")) and math.isfinite(man["log_dt"]) and man["log_dt"] > 0):
        bad(f"log_dt must be a positive number of seconds, got {_short(man.get('log_dt'))}")
    gen = man.get("generator")
    if not (isinstance(gen, dict) and is_int(gen.get("seed")) and gen["seed"] >= 0):
        bad("generator must be an object with an integer seed >= 0")
    if not isinstance(man.get("versions"), dict):
        bad("versions must be an object")
    shards = man.get("shards")
    if not (isinstance(shards, list) and shards and all(isinstance(s, dict) for s in shards)):
        bad(f"shards must be a non-empty list of objects, got {_short(shards)}")
    lo, spt = 0, man["samples_per_trajectory"]
    seeds = shard_seeds(gen["seed"], len(shards)) if len(shards) <= MAX_SHARDS else []
    for k, s in enumerate(shards):
        r = s.get("trajectories")
        if s.get("file") != shard_name(k):
            bad(f"shard {k} must be file {shard_name(k)}, got {_short(s.get('file'))}")
        if not (isinstance(r, list) and len(r) == 2 and all(is_int(x) for x in r)
                and r[0] == lo and r[1] > lo):
            bad(f"{shard_name(k)}: trajectories must be [{lo}, hi) with hi > {lo}, got {_short(r)}")
        if s.get("rows") != (r[1] - r[0]) * spt or not is_int(s.get("rows")):
            bad(f"{shard_name(k)}: rows must be {(r[1] - r[0]) * spt}, got {_short(s.get('rows'))}")
        if k >= len(seeds) or s.get("seed") != seeds[k]:
            bad(f"{shard_name(k)}: seed {_short(s.get('seed'))} is not shard {k}'s of seed "
                f"{gen['seed']}")
        if man["complete"] or "sha256" in s:
            if not (isinstance(s.get("sha256"), str) and _SHA.fullmatch(s["sha256"])):
                bad(f"{shard_name(k)}: sha256 must be 64 hex digits")
            if not (is_int(s.get("bytes")) and s["bytes"] > 0):
                bad(f"{shard_name(k)}: bytes must be an integer > 0")
        lo = r[1]
    if lo != man["trajectories"]:
        bad(f"the shards hold trajectories [0, {lo}), the dataset {man['trajectories']}")
    if sum(s["rows"] for s in shards) != man["rows"]:
        bad(f"the shards hold {sum(s['rows'] for s in shards)} rows, the dataset {man['rows']}")


def foreign_entries(out: Path, man: dict | None) -> list[str]:
    """What in ``out`` is not this project's: neither a shard of the plan nor META_DIR."""
    mine = {META_DIR} | {s["file"] for s in (man or {}).get("shards", [])}
    try:
        return sorted(p.name for p in out.iterdir() if p.name not in mine)
    except OSError:
        return []


def verify(out: str | os.PathLike) -> dict:
    """Check a complete dataset against its manifest before it is used: every shard there, no
    other data beside them, and each shard's bytes (size, SHA-256), schema (the columns and
    their types), rows, nulls and recorded seed and configuration as the manifest says.
    Returns the manifest; InputError in one line naming the first problem."""
    from spinbot import parquet

    out = Path(out)
    man = read(out)
    if not man["complete"]:
        raise InputError(f"{out}: the dataset is incomplete (an interrupted generation); run "
                         "the generate command again with --resume")
    extra = [e for e in foreign_entries(out, man) if not e.startswith((".", "_"))]
    if extra:
        raise InputError(f"{out}: holds {extra[0]}, which is not in its manifest (readers of the "
                         "folder would read it); move it elsewhere")
    _, pq = parquet._pa()
    names = None
    for k, s in enumerate(man["shards"]):
        path = out / s["file"]
        if not path.is_file():
            raise InputError(f"{path}: missing shard; run the generate command again with "
                             "--resume to make it")
        if path.stat().st_size != s["bytes"] or sha256(path) != s["sha256"]:
            raise InputError(f"{path}: does not match its checksum in the manifest (changed or "
                             "damaged since it was written); remove it and run the generate "
                             "command again with --resume")
        try:
            md = pq.ParquetFile(path).metadata
        except Exception as exc:  # noqa: BLE001 - checksum matched, so this is a foreign file
            raise InputError(f"{path}: not a readable Parquet shard ({exc})") from None
        sch = md.schema.to_arrow_schema()
        written = parquet.schema(parquet.check_schema(sch, str(path), exact=True)).names
        if sch.names != written:
            raise InputError(f"{path}: columns {', '.join(sch.names)}, expected "
                             f"{', '.join(written)}")
        if names is None:
            names = sch.names
        if sch.names != names:
            raise InputError(f"{path}: columns {', '.join(sch.names)} differ from "
                             f"{man['shards'][0]['file']}'s")
        if md.num_rows != s["rows"]:
            raise InputError(f"{path}: {md.num_rows} rows, the manifest has {s['rows']}")
        _check_recorded(path, parquet.file_metadata(sch), man, k)
        _check_nulls(path, md)
    return man


def _check_recorded(path: Path, meta: dict | None, man: dict, k: int) -> None:
    """The shard's own record of where it belongs agrees with the manifest."""
    entry = man["shards"][k]
    rec = (meta or {}).get("shard") or {}
    want = {key: entry[key] for key in ("file", "trajectories", "rows", "seed")}
    got = {key: rec.get(key) for key in want}
    if got != want or ((meta or {}).get("dataset") or {}).get("generator") != man["generator"]:
        raise InputError(f"{path}: its recorded seed, trajectories or configuration are not "
                         "the manifest's (a shard of another dataset)")


def _check_nulls(path: Path, md) -> None:
    for g in range(md.num_row_groups):
        rg = md.row_group(g)
        for c in range(rg.num_columns):
            st = rg.column(c).statistics
            if st is not None and st.has_null_count and st.null_count:
                raise InputError(f"{path}: null values in column {rg.column(c).path_in_schema}")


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
    text = json.dumps(v, default=repr)
    return text if len(text) <= 60 else text[:57] + "..."


def check_same_plan(new: dict, old: dict, out: Path) -> None:
    """InputError unless the folder's manifest ``old`` describes the dataset ``new`` plans."""
    keys = ("format", "rows", "samples_per_trajectory", "trajectories", "log_dt", "model",
            "controller", "integrator", "generator", "compression", "shards")
    strip = [{k: v for k, v in s.items() if k in ("file", "trajectories", "rows", "seed")}
             for s in old.get("shards", [])]
    a = {k: new[k] for k in keys}
    b = {k: (strip if k == "shards" else old.get(k)) for k in keys}
    a["versions"] = {k: new["versions"].get(k) for k in PINNED}
    b["versions"] = {k: (old.get("versions") or {}).get(k) for k in PINNED}
    diff = _differences(a, b)
    if diff:
        shown = "; ".join(diff[:3]) + (f"; and {len(diff) - 3} more" if len(diff) > 3 else "")
        raise InputError(f"--resume: {out} holds a different dataset ({shown}); run the "
                         "command that made it, or choose another --out")
