"""What produced a result: package versions, the machine, the command line."""

from __future__ import annotations

import importlib.metadata as im
import os
import platform
import sys

PACKAGES = ("hw5-robot-learning", "mujoco", "dm-control", "numpy", "scipy", "matplotlib", "cma",
            "ray", "pyarrow", "gymnasium")


def versions(packages=PACKAGES) -> dict[str, str | None]:
    """Installed versions of the project and its main dependencies (None: not installed)."""
    from robokit import __version__

    out: dict[str, str | None] = {"python": platform.python_version()}
    for pkg in packages:
        if pkg == "hw5-robot-learning":  # the source's version, not a stale install's metadata
            out[pkg] = __version__
            continue
        try:
            out[pkg] = im.version(pkg)
        except im.PackageNotFoundError:
            out[pkg] = None
    return out


def machine() -> dict:
    """The machine a result was computed on."""
    return {"platform": platform.platform(), "processor": platform.machine(),
            "cpus": os.cpu_count(), "mujoco_gl": os.environ.get("MUJOCO_GL")}


def command() -> list[str]:
    """The command line of this process (program name and arguments); ``python -m thrower``
    is recorded as ``thrower``."""
    if not sys.argv or not sys.argv[0]:
        return ["python"]
    prog = os.path.basename(sys.argv[0])
    if prog == "__main__.py":
        prog = os.path.basename(os.path.dirname(os.path.abspath(sys.argv[0])))
    return [prog, *sys.argv[1:]]
