"""The ``gridworld`` command (``python -m gridworld`` and the console script).

A light module: Ctrl-C while the command's modules load is one line and exit status 130
(``robokit.cli.launch``), not a traceback.
"""

import sys

from robokit.cli import launch


def _load():
    from gridworld.cli import main
    return main


def entry() -> None:
    sys.exit(launch(_load, "gridworld"))


if __name__ == "__main__":
    entry()
