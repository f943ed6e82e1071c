"""The first line of the project's commands: signals held while they start (no other effect).

A command's process imports ``robokit`` before anything else of the project (``spinbot``,
``gridworld``, ``thrower`` and ``robolearn`` import it first), so this is the earliest moment a
Python-level signal handler can be set. When, and only when, this process *is* one of the
project's commands (run as the console script, or as ``python -m TOOL``), SIGINT and SIGTERM
are held here (:func:`robokit.signals.hold_startup`) until ``robokit.cli.run`` starts, which
raises a held one: a Ctrl-C or SIGTERM while the command's modules load gives 130 / 143 and one
line instead of a KeyboardInterrupt traceback, an ``ImportError: initialization failed`` or a
silent kill. Imported in any other program (a test, a notebook, a user's script), it does
nothing.
"""

import os
import signal
import sys

TOOLS = ("spinbot", "gridworld", "thrower", "robolearn")


def command_name() -> str | None:
    """The tool this process runs as its command, or None."""
    orig = list(getattr(sys, "orig_argv", []))
    if "-m" in orig[1:-1]:  # python -m TOOL: runpy imports the package before its __main__
        name = orig[orig.index("-m", 1) + 1]
        return name if name in TOOLS else None
    main = sys.modules.get("__main__")
    spec = getattr(main, "__spec__", None)
    script = sys.argv[0] if sys.argv else ""
    name = os.path.basename(script)
    if name not in TOOLS or spec is not None:
        return None
    try:  # a console script pip wrote: "from TOOL.__main__ import entry"
        with open(script, encoding="utf-8", errors="replace") as fh:
            head = fh.read(1000)
    except OSError:
        return None
    return name if f"from {name}.__main__ import entry" in head else None


#: signals that came before robokit.signals was imported (it takes them over)
EARLY: list[int] = []


def _record(signum, frame):
    EARLY.append(signum)


if command_name() is not None:
    signal.signal(signal.SIGINT, _record)  # at once: robokit.signals' own imports take time
    signal.signal(signal.SIGTERM, _record)
    from robokit import signals

    signals.hold_startup()
