"""``python -m thrower``: the same as the ``thrower`` command."""

import sys

from robokit.cli import launch


def _load():
    from thrower.cli import main
    return main


sys.exit(launch(_load, "thrower"))
