"""The ``robolearn`` command (``python -m robolearn`` and the console script).

Ctrl-C while the command's modules load is one line and exit status 130
(``robokit.cli.launch``), not a traceback.
"""

import sys

from robokit.cli import launch


def _load():
    from robolearn.cli import main
    return main


def entry() -> None:
    sys.exit(launch(_load, "robolearn"))


if __name__ == "__main__":
    entry()
