"""``python -m gridworld``: the same as the ``gridworld`` command."""

import sys

from robokit.cli import launch


def _load():
    from gridworld.cli import main
    return main


sys.exit(launch(_load, "gridworld"))
