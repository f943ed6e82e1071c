"""MuJoCo's own warnings ("simulation is unstable", ...), kept off the terminal and out of the
user's folder: the default handler prints them and appends to a MUJOCO_LOG.TXT in the current
folder. The project's code detects instability from MuJoCo's warning counters instead.
``ROBOKIT_DEBUG=1`` prints them to stderr.
"""

from __future__ import annotations

import contextlib
import os
import sys


def _mujoco_warning(message) -> None:
    """MuJoCo's warnings (unstable simulation, ...) go nowhere: the code detects instability
    from the warning counters, and the default handler would print and append to a
    MUJOCO_LOG.TXT in the current folder."""
    if os.environ.get("ROBOKIT_DEBUG"):
        print(f"mujoco: {message}", file=sys.stderr)


def quiet_mujoco() -> None:
    """Route MuJoCo's warnings away from the terminal and the current folder."""
    import mujoco

    mujoco.set_mju_user_warning(_mujoco_warning)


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
    mujoco.set_mju_user_warning(_mujoco_warning)
    try:
        yield
    finally:
        mujoco.set_mju_user_warning(None)
