"""Atomic output: write to a temporary file beside the target, then rename over it.

An interrupted or failed write never leaves a half-written file at the target path, and the
temporary file is removed whatever happened (error, Ctrl-C, SIGTERM handled by the CLI). The
file ends with the mode a plain ``open()`` would give it: the mode of the file it replaces, or
0666 less the user's umask.
"""

from __future__ import annotations

import contextlib
import errno
import json
import math
import os
import stat
import tempfile
from collections.abc import Iterator
from pathlib import Path
from typing import IO, Any

from robokit.errors import InputError


def umask() -> int:
    """The process's umask (read without changing it for longer than the call)."""
    mask = os.umask(0o022)
    os.umask(mask)
    return mask


def _target_mode(path: Path, base: int = 0o666) -> int:
    try:
        return path.stat().st_mode & 0o7777
    except OSError:
        return base & ~umask()


def describe_os_error(exc: OSError, path: str | os.PathLike | None = None) -> str:
    """One line naming the path and the problem, e.g. 'out/x.npz: no space left on device'."""
    where = exc.filename if exc.filename is not None else path
    what = os_reason(exc)
    return f"{where}: {what}" if where is not None else what


def os_reason(exc: OSError) -> str:
    """The problem alone, in words ('no space left on device')."""
    where = exc.filename
    if exc.errno == errno.EEXIST and where is not None and Path(where).exists() \
            and not Path(where).is_dir():
        return "is a file, not a folder"
    return {
        errno.ENOSPC: "no space left on device",
        errno.EROFS: "read-only file system",
        errno.EACCES: "permission denied",
        errno.EPERM: "operation not permitted",
        errno.ENOENT: "no such file or folder",
        errno.ENOTDIR: "a part of the path is a file, not a folder",
        errno.EISDIR: "is a folder, not a file",
        errno.EEXIST: "already exists",
        errno.EDQUOT: "disk quota exceeded",
        errno.ENAMETOOLONG: "name too long",
    }.get(exc.errno, (exc.strerror or str(exc)).lower())


def output_target(path: str | os.PathLike) -> tuple[Path, bool]:
    """Where an output for ``path`` goes, and whether it is written *into* (True: a device, a
    FIFO, a pipe or a socket, also behind a link such as ``/dev/stdout`` or ``>(cat)``, which
    is opened as given) rather than replaced by a renamed file (False: a regular file, or a
    new one; a symbolic link is followed, and the link stays)."""
    path = Path(path)
    try:
        st = os.stat(path)  # follows links, the kernel's magic ones (/proc/self/fd/1) too
    except OSError:
        st = None
    if st is not None and not (stat.S_ISREG(st.st_mode) or stat.S_ISDIR(st.st_mode)):
        return path, True
    if path.is_symlink():
        path = Path(os.path.realpath(path))
    return path, False


def check_writable(path: str | os.PathLike, *, folder: bool = False) -> Path:
    """Fail now, in one line, if ``path`` cannot be written (before any work is done).

    Creates the parent folders, then a probe file beside the target, and removes the probe.
    ``folder``: the target is a folder (it must not be an existing file)."""
    path = Path(path)
    if str(path) in ("", "."):
        raise InputError("an empty output path")
    path, into = output_target(path)
    if into and not folder:
        return path  # a device or a pipe: written into, not replaced (see atomic_path)
    if folder:
        if path.exists() and not path.is_dir():
            raise InputError(f"{path}: exists and is a file, not a folder")
    elif path.is_dir():
        raise InputError(f"{path}: is a folder, not a file")
    parent = path.parent
    try:
        parent.mkdir(parents=True, exist_ok=True)
        fd, probe = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".probe", dir=parent)
        os.close(fd)
        os.unlink(probe)
    except FileExistsError as exc:
        raise InputError(f"{parent}: a part of the path is a file, not a folder") from exc
    except OSError as exc:
        raise InputError(f"cannot write {path}: {os_reason(exc)}") from exc
    return path


@contextlib.contextmanager
def atomic_path(path: str | os.PathLike, suffix: str | None = None) -> Iterator[Path]:
    """Yield a temporary path in the target's folder; rename it to ``path`` on success."""
    path = Path(path)
    if str(path) in ("", "."):
        raise InputError("an empty output path")
    path, into = output_target(path)  # a symbolic link: written where it points; it stays
    if into:
        # a device, a FIFO, a pipe or a socket (/dev/null, /dev/full, /dev/stdout, >(cat)):
        # write into it, as a plain open() would, instead of replacing the node by a file
        yield path
        return
    if path.is_dir():
        raise InputError(f"{path}: is a folder, not a file")
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
    except FileExistsError as exc:
        raise InputError(f"{path.parent}: a part of the path is a file, not a folder") from exc
    except OSError as exc:
        raise InputError(f"cannot write {path}: {os_reason(exc)}") from exc
    mode = _target_mode(path)
    try:
        fd, tmp = tempfile.mkstemp(
            prefix=f".{path.name}.", suffix=suffix if suffix is not None else path.suffix,
            dir=path.parent,
        )
    except OSError as exc:
        raise InputError(f"cannot write {path}: {os_reason(exc)}") from exc
    os.close(fd)
    tmp_path = Path(tmp)
    try:
        yield tmp_path
        os.chmod(tmp_path, mode)
        try:
            os.replace(tmp_path, path)
        except OSError as exc:
            raise OSError(exc.errno, exc.strerror, str(path)) from exc
    except BaseException:
        with contextlib.suppress(FileNotFoundError):
            tmp_path.unlink()
        raise


@contextlib.contextmanager
def atomic_open(path: str | os.PathLike, mode: str = "w", **kwargs: Any) -> Iterator[IO]:
    """Open a temporary file for writing; it replaces ``path`` only if the block succeeds."""
    with atomic_path(path) as tmp, open(tmp, mode, **kwargs) as fh:
        yield fh


def write_json(path: str | os.PathLike, obj: Any) -> None:
    """Write ``obj`` as indented, strict JSON (non-finite numbers become null), atomically."""
    text = dumps(obj, indent=2)
    with atomic_open(path, "w", encoding="utf-8") as fh:
        fh.write(text + "\n")


def dumps(obj: Any, **kwargs: Any) -> str:
    """Strict JSON text: numpy values converted, NaN and infinities written as null."""
    return json.dumps(_finite(obj), default=json_default, allow_nan=False, **kwargs)


def _finite(obj: Any) -> Any:
    import numpy as np

    if isinstance(obj, float | np.floating):
        v = float(obj)
        return v if math.isfinite(v) else None
    if isinstance(obj, np.ndarray):
        return _finite(obj.tolist())
    if isinstance(obj, dict):
        return {k: _finite(v) for k, v in obj.items()}
    if isinstance(obj, list | tuple):
        return [_finite(v) for v in obj]
    return obj


def json_default(obj: Any) -> Any:
    import numpy as np

    if isinstance(obj, np.ndarray):
        return _finite(obj.tolist())
    if isinstance(obj, np.generic):
        return _finite(obj.item())
    if isinstance(obj, Path):
        return str(obj)
    raise TypeError(f"not JSON serializable: {type(obj).__name__}")


def to_jsonable(obj: Any) -> Any:
    """Round-trip through the strict JSON encoder used by :func:`write_json`."""
    return json.loads(dumps(obj))
