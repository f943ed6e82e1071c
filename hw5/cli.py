"""Command-line glue shared by the three tools.

Every command exits with status 2 and one line on stderr for bad input (no traceback);
argparse already does that for malformed arguments.
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Callable, Sequence
from pathlib import Path

from hw5.errors import HW5Error


class Parser(argparse.ArgumentParser):
    """ArgumentParser whose help shows defaults."""

    def __init__(self, *args, **kwargs):
        kwargs.setdefault("formatter_class", argparse.ArgumentDefaultsHelpFormatter)
        super().__init__(*args, **kwargs)


def run(main: Callable[[Sequence[str] | None], int], argv: Sequence[str] | None, prog: str) -> int:
    """Run ``main`` and turn project errors into one line on stderr with exit status 2."""
    try:
        return main(argv)
    except HW5Error as exc:
        print(f"{prog}: error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print(f"{prog}: interrupted", file=sys.stderr)
        return 130


def floats(text: str, n: int | None = None, name: str = "value") -> list[float]:
    """Parse 'a,b,c' (or one value broadcast to n) into floats; argparse-friendly errors."""
    try:
        vals = [float(x) for x in text.split(",") if x.strip() != ""]
    except ValueError:
        raise argparse.ArgumentTypeError(f"{name}: expected comma-separated numbers, got {text!r}") from None
    if n is not None:
        if len(vals) == 1:
            vals = vals * n
        if len(vals) != n:
            raise argparse.ArgumentTypeError(f"{name}: expected 1 or {n} numbers, got {len(vals)}")
    return vals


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
