"""Headless GL backend selection for MuJoCo and dm_control, made when rendering starts.

MuJoCo's ``mujoco.Renderer`` and dm_control's ``Physics.render`` each pick an OpenGL context
class when they are imported, from ``MUJOCO_GL``; unset, both pick GLFW, which fails without a
display. Importing the project changes nothing: :func:`activate` is called when rendering
starts (the domains' ``Physics`` call it before their first rendering context, the video
writer before its ``mujoco.Renderer``) and, if the user set no ``MUJOCO_GL`` and there is no
display, switches both libraries to EGL (which runs on Mesa's llvmpipe software renderer on a
CPU-only machine), else OSMesa. A user's own ``MUJOCO_GL`` is always honoured.

:func:`setup` is for process entry points (the CLIs, the tests), before anything imports
MuJoCo: it makes an invalid ``MUJOCO_GL``, which would make ``import mujoco`` fail, harmless
(removed, and the reason kept in :data:`NOTE` for an error message that needs it; nothing is
printed) and makes the same choice as :func:`activate` up front.
:func:`quiet_import_dm_control` imports dm_control without the GLFW warning its automatic
backend choice prints on a machine without a display.
"""

from __future__ import annotations

import ctypes.util
import os
import sys
import warnings

HINT = ("install the GL libraries (Debian/Ubuntu: apt-get install libegl1 libegl-mesa0 "
        "libgl1-mesa-dri libgl1, or libosmesa6 for MUJOCO_GL=osmesa) or set MUJOCO_GL to a "
        "working backend")

VALID = ("egl", "osmesa", "glfw", "glx", "enable", "enabled", "on", "true", "1",
         "disable", "disabled", "off", "false", "0")

#: why the user's MUJOCO_GL was set aside by :func:`setup` (None when it was not)
NOTE: str | None = None

#: the backend :func:`activate` chose (None until it ran, or when nothing had to change)
ACTIVE: str | None = None


def _have(name: str) -> bool:
    return ctypes.util.find_library(name) is not None


def headless() -> bool:
    """Linux without an X11 / Wayland display."""
    return sys.platform == "linux" and not (os.environ.get("DISPLAY")
                                            or os.environ.get("WAYLAND_DISPLAY"))


def choose_backend() -> str | None:
    """The backend to use: the user's MUJOCO_GL, else egl / osmesa when headless, else None."""
    user = os.environ.get("MUJOCO_GL")
    if user:
        return user
    if not headless():
        return None  # a desktop: MuJoCo's default (GLFW) works
    if _have("EGL"):
        return "egl"
    if _have("OSMesa"):
        return "osmesa"
    return None


def setup() -> str | None:
    """For entry points, before MuJoCo is imported: set aside an invalid MUJOCO_GL (silently;
    :data:`NOTE` says why) so that ``import mujoco`` works, then make :func:`activate`'s
    choice up front (MUJOCO_GL and PYOPENGL_PLATFORM set if unset). Returns the backend."""
    global NOTE
    user = os.environ.get("MUJOCO_GL")
    if user is not None and user.lower().strip() not in VALID and "mujoco" not in sys.modules:
        del os.environ["MUJOCO_GL"]
        NOTE = (f"MUJOCO_GL={user!r} is not a MuJoCo GL backend (use egl, osmesa, glfw or glx); "
                "it was ignored")
    if "mujoco" not in sys.modules:
        return _choose_now()
    return choose_backend()


def quiet_import_dm_control() -> None:
    """Import dm_control's renderer module with warnings silenced: without MUJOCO_GL it tries
    GLFW first, whose failed ``glfw.init()`` warns on stderr without a display (the choice
    is replaced by :func:`activate` when rendering starts)."""
    if "dm_control._render" in sys.modules:
        return
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        import dm_control._render  # noqa: F401


def activate() -> str | None:
    """Make rendering work headless, now: called when rendering starts. Returns the backend.

    With the user's MUJOCO_GL, or on a desktop, nothing changes. Otherwise (Linux, no display,
    MUJOCO_GL unset) EGL, else OSMesa, is made the backend of MuJoCo's ``mujoco.Renderer`` and
    of dm_control's ``Physics.render``, whether or not they are imported yet; MUJOCO_GL (and
    PYOPENGL_PLATFORM) are set for what is imported later and for child processes. An
    invalid MUJOCO_GL that :func:`setup` set aside is reported here, in one line, once."""
    global NOTE
    if NOTE:  # the user's invalid MUJOCO_GL matters now, when rendering starts: said once
        print(f"warning: {NOTE}", file=sys.stderr)
        NOTE = None
    return _choose_now()


def _choose_now() -> str | None:
    """:func:`activate`'s choice, without its note."""
    global ACTIVE
    if os.environ.get("MUJOCO_GL") or not headless():
        return os.environ.get("MUJOCO_GL") or None
    backend = choose_backend()
    if backend is None:
        return None
    os.environ["MUJOCO_GL"] = backend
    os.environ.setdefault("PYOPENGL_PLATFORM", backend)
    ACTIVE = backend
    if "mujoco" in sys.modules:
        _switch_mujoco(backend)
    if "dm_control._render" in sys.modules:
        _switch_dm_control(backend)
    return backend


def _switch_mujoco(backend: str) -> None:
    """mujoco.Renderer's context class, chosen at ``import mujoco``, replaced by ``backend``'s."""
    import importlib

    module = importlib.import_module(f"mujoco.{backend}")
    context = module.GLContext
    for name in ("mujoco.rendering.classic.gl_context", "mujoco.gl_context", "mujoco"):
        mod = sys.modules.get(name)
        if mod is not None and hasattr(mod, "GLContext"):
            mod.GLContext = context


def _switch_dm_control(backend: str) -> None:
    """dm_control's ``_render.Renderer``, chosen at its import, replaced by ``backend``'s."""
    from dm_control import _render

    if _render.BACKEND == backend:
        return
    importer = {"egl": _render._import_egl, "osmesa": _render._import_osmesa}[backend]
    _render.Renderer = importer()
    _render.BACKEND = backend
    _render.USING_GPU = backend == "egl"
