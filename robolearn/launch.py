"""Console-script entry points: import the command's module, then run it.

Ctrl-C while the modules load (the first moments of a command) ends the command with one line
and exit status 130 instead of a traceback; everything after that is handled by
``robokit.cli.run``.
"""

from __future__ import annotations

import importlib
import sys


def launch(module: str, prog: str) -> int:
    try:
        main = importlib.import_module(module).main
    except KeyboardInterrupt:
        print(f"{prog}: interrupted", file=sys.stderr)
        return 130
    return main()


def spinbot() -> None:
    sys.exit(launch("spinbot.cli", "spinbot"))


def gridworld() -> None:
    sys.exit(launch("gridworld.cli", "gridworld"))


def thrower() -> None:
    sys.exit(launch("thrower.cli", "thrower"))


def robolearn() -> None:
    sys.exit(launch("robolearn.cli", "robolearn"))
