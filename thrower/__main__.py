"""The ``thrower`` command (``python -m thrower`` and the console script).

A light module: Ctrl-C while the command's modules load is one line and exit status 130
(``robokit.cli.launch``), not a traceback.
"""

import sys

from robokit.cli import launch


def _load():
    from thrower.cli import main
    return main


def entry() -> None:
    sys.exit(launch(_load, "thrower"))


if __name__ == "__main__":
    entry()
