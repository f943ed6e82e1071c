"""Console-script entry points (see ``robokit.cli.launch``): Ctrl-C while the modules load
is one line and exit status 130, not a traceback."""

from __future__ import annotations

import sys

from robokit.cli import launch


def _spinbot():
    from spinbot.cli import main
    return main


def _gridworld():
    from gridworld.cli import main
    return main


def _thrower():
    from thrower.cli import main
    return main


def _robolearn():
    from robolearn.cli import main
    return main


def spinbot() -> None:
    sys.exit(launch(_spinbot, "spinbot"))


def gridworld() -> None:
    sys.exit(launch(_gridworld, "gridworld"))


def thrower() -> None:
    sys.exit(launch(_thrower, "thrower"))


def robolearn() -> None:
    sys.exit(launch(_robolearn, "robolearn"))
