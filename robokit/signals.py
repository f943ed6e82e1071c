"""Ctrl-C and SIGTERM, the same way in every command: raised where Python can unwind, held
where it cannot.

Python raises ``KeyboardInterrupt`` (SIGINT) or :class:`Terminated` (SIGTERM, through
:func:`install`) in the main thread between two bytecodes. Two places must not see that
exception: module imports (an extension module whose initialisation is interrupted fails with
``ImportError: initialization failed``) and long C/C++ calls that call back into Python
(``mujoco.batch`` rollouts: an exception thrown through their threads ends the process with
``libc++abi: terminating``, status 134). There, the signal is *held*: the handler records it
and the code checks at a safe point.

    from robokit import signals

    with signals.held():              # e.g. around batched rollouts
        for batch in batches:
            signals.check()           # raises KeyboardInterrupt / Terminated if one came
            rollout(batch)            # a long C call: a signal only sets a flag
    # leaving the block raises a signal that came during its last step

Outside :func:`held` blocks the handlers raise at once, as usual. :func:`hold_startup` holds
signals from the first line of an entry point until :func:`install` (``robokit.cli.launch``
calls both), so the imports of a command are never interrupted half-way; a signal that came
meanwhile is raised by :func:`install`. Outside the main thread (tests calling ``main()``
from a worker thread) every function here does nothing.

Importing this module changes nothing; the handlers are installed by entry points only.
"""

from __future__ import annotations

import contextlib
import signal
import sys
import threading
from collections.abc import Iterator


class Terminated(BaseException):
    """Raised in the main thread on SIGTERM, so cleanup runs as for Ctrl-C."""


_pending: list[int] = []  # signals that came while held, oldest first
_depth = 0  # nesting of held() blocks (and the start-up hold)


def _main_thread() -> bool:
    return threading.current_thread() is threading.main_thread()


def _raise(signum: int):
    if signum == signal.SIGTERM:
        raise Terminated()
    raise KeyboardInterrupt()


def _handler(signum, frame):
    if _depth > 0:
        _pending.append(signum)
        return
    _raise(signum)


def install() -> None:
    """Make SIGINT raise KeyboardInterrupt and SIGTERM raise :class:`Terminated` (the main
    thread only); ends a start-up hold and raises a signal that came during it."""
    global _depth
    if not _main_thread():
        return
    signal.signal(signal.SIGINT, _handler)
    signal.signal(signal.SIGTERM, _handler)
    if _startup[0]:
        _startup[0] = False
        _depth -= 1
    if _depth == 0:
        check()


_startup = [False]


def hold_startup() -> None:
    """Hold SIGINT and SIGTERM until :func:`install` (the first call of an entry point)."""
    global _depth
    if not _main_thread() or _startup[0]:
        return
    _startup[0] = True
    _depth += 1
    signal.signal(signal.SIGINT, _handler)
    signal.signal(signal.SIGTERM, _handler)
    early = sys.modules.get("robokit._entry")
    if early is not None and early.EARLY:  # signals from before this module was imported
        _pending.extend(early.EARLY)
        early.EARLY.clear()


def pending() -> int | None:
    """The first signal held and not yet raised (``signal.SIGINT`` / ``SIGTERM``), or None."""
    return _pending[0] if _pending else None


def check() -> None:
    """Raise the signal that came while held (KeyboardInterrupt or Terminated), if any."""
    if _pending and _main_thread():
        signum = _pending[0]
        _pending.clear()
        _raise(signum)


@contextlib.contextmanager
def held(*, raise_at_end: bool = True) -> Iterator[None]:
    """Within the block SIGINT / SIGTERM only set a flag (:func:`check` raises it); a signal
    that came is raised when the block ends (``raise_at_end=False``: kept for the next
    :func:`check`). Handlers not installed by :func:`install` (a library used from a user's
    program) are left alone: the block then changes nothing."""
    global _depth
    ours = _main_thread() and signal.getsignal(signal.SIGINT) is _handler
    if not ours:
        yield
        return
    _depth += 1
    try:
        yield
    finally:
        _depth -= 1
    if _depth == 0 and raise_at_end:
        check()


def held_calls(fn):
    """``fn`` wrapped so that each call from the main thread holds SIGINT / SIGTERM until it
    returns, then raises a held one. For numba's compiled functions: numba compiles on a first
    call, inside llvmlite's ctypes callbacks, where a KeyboardInterrupt raised by the handler
    is printed as "Exception ignored ..." and lost (the command then ran on and exited 0). The
    calls wrapped are short (a chunk of work each), so a signal waits milliseconds."""
    import functools

    @functools.wraps(fn)
    def call(*args, **kwargs):
        with held():
            return fn(*args, **kwargs)

    return call


def discard() -> int | None:
    """Forget the held signal (after a failure was reported already); returns it."""
    signum = pending()
    _pending.clear()
    return signum


@contextlib.contextmanager
def imports_held() -> Iterator[None]:
    """Within the block every ``import`` statement of the main thread holds SIGINT / SIGTERM
    until the outermost import is done, then raises a held one: an extension module whose
    initialisation is interrupted fails as ``ImportError: initialization failed``, and one
    interrupted inside pybind11 makes the interpreter kill itself with SIGINT at exit, whatever
    the exit status was. (``builtins.__import__`` is wrapped for the block; the imports a
    command does lazily, inside functions, are covered.)"""
    import builtins

    original = builtins.__import__
    if not _main_thread() or getattr(original, "_robokit_held", False):
        yield
        return

    def held_import(*args, **kwargs):
        global _depth
        if not _main_thread():
            return original(*args, **kwargs)
        _depth += 1
        try:
            return original(*args, **kwargs)
        finally:
            _depth -= 1
            if _depth == 0:
                check()

    held_import._robokit_held = True
    builtins.__import__ = held_import
    try:
        yield
    finally:
        builtins.__import__ = original


def restore_after(fn, *args, **kwargs):
    """``fn(*args, **kwargs)``, then this module's handlers put back if they were installed
    before (``ray.init`` replaces the SIGTERM handler with one that exits with status 15, and
    its C++ core installs one that prints a stack dump)."""
    ours = _main_thread() and signal.getsignal(signal.SIGTERM) is _handler
    try:
        return fn(*args, **kwargs)
    except SystemExit as exc:  # Ray's own handler ran: a SIGTERM during fn
        if ours and exc.code == signal.SIGTERM:
            raise Terminated() from None
        raise
    finally:
        if ours:
            signal.signal(signal.SIGINT, _handler)
            signal.signal(signal.SIGTERM, _handler)
