"""Headless GL backend selection for MuJoCo, done before ``mujoco`` is imported.

MuJoCo (and dm_control) read ``MUJOCO_GL`` once, at import. A user's own ``MUJOCO_GL`` is
always honoured. Otherwise, on Linux without a display, EGL is chosen when libEGL is present
(it runs on Mesa's llvmpipe software renderer on a CPU-only machine), then OSMesa.
"""

from __future__ import annotations

import ctypes.util
import os
import sys

HINT = ("install the GL libraries (Debian/Ubuntu: apt-get install libegl1 libegl-mesa0 "
        "libgl1-mesa-dri libgl1, or libosmesa6 for MUJOCO_GL=osmesa) or set MUJOCO_GL to a "
        "working backend")


def _have(name: str) -> bool:
    return ctypes.util.find_library(name) is not None


def choose_backend() -> str | None:
    """The backend to use: the user's MUJOCO_GL, else egl / osmesa when headless, else None."""
    user = os.environ.get("MUJOCO_GL")
    if user:
        return user
    if sys.platform != "linux" or os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY"):
        return None  # a desktop: MuJoCo's default (GLFW) works
    if _have("EGL"):
        return "egl"
    if _have("OSMesa"):
        return "osmesa"
    return None


VALID = ("egl", "osmesa", "glfw", "glx", "enable", "enabled", "on", "true", "1",
         "disable", "disabled", "off", "false", "0")


def setup() -> str | None:
    """Set MUJOCO_GL (and PYOPENGL_PLATFORM) if unset. Harmless once mujoco is imported:
    then the backend it already chose stays. An invalid MUJOCO_GL (which would make
    ``import mujoco`` fail) is reported in one line and replaced by the automatic choice."""
    user = os.environ.get("MUJOCO_GL")
    if user is not None and user.lower().strip() not in VALID and "mujoco" not in sys.modules:
        del os.environ["MUJOCO_GL"]
        auto = choose_backend()
        print(f"warning: MUJOCO_GL={user!r} is not a MuJoCo GL backend (use egl, osmesa, glfw "
              f"or glx); using {auto or 'the default'}", file=sys.stderr)
    backend = choose_backend()
    if backend and "MUJOCO_GL" not in os.environ and "mujoco" not in sys.modules:
        os.environ["MUJOCO_GL"] = backend
        if backend in ("egl", "osmesa"):
            os.environ.setdefault("PYOPENGL_PLATFORM", backend)
    return os.environ.get("MUJOCO_GL", backend)
