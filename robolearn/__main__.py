"""``python -m robolearn``: the same as the ``robolearn`` command."""

import sys

from robokit.cli import launch


def _load():
    from robolearn.cli import main
    return main


sys.exit(launch(_load, "robolearn"))
