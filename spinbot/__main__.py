"""``python -m spinbot``: the same as the ``spinbot`` command."""

import sys

from robokit.cli import launch


def _load():
    from spinbot.cli import main
    return main


sys.exit(launch(_load, "spinbot"))
