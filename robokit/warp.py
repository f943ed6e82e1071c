"""MuJoCo Warp for the optional ``--backend warp`` paths, loaded quietly and in one line.

Shared by :mod:`spinbot.warp_backend` and :mod:`thrower.warp_backend`; nothing imports this
module (nor ``warp``) unless a Warp backend is asked for.

- :func:`load`: ``(warp, mujoco_warp)``, initialized with Warp's banner, its C-level "CUDA
  driver not available" warning and its "Module ... load on device" lines off the terminal; a
  missing ``[gpu]`` extra is one :class:`robokit.errors.InputError` line.
- :func:`silenced`: standard output and error closed at the file descriptors for a block
  (Warp's native code prints from C, past ``sys.stdout``).
"""

from __future__ import annotations

import contextlib
import io
import os
import sys

from robokit.errors import InputError

EXTRA = "pip install 'hw5-robot-learning[gpu]' (mujoco-warp 4.0.0)"


@contextlib.contextmanager
def silenced():
    """stdout and stderr off at the file-descriptor level, and at Python's, for the block."""
    sys.stdout.flush()
    sys.stderr.flush()
    saved = [os.dup(1), os.dup(2)]
    null = os.open(os.devnull, os.O_WRONLY)
    try:
        os.dup2(null, 1)
        os.dup2(null, 2)
        with contextlib.redirect_stdout(io.StringIO()), contextlib.redirect_stderr(io.StringIO()):
            yield
    finally:
        sys.stdout.flush()
        sys.stderr.flush()
        os.dup2(saved[0], 1)
        os.dup2(saved[1], 2)
        for fd in (*saved, null):
            os.close(fd)


def load():
    """``(warp, mujoco_warp)``, initialized quietly; InputError in one line without the extra."""
    try:
        with silenced():
            import warp as wp

            wp.config.quiet = True  # the banner (older Warp)
            wp.config.log_level = wp.LOG_ERROR  # no "Module ... load on device ..." lines
            wp.init()
            import mujoco_warp
    except ImportError as exc:
        raise InputError(f"--backend warp needs MuJoCo Warp, which is not installed "
                         f"({exc.name}): {EXTRA}") from None
    return wp, mujoco_warp
