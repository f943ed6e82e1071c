"""MuJoCo's own warnings ("simulation is unstable", ...), kept off the terminal and out of the
user's folder: the default handler prints them and appends to a MUJOCO_LOG.TXT in the current
folder. The project's code detects instability from MuJoCo's warning counters instead.
``ROBOKIT_DEBUG=1`` prints them to stderr.

The handler installed here is native (libc's ``strlen``: it takes the text and does nothing),
so no Python runs inside MuJoCo's C code when a simulation warns. A Python handler there would
receive a SIGINT or SIGTERM's KeyboardInterrupt (or the CLI's SystemExit), which cannot cross
MuJoCo's C++ frames: the process aborted with ``libc++abi: terminating`` (status 134). With a
native handler the signal waits until the C call returns. Where no C library can be borrowed,
or with ``ROBOKIT_DEBUG`` set, the Python handler below is used.
"""

from __future__ import annotations

import contextlib
import os
import sys
import threading


def _mujoco_warning(message) -> None:
    """The Python handler: prints MuJoCo's warning with ``ROBOKIT_DEBUG`` set, else nothing."""
    if os.environ.get("ROBOKIT_DEBUG"):
        print(f"mujoco: {message}", file=sys.stderr)


def _native_noop():
    """A C function that accepts MuJoCo's warning text and does nothing with it, or None."""
    try:
        import ctypes

        return ctypes.CDLL(None).strlen
    except (OSError, AttributeError):
        return None


_NOOP = _native_noop()


def handler():
    """The warning handler to install: native unless ``ROBOKIT_DEBUG`` asks for the text."""
    if _NOOP is None or os.environ.get("ROBOKIT_DEBUG"):
        return _mujoco_warning
    return _NOOP


def quiet_mujoco() -> None:
    """Route MuJoCo's warnings away from the terminal and the current folder."""
    import mujoco

    mujoco.set_mju_user_warning(handler())


@contextlib.contextmanager
def mujoco_warnings_counted():
    """For library code whose simulations may go unstable (and which detects that from MuJoCo's
    warning counters): inside the block, MuJoCo's warnings print nothing and write no
    MUJOCO_LOG.TXT into the current folder. A handler already installed (by the CLI, or by
    the user) is kept."""
    import mujoco

    if mujoco.get_mju_user_warning() is not None:
        yield
        return
    mujoco.set_mju_user_warning(handler())
    try:
        yield
    finally:
        mujoco.set_mju_user_warning(None)


_off_lock = threading.Lock()
_off_depth = 0
_off_saved = None


@contextlib.contextmanager
def native_warnings_off():
    """Inside the block MuJoCo's warnings go to the native no-op, whatever handler was
    installed (a user's Python handler included, restored afterwards): for batched rollouts
    during which a signal may arrive (see the module docstring). Threads may overlap their
    blocks (the thrower's rewards() runs one per core): the first to enter saves the handler,
    the last to leave restores it."""
    global _off_depth, _off_saved
    import mujoco

    with _off_lock:
        if _off_depth == 0:
            _off_saved = mujoco.get_mju_user_warning()
            mujoco.set_mju_user_warning(handler())
        _off_depth += 1
    try:
        yield
    finally:
        with _off_lock:
            _off_depth -= 1
            if _off_depth == 0:
                mujoco.set_mju_user_warning(_off_saved)
                _off_saved = None
