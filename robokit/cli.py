"""Command-line glue shared by the three tools.

Every command exits with status 2 and one line on stderr for bad input (no traceback);
argparse already does that for malformed arguments.
"""

from __future__ import annotations

import argparse
import re
import sys
from collections.abc import Callable, Sequence
from pathlib import Path

from robokit.config import floats  # noqa: F401  (re-exported for the CLIs)
from robokit.errors import RobokitError

#: a number or a comma-separated list of numbers, possibly negative ("-1,0,2e3"): a value, not
#: an option, so ``--theta -1,0,0`` works
_NEGATIVE = re.compile(r"^-(\d+\.?\d*|\.\d+)([eE][-+]?\d+)?(,\s*-?(\d+\.?\d*|\.\d+)([eE][-+]?\d+)?)*$")


class Parser(argparse.ArgumentParser):
    """ArgumentParser for the project's commands: negative numbers and lists are values."""

    def __init__(self, *args, **kwargs):
        kwargs.setdefault("formatter_class", argparse.RawDescriptionHelpFormatter)
        super().__init__(*args, **kwargs)
        self._negative_number_matcher = _NEGATIVE
        self._has_negative_number_optionals = []


def run(main: Callable[[Sequence[str] | None], int], argv: Sequence[str] | None, prog: str) -> int:
    """The entry point's wrapper: configure headless GL, then run ``main`` and turn project
    errors into one line on stderr with exit status 2."""
    from robokit import gl

    gl.setup()
    try:
        return main(argv)
    except RobokitError as exc:
        print(f"{prog}: error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print(f"{prog}: interrupted", file=sys.stderr)
        return 130


def progress_enabled(flag: bool | None = None) -> bool:
    """Progress bars only on a terminal unless asked explicitly."""
    if flag is not None:
        return flag
    return sys.stderr.isatty()


def add_video_args(p: argparse.ArgumentParser, stride: int, stride_help: str) -> None:
    """--out, --width, --height, --stride, --no-text for the render commands."""
    p.add_argument("--out", type=Path, required=True,
                   help="video file: .mp4 (H.264) or .gif")
    p.add_argument("--width", type=int, default=640, help="pixels, a multiple of 16")
    p.add_argument("--height", type=int, default=480, help="pixels, a multiple of 16")
    p.add_argument("--stride", type=int, default=stride, help=stride_help)
    p.add_argument("--no-text", action="store_true", help="no text overlay")
