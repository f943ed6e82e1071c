"""Memory and disk estimates, checked against the machine before the work starts (every
command that can be asked for more memory or disk than the machine holds uses them)."""

from __future__ import annotations

import os

from robokit.errors import InputError

#: the part of the available memory one command may plan to use
FRACTION = 0.8


def available_bytes() -> int:
    """Memory available to new allocations now (psutil: Linux's MemAvailable, and the
    equivalent elsewhere)."""
    import psutil

    return int(psutil.virtual_memory().available)


def fmt_bytes(n: float) -> str:
    for unit in ("B", "KiB", "MiB", "GiB", "TiB", "PiB"):
        if abs(n) < 1024 or unit == "PiB":
            return f"{n:.0f} {unit}" if unit == "B" else f"{n:.3g} {unit}"
        n /= 1024
    raise AssertionError  # pragma: no cover


def check(needed: float, what: str, hint: str = "") -> None:
    """Refuse (InputError) work whose estimated memory does not fit what this machine has."""
    have = available_bytes()
    if needed > FRACTION * have:
        raise InputError(f"{what} needs about {fmt_bytes(needed)} of memory; this machine has "
                         f"{fmt_bytes(have)} available" + (f" ({hint})" if hint else ""))


def free_disk_bytes(path: str | os.PathLike) -> int | None:
    """Bytes free to this user on the file system that holds ``path`` (or would hold it: the
    nearest folder above it that exists); None where it cannot be read."""
    import shutil
    from pathlib import Path

    p = Path(os.path.abspath(path))
    while not p.exists() and p != p.parent:
        p = p.parent
    try:
        return shutil.disk_usage(p).free
    except OSError:
        return None


def check_disk(needed: float, path: str | os.PathLike, what: str, hint: str = "") -> None:
    """Refuse (InputError) work whose estimated output does not fit the free space where it
    goes. Unknown free space (an unreadable file system) is not refused."""
    free = free_disk_bytes(path)
    if free is not None and needed > free:
        raise InputError(f"{what} needs about {fmt_bytes(needed)} on disk; {path} has "
                         f"{fmt_bytes(free)} free" + (f" ({hint})" if hint else ""))


def peak_rss_bytes() -> int | None:
    """The process's peak resident memory so far (None where unknown)."""
    try:
        import resource
        import sys

        rss = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
        return rss if sys.platform == "darwin" else rss * 1024
    except (ImportError, OSError):  # pragma: no cover
        return None
