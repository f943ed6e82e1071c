"""robokit.signals: raised where Python can unwind, held where it cannot (imports, long C
calls), and nothing changed for programs that did not install the project's handlers."""

import os
import signal
import subprocess
import sys
import textwrap

import pytest

from robokit import signals


def _python(code: str) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-c", textwrap.dedent(code)], capture_output=True,
                          text=True, timeout=120)


def test_held_signals_are_raised_at_the_check_and_at_the_end():
    r = _python("""
        import os, signal, time
        from robokit import signals
        signals.install()
        log = []
        try:
            with signals.held():
                os.kill(os.getpid(), signal.SIGTERM)  # inside a "long C call"
                time.sleep(0.2)  # the handler runs here and only records it
                log.append("still running")
                assert signals.pending() == signal.SIGTERM
                signals.check()
                log.append("not reached")
        except signals.Terminated:
            log.append("terminated at the check")
        try:
            with signals.held():
                os.kill(os.getpid(), signal.SIGINT)
                log.append("held")
        except KeyboardInterrupt:
            log.append("interrupted at the end of the block")
        print(log)
    """)
    assert r.returncode == 0, r.stderr
    assert r.stdout.strip() == ("['still running', 'terminated at the check', 'held', "
                                "'interrupted at the end of the block']")


def test_imports_finish_before_a_signal_is_raised(tmp_path):
    (tmp_path / "slow_module.py").write_text(
        "import os, signal\nos.kill(os.getpid(), signal.SIGINT)  # while it loads\n"
        "import json.decoder\nDONE = True\n")
    r = _python(f"""
        import sys
        sys.path.insert(0, {str(tmp_path)!r})
        from robokit import signals
        signals.install()
        with signals.imports_held():
            try:
                import slow_module
            except KeyboardInterrupt:
                print("interrupted", sys.modules["slow_module"].DONE)
    """)
    assert r.returncode == 0, r.stderr
    assert r.stdout.strip() == "interrupted True"


def test_without_the_project_s_handlers_nothing_changes():
    """A library user's program: held() and imports_held() leave Ctrl-C as it was."""
    assert signal.getsignal(signal.SIGINT) is not signals._handler
    with signals.held():
        assert signals._depth == 0
    r = _python("""
        import os, signal, time
        from robokit import signals
        try:
            with signals.held():
                os.kill(os.getpid(), signal.SIGINT)
                time.sleep(5)  # the default handler raises in here
                print("not held")
        except KeyboardInterrupt:
            print("raised at once")
    """)
    assert r.stdout.strip() == "raised at once"


@pytest.mark.parametrize("how", ["-m", "script"])
def test_only_the_project_s_command_processes_hold_signals_at_start(how, tmp_path):
    code = "import robokit, signal; print(signal.getsignal(signal.SIGINT).__name__)"
    r = _python(code)
    assert r.stdout.strip() == "default_int_handler"  # importing robokit changes nothing
    # a command process: ``python -m gridworld`` / the console script
    if how == "-m":
        (tmp_path / "probe").mkdir()
        (tmp_path / "probe" / "__init__.py").write_text("")
        (tmp_path / "probe" / "__main__.py").write_text(code)
        r = subprocess.run([sys.executable, "-m", "probe"], cwd=tmp_path, capture_output=True,
                           text=True, timeout=60)
        assert r.stdout.strip() == "default_int_handler"  # not one of the project's tools
        from robokit import _entry

        assert "gridworld" in _entry.TOOLS
    else:
        script = tmp_path / "gridworld"
        script.write_text(f"#!{sys.executable}\nfrom gridworld.__main__ import entry\n" + code)
        r = subprocess.run([sys.executable, str(script)], capture_output=True, text=True,
                           timeout=60, env={**os.environ})
        assert r.stdout.strip() == "_handler"  # held from robokit's first line


def test_a_signal_inside_a_ctypes_callback_is_held_by_held_calls_not_lost():
    """numba compiles inside llvmlite's ctypes callbacks; a KeyboardInterrupt raised by the
    handler there is printed as "Exception ignored" and lost (spinbot generate then exited 0).
    Here libc's qsort calls back into Python, and the signal arrives inside the callback."""
    r = _python("""
        import ctypes, os, signal, sys
        from robokit import signals
        signals.install()
        libc = ctypes.CDLL(None)
        CMP = ctypes.CFUNCTYPE(ctypes.c_int, ctypes.POINTER(ctypes.c_int),
                               ctypes.POINTER(ctypes.c_int))

        def compare(a, b):
            os.kill(os.getpid(), signal.SIGINT)  # the handler runs inside the callback
            return a[0] - b[0]

        def sort():  # a C call that calls back into Python, as the compiler does
            data = (ctypes.c_int * 3)(3, 1, 2)
            libc.qsort(data, 3, ctypes.sizeof(ctypes.c_int), CMP(compare))
            return list(data)

        try:
            out = signals.held_calls(sort)()
            print("no interrupt", out)
        except KeyboardInterrupt:
            print("interrupted after the call")
    """)
    assert r.returncode == 0 and r.stdout.strip() == "interrupted after the call", r
    assert "Exception ignored" not in r.stderr, r.stderr
