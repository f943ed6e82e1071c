"""Command-line glue shared by the three tools: the parser class and the entry-point wrapper.

Exit statuses (the README lists them):

* 0 — success.
* 2 — something the user can fix: a bad argument or value, an unreadable input, an output
  location that cannot be written, a full disk, work too big for the machine. One line on
  stderr, ``PROG: error: ...``, no traceback.
* 3 — done, but not converged (an iterative solver hit its cap; ``gridworld solve``): results
  written, one warning line (:class:`robokit.errors.NotConverged`).
* 4 — Ray failed (:class:`robokit.errors.ClusterError`): a task failed after every retry.
* 5 — a numerical failure (:class:`robokit.errors.NumericalError`), e.g. a singular matrix.
* 1 — an internal error (a bug): one line naming the exception; set ``ROBOKIT_DEBUG=1`` to see
  the traceback.
* 130 — interrupted (Ctrl-C); 143 — terminated (SIGTERM), at any moment (see
  :mod:`robokit.signals`). Partial outputs are removed.
* 141 — the reader of the output went away (a closed pipe, e.g. ``| head -1``): quietly.
"""

from __future__ import annotations

import argparse
import contextlib
import os
import re
import signal
import sys
import threading
import warnings
from collections.abc import Callable, Sequence
from pathlib import Path

from robokit import signals
from robokit.config import floats  # noqa: F401  (re-exported for the CLIs)
from robokit.errors import RobokitError
from robokit.mujoco_warnings import quiet_mujoco
from robokit.signals import Terminated  # noqa: F401  (re-exported)

#: a number or a comma-separated list of numbers, possibly negative ("-1,0,2e3"): a value, not
#: an option, so ``--theta -1,0,0`` works
_NUM = r"(\d+\.?\d*|\.\d+)([eE][-+]?\d+)?"
_NEGATIVE = re.compile(rf"^-{_NUM}(,\s*-?{_NUM})*$")

EXIT_OK, EXIT_INTERNAL, EXIT_USER, EXIT_PIPE = 0, 1, 2, 141
EXIT_INTERRUPTED, EXIT_TERMINATED = 130, 143


class Parser(argparse.ArgumentParser):
    """ArgumentParser for the project's commands: negative numbers and lists are values, and a
    malformed argument is one line (``PROG: error: ...; see --help``), exit status 2."""

    def __init__(self, *args, **kwargs):
        kwargs.setdefault("formatter_class", argparse.RawDescriptionHelpFormatter)
        super().__init__(*args, **kwargs)
        self._negative_number_matcher = _NEGATIVE
        self._has_negative_number_optionals = []

    def _print_message(self, message, file=None):
        # argparse ignores write errors (--help > /dev/full would exit 0): let run() report them
        if message:
            (file or sys.stderr).write(message)

    def _get_value(self, action, arg_string):
        if action.type is Path and not arg_string.strip():
            name = "/".join(action.option_strings) or action.metavar or action.dest
            raise argparse.ArgumentError(action, f"an empty path is not a path ({name})")
        return super()._get_value(action, arg_string)

    def error(self, message: str):
        message = _one_line(message)
        self.exit(EXIT_USER, f"{self.prog}: error: {message} (see {self.prog} --help)\n")


def _one_line(text: str, limit: int = 400) -> str:
    """One printable line: whitespace folded, control characters and raw bytes replaced."""
    line = " ".join(str(text).split())
    line = "".join(c if c.isprintable() else "?" for c in line)
    return line if len(line) <= limit else line[: limit - 3] + "..."


def run(main: Callable[[Sequence[str] | None], int], argv: Sequence[str] | None, prog: str,
        *, uses_mujoco: bool = True) -> int:
    """The entry point's wrapper: configure the process (headless GL, warnings, signals), run
    ``main`` and turn every failure into an exit status and at most one line on stderr.

    Each :class:`~robokit.errors.RobokitError` kind exits with its own status
    (``exc.exit_status``) and one line ``PROG: KIND: message``; see the module docstring."""
    previous = _handlers()
    env_warnings = os.environ.get("PYTHONWARNINGS")
    try:
        signals.install()  # raises a signal that came while the command's modules loaded
        from robokit import gl

        gl.setup()
        os.environ["PYTHONWARNINGS"] = "ignore"  # worker processes (Ray) too
        with warnings.catch_warnings(), signals.imports_held():
            warnings.simplefilter("ignore")  # third-party warning text never reaches the terminal
            if uses_mujoco:
                quiet_mujoco()
            try:
                status = main(argv)
            except SystemExit as exc:  # argparse: --help (0) or an error already printed (2)
                status = exc.code if isinstance(exc.code, int) else (0 if exc.code is None else 2)
            sys.stdout.flush()  # a full disk or a closed pipe on stdout is reported here
            signals.check()
            return status
    except BaseException as exc:  # noqa: BLE001 - every failure is one line and a status
        with signals.held(raise_at_end=False):  # a second signal cannot interrupt the report
            status = _report(exc, prog)
        signals.discard()
        return status
    finally:
        if env_warnings is None:
            os.environ.pop("PYTHONWARNINGS", None)
        else:
            os.environ["PYTHONWARNINGS"] = env_warnings
        _restore(previous)
        _flush_quietly()


def _report(exc: BaseException, prog: str) -> int:
    """The exit status for ``exc``, after its one line on stderr (re-raises with
    ROBOKIT_DEBUG=1 set, and what is not an error: SystemExit)."""
    from robokit.atomic import describe_os_error

    exc = _signal_cause(exc)
    if isinstance(exc, RobokitError):
        _say(f"{prog}: {exc.kind}: {_one_line(exc)}")
        return exc.exit_status
    if isinstance(exc, BrokenPipeError):
        _close_quietly()
        return EXIT_PIPE
    if isinstance(exc, MemoryError):
        _say(f"{prog}: error: out of memory; ask for less work (fewer samples, a smaller map)")
        return EXIT_USER
    if isinstance(exc, OSError):
        _say(f"{prog}: error: {describe_os_error(exc)}")
        return EXIT_USER
    if isinstance(exc, KeyboardInterrupt):
        _say(f"{prog}: interrupted")
        return EXIT_INTERRUPTED
    if isinstance(exc, Terminated):
        _say(f"{prog}: terminated")
        return EXIT_TERMINATED
    if isinstance(exc, Exception) and not os.environ.get("ROBOKIT_DEBUG"):
        _say(f"{prog}: internal error: {type(exc).__name__}: {_one_line(exc)} (set "
             "ROBOKIT_DEBUG=1 for the traceback; please report it)")
        return EXIT_INTERNAL
    raise exc


def _signal_cause(exc: BaseException) -> BaseException:
    """The signal's exception when ``exc`` wraps one: a handler that raised inside a C callback
    (Ray's ``check_signals`` during ``ray.wait``) surfaces as a SystemError whose cause is the
    KeyboardInterrupt or Terminated; that is the signal, not an internal error."""
    seen, e = set(), exc
    while e is not None and id(e) not in seen:
        if isinstance(e, KeyboardInterrupt | Terminated):
            return e
        seen.add(id(e))
        e = e.__cause__ or e.__context__
    return exc


def _handlers():
    """The SIGINT and SIGTERM handlers now (None outside the main thread)."""
    if threading.current_thread() is not threading.main_thread():
        return None
    return signal.getsignal(signal.SIGINT), signal.getsignal(signal.SIGTERM)


def _restore(handlers) -> None:
    if handlers is None:
        return
    for signum, handler in zip((signal.SIGINT, signal.SIGTERM), handlers, strict=True):
        with contextlib.suppress(ValueError, TypeError):
            signal.signal(signum, handler if handler is not None else signal.SIG_DFL)


def launch(load: Callable[[], Callable[[], int]], prog: str) -> int:
    """Run a command whose module is imported by ``load()`` (which returns its ``main``).

    SIGINT and SIGTERM are held from the first line of the entry point (the modules load
    whole: an interrupted import would be ``ImportError: initialization failed``), and raised
    by :func:`run` as soon as it starts; a signal that comes after the command finished, while
    the interpreter exits, still gives 130 / 143 and one line. So a command answers a signal
    at any moment with exactly one line and 130 / 143."""
    signals.hold_startup()
    try:
        main = load()
        status = main()
    except KeyboardInterrupt:  # after run() returned, before the hold below
        _say(f"{prog}: interrupted")
        return EXIT_INTERRUPTED
    except Terminated:
        _say(f"{prog}: terminated")
        return EXIT_TERMINATED
    return _exit_status(status, prog)


def _exit_status(status: int, prog: str) -> int:
    """``status``, or 130 / 143 (one line) if a signal came while the command ended.

    After that the exit status is decided and SIGINT / SIGTERM are ignored until the process
    is gone: the interpreter's finalisation (a few tenths of a second with MuJoCo's and
    BLAS's threads) resets Python's handlers to the default, and a signal then would kill the
    process silently (status -15, no line). Blocking them is not enough: the mask is per
    thread, and the other threads would take the signal."""
    signals.hold_startup()
    both = {signal.SIGINT, signal.SIGTERM}
    with contextlib.suppress(AttributeError, ValueError, OSError):  # no pthread_sigmask
        signal.pthread_sigmask(signal.SIG_BLOCK, both)
        late = signal.sigpending() & both
        if late and signals.pending() is None:
            signals._pending.append(signal.SIGTERM if signal.SIGTERM in late else signal.SIGINT)
    if threading.current_thread() is threading.main_thread():
        for signum in both:  # SIG_IGN survives finalisation (Python resets only its own handlers)
            with contextlib.suppress(ValueError, OSError):
                signal.signal(signum, signal.SIG_IGN)
    signum = signals.discard()
    if signum is None:
        return status
    if signum == signal.SIGTERM:
        _say(f"{prog}: terminated")
        return EXIT_TERMINATED
    _say(f"{prog}: interrupted")
    return EXIT_INTERRUPTED


def _say(line: str) -> None:
    with contextlib.suppress(OSError, ValueError):
        print(line, file=sys.stderr, flush=True)


def _flush_quietly() -> None:
    try:
        sys.stdout.flush()
    except BrokenPipeError:
        _close_quietly()
    except (OSError, ValueError):
        pass


def _close_quietly() -> None:
    """After a closed pipe: point stdout at /dev/null so the interpreter's final flush is quiet."""
    with contextlib.suppress(OSError, ValueError):
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())


def progress_enabled(flag: bool | None = None) -> bool:
    """Progress bars only on a terminal unless asked explicitly."""
    if flag is not None:
        return flag
    return sys.stderr.isatty()


def add_video_args(p: argparse.ArgumentParser, stride: int, stride_help: str) -> None:
    """--out, --width, --height, --stride, --no-text for the render commands."""
    p.add_argument("--out", type=Path, required=True,
                   help="video file: .mp4 (H.264) or .gif")
    from robokit.config import bounded

    def pixels(flag: str):
        return bounded(int, flag, integer=True, low=16, high=16384)

    p.add_argument("--width", type=pixels("--width"), default=640,
                   help="pixels, a multiple of 16 (default: 640)")
    p.add_argument("--height", type=pixels("--height"), default=480,
                   help="pixels, a multiple of 16 (default: 480)")
    p.add_argument("--stride", type=bounded(int, "--stride", integer=True, low=1), default=stride,
                   help=f"{stride_help} (default: {stride})")
    p.add_argument("--no-text", action="store_true", help="no text overlay")
