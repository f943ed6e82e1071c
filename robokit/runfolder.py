"""Run folders written as a whole: a reader sees the complete old run or the complete new one.

    with run_folder(out, configs={"search": cfg, "task": task_cfg}) as tmp:
        write_json(tmp / "summary.json", ...)      # every output goes into tmp
        save(fig, tmp / "curve.png")

* Before the work starts: the location is checked (a writable parent, ``out`` not a file, not a
  non-empty folder that is not a run folder), and a lock beside it refuses a second writer of
  the same folder with one line.
* The run is built in a hidden temporary folder beside ``out``; on success ``run.json`` (every
  config field, the command line, package versions, the machine, timings) is added and the
  folder replaces ``out`` whole: files of an earlier run into the same folder do not survive.
* On an error, Ctrl-C or SIGTERM the temporary folder is removed and ``out`` is untouched.

Paths recorded inside a run's files should be relative to the run folder (``tmp`` is renamed).
"""

from __future__ import annotations

import contextlib
import fcntl
import os
import shutil
import tempfile
import time
from collections.abc import Iterator
from pathlib import Path
from typing import Any

from robokit.atomic import os_reason, umask, write_json
from robokit.errors import InputError

RUN_FILE = "run.json"


def _record(configs: dict[str, Any] | None) -> dict:
    import dataclasses

    from robokit.config import to_dict

    out = {}
    for name, cfg in (configs or {}).items():
        out[name] = to_dict(cfg) if dataclasses.is_dataclass(cfg) else cfg
    return out


def target(out: str | os.PathLike) -> Path:
    """Where a run for ``out`` goes: ``out`` itself, or where it points when it is a symbolic
    link (the link stays and the run is written through it)."""
    out = Path(out)
    if out.is_symlink():
        return Path(os.path.realpath(out))
    return out


def check_run_location(out: Path) -> None:
    """One line now if ``out`` cannot become a run folder (before any work is done)."""
    out = target(out)
    if out.name in ("", ".", "..") or _holds_cwd(out):
        raise InputError(f"{out}: a run folder is replaced as a whole, so it cannot be the "
                         "current folder or one above it; give a new folder name (e.g. --out "
                         "run1)")
    if out.exists() and not out.is_dir():
        raise InputError(f"{out}: exists and is a file, not a run folder")
    if out.is_dir() and not (out / RUN_FILE).is_file():
        try:
            nonempty = any(out.iterdir())
        except OSError as exc:
            raise InputError(f"cannot use {out}: {os_reason(exc)}") from exc
        if nonempty:
            raise InputError(f"{out}: folder is not empty and holds no {RUN_FILE} (not a run "
                             "folder); choose a new or empty folder")


def _holds_cwd(out: Path) -> bool:
    """``out`` is the current folder or one of its ancestors (it cannot be renamed away)."""
    try:
        here, there = Path.cwd().resolve(), out.resolve()
    except OSError:
        return False
    return here == there or there in here.parents


@contextlib.contextmanager
def run_folder(out: str | os.PathLike, *, configs: dict[str, Any] | None = None,
               command: list[str] | None = None, extra: dict | None = None) -> Iterator[Path]:
    """Build a run folder in a temporary folder beside ``out``; move it into place on success."""
    from robokit import provenance

    out = target(out)
    check_run_location(out)
    parent = out.parent
    try:
        parent.mkdir(parents=True, exist_ok=True)
    except FileExistsError as exc:
        raise InputError(f"{parent}: a part of the path is a file, not a folder") from exc
    except OSError as exc:
        raise InputError(f"cannot create {parent}: {os_reason(exc)}") from exc
    lock_path = parent / f".{out.name}.lock"
    with exclusive_lock(lock_path, f"{out}: another run is writing this folder now (lock "
                        f"{lock_path.name}); wait for it or choose another --out"):
        try:
            tmp = Path(tempfile.mkdtemp(prefix=f".{out.name}.", suffix=".tmp", dir=parent))
            os.chmod(tmp, 0o777 & ~umask())
        except OSError as exc:
            raise InputError(f"cannot write in {parent}: {os_reason(exc)}") from exc
        started, t0 = time.strftime("%Y-%m-%dT%H:%M:%S%z"), time.perf_counter()
        try:
            yield tmp
            record = {
                "command": command if command is not None else provenance.command(),
                "configs": _record(configs),
                "versions": provenance.versions(),
                "machine": provenance.machine(),
                "started": started,
                "seconds": time.perf_counter() - t0,
            }
            record.update(extra or {})
            write_json(tmp / RUN_FILE, record)
            _swap(tmp, out)
        except BaseException:
            from robokit import signals

            with signals.held(raise_at_end=False):  # a second Ctrl-C cannot leave half of it
                shutil.rmtree(tmp, ignore_errors=True)
            raise


@contextlib.contextmanager
def exclusive_lock(path: Path, busy: str, *, remove: bool = True) -> Iterator[None]:
    """Hold an exclusive lock file for the block; a second holder gets InputError(busy) at once.
    ``remove``: delete the lock file afterwards."""
    try:
        fh = open(path, "w")  # noqa: SIM115 - held for the whole block
    except OSError as exc:
        raise InputError(f"cannot write in {path.parent}: {os_reason(exc)}") from exc
    try:
        try:
            fcntl.flock(fh, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            raise InputError(busy) from None
        yield
    finally:
        if remove:
            with contextlib.suppress(OSError):
                path.unlink()
        fh.close()


def _swap(tmp: Path, out: Path) -> None:
    """Replace ``out`` by ``tmp`` (two renames; ``out`` is never a mix of the two)."""
    if out.exists():
        old = Path(tempfile.mkdtemp(prefix=f".{out.name}.", suffix=".old", dir=out.parent))
        os.rename(out, old / "run")
        try:
            os.rename(tmp, out)
        except BaseException:
            os.rename(old / "run", out)
            raise
        shutil.rmtree(old, ignore_errors=True)
    else:
        os.rename(tmp, out)
