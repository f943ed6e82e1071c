"""Play a recorded trajectory in MuJoCo's interactive viewer (``mujoco.viewer``).

:func:`play` opens the passive viewer on a model and shows ``qpos`` frames at real time,
looping. The timing is a pure function (:func:`frame_at`, :func:`next_change`) and the loop
(:func:`playback_loop`) takes its viewer handle, clock and sleep as arguments, so both are
tested without a window. Without a display, :func:`play` raises
:class:`robokit.errors.InputError` with one line that points to the ``render`` command.

robokit is the foundation: this module imports no domain package, and ``mujoco`` only when
:func:`play` is called.
"""

from __future__ import annotations

import math
import os
import sys
import time
from collections.abc import Callable
from typing import Any

import numpy as np

from robokit.errors import InputError

#: tolerance (in frames) for wall times that fall on a frame boundary up to rounding
_EPS = 1e-9


def frame_at(t: float, n_frames: int, dt: float, loop: bool = True) -> int:
    """The frame to show at wall time ``t`` [s] after the start of playback.

    Frame ``i`` is shown during [i dt, (i + 1) dt). Looping, the clip repeats with period
    ``n_frames * dt``; not looping, the last frame stays after the end.
    """
    if n_frames < 1:
        raise InputError(f"nothing to play: {n_frames} frames; give at least one")
    if not dt > 0:
        raise InputError(f"frame interval dt must be > 0 s, got {dt}")
    i = math.floor(max(t, 0.0) / dt + _EPS)
    return i % n_frames if loop else min(i, n_frames - 1)


def next_change(t: float, n_frames: int, dt: float, loop: bool = True) -> float | None:
    """The wall time [s] of the next frame change after ``t``; None if the frame never changes
    again (one frame, or past the end of a clip that does not loop)."""
    if n_frames < 2:
        return None
    i = math.floor(max(t, 0.0) / dt + _EPS)
    if not loop and i >= n_frames - 1:
        return None
    return (i + 1) * dt


def has_display() -> bool:
    """Whether an interactive window can be opened: a desktop session (macOS, Windows) or an
    X11 / Wayland display on other systems."""
    if sys.platform in ("darwin", "win32"):
        return True
    return bool(os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY"))


def no_display_message(prog: str | None, reason: str | None = None) -> str:
    """The one-line error for a machine without a display."""
    cmd = f"`{prog} render`" if prog else "the `render` command"
    why = f" ({reason})" if reason else ""
    return (f"no display: the interactive viewer needs one{why}; use {cmd} to write a video "
            "instead")


def check_frames(model: Any, qpos: Any, dt: float) -> np.ndarray:
    """``qpos`` as a float64 (n_frames, nq) array matching ``model``; InputError otherwise."""
    q = np.asarray(qpos, dtype=np.float64)
    if q.ndim == 1:
        q = q[None]
    if q.ndim != 2 or q.shape[0] < 1 or q.shape[1] != model.nq:
        raise InputError(f"qpos must have shape (n_frames, {model.nq}) for this model, got "
                         f"{np.shape(qpos)}")
    if not np.all(np.isfinite(q)):
        raise InputError("qpos holds NaN or infinite values; the trajectory cannot be shown")
    if not (np.isfinite(dt) and dt > 0):
        raise InputError(f"frame interval dt must be a positive number of seconds, got {dt}")
    return q


def playback_loop(handle: Any, show: Callable[[int], None], n_frames: int, dt: float, *,
                  loop: bool = True, clock: Callable[[], float] = time.perf_counter,
                  sleep: Callable[[float], None] = time.sleep,
                  idle: float = 0.05) -> int:
    """Show frames on ``handle`` (a passive viewer: ``is_running()``, ``sync()``, ``lock()``)
    at real time until the window closes; returns the number of frames shown.

    ``show(i)`` writes frame ``i`` into the viewer's data. The frame is picked from the wall
    clock (:func:`frame_at`), so a slow frame is skipped, never replayed late. After the end of
    a clip that does not loop, the last frame stays and the window keeps responding (the
    loop syncs every ``idle`` seconds) until it is closed.
    """
    t0 = clock()
    current, shown = -1, 0
    while handle.is_running():
        t = clock() - t0
        i = frame_at(t, n_frames, dt, loop)
        if i != current:
            with handle.lock():
                show(i)
            current, shown = i, shown + 1
        handle.sync()
        nxt = next_change(t, n_frames, dt, loop)
        wait = idle if nxt is None else min(idle, nxt - (clock() - t0))
        if wait > 0:
            sleep(wait)
    return shown


def _open(model: Any, data: Any, prog: str | None) -> Any:
    """The passive viewer's handle; InputError if no window can be opened.

    GLFW is initialised here first: on Linux ``launch_passive`` opens the window in a thread
    and would wait forever for a handle if GLFW failed there."""
    import warnings

    try:
        import glfw
        import mujoco.viewer

        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            ok = glfw.init()
        if not ok:
            raise RuntimeError("GLFW could not be initialised")
        return mujoco.viewer.launch_passive(model, data, show_left_ui=False,
                                            show_right_ui=False)
    except Exception as exc:  # no usable display, mjpython needed on macOS, ...
        text = str(exc).strip()
        reason = text.splitlines()[0] if text else type(exc).__name__
        raise InputError(no_display_message(prog, reason)) from None


def play(model: Any, qpos: Any, dt: float, *, loop: bool = True, title: str | None = None,
         prog: str | None = None) -> int:
    """Open MuJoCo's interactive viewer on ``model`` and play ``qpos`` (n_frames, nq), one
    frame every ``dt`` seconds of wall time, looping unless ``loop=False``; returns when the
    window is closed (the number of frames shown).

    ``title`` is printed when the viewer opens (the passive viewer has no window title of its
    own). Without a display, or if the viewer cannot open, raises InputError saying to use
    ``<prog> render`` instead.
    """
    q = check_frames(model, qpos, dt)
    if not has_display():
        raise InputError(no_display_message(prog))
    import mujoco

    data = mujoco.MjData(model)

    def show(i: int) -> None:
        data.qpos[:] = q[i]
        mujoco.mj_forward(model, data)

    show(0)
    handle = _open(model, data, prog)
    if title:
        print(f"{title}: {len(q)} frames at {1 / dt:g} frames/s"
              f"{', looping' if loop else ''}; close the window to stop", file=sys.stderr)
    try:
        return playback_loop(handle, show, len(q), dt, loop=loop)
    finally:
        handle.close()
