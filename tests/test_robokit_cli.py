"""robokit.cli: the error contract every command shares (statuses, one line, cleanup)."""

import contextlib
import errno
import signal
import subprocess
import sys
import textwrap

import pytest

from robokit.cli import EXIT_INTERNAL, EXIT_INTERRUPTED, EXIT_PIPE, EXIT_USER, Parser, run
from robokit.errors import InputError


def call(fn, capsys):
    status = run(lambda argv: fn(), None, "tool", uses_mujoco=False)
    err = capsys.readouterr().err
    return status, err.strip().splitlines()


@pytest.mark.parametrize("exc, status, text", [
    (InputError("bad value\n  really"), EXIT_USER, "tool: error: bad value really"),
    (OSError(errno.ENOSPC, "No space left on device", "out.npz"), EXIT_USER,
     "tool: error: out.npz: no space left on device"),
    (PermissionError(errno.EACCES, "Permission denied", "in.txt"), EXIT_USER,
     "tool: error: in.txt: permission denied"),
    (MemoryError(), EXIT_USER, "tool: error: out of memory"),
    (KeyboardInterrupt(), EXIT_INTERRUPTED, "tool: interrupted"),
    (ZeroDivisionError("division by zero"), EXIT_INTERNAL,
     "tool: internal error: ZeroDivisionError: division by zero"),
])
def test_every_failure_is_one_line_with_its_status(capsys, monkeypatch, exc, status, text):
    monkeypatch.delenv("ROBOKIT_DEBUG", raising=False)

    def fail():
        raise exc

    got, lines = call(fail, capsys)
    assert got == status
    assert len(lines) == 1 and lines[0].startswith(text), lines


def test_parser_errors_are_one_line(capsys):
    p = Parser(prog="tool")
    sub = p.add_subparsers(dest="cmd", required=True)
    s = sub.add_parser("go")
    s.add_argument("--n", type=int, required=True)
    with pytest.raises(SystemExit) as e:
        p.parse_args(["go", "--n", "x"])
    assert e.value.code == 2
    lines = capsys.readouterr().err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("tool go: error: argument --n")


SCRIPT = textwrap.dedent("""
    import sys, time
    from robokit.atomic import atomic_open
    from robokit.cli import run

    def main(argv):
        if argv[0] == "pipe":
            for i in range(100000):
                print("line", i)
            return 0
        with atomic_open(argv[1]) as fh:
            fh.write("partial")
            print("writing", flush=True)
            time.sleep(30)
        return 0

    sys.exit(run(main, sys.argv[1:], "tool", uses_mujoco=False))
""")


def test_closed_pipe_ends_quietly(tmp_path):
    (tmp_path / "t.py").write_text(SCRIPT)
    r = subprocess.run(f"{sys.executable} t.py pipe | head -1", shell=True, cwd=tmp_path,
                       capture_output=True, text=True, timeout=60)
    assert r.stdout == "line 0\n" and r.stderr == ""
    proc = subprocess.Popen([sys.executable, "t.py", "pipe"], cwd=tmp_path,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    proc.stdout.read(10)
    proc.stdout.close()
    _, err = proc.communicate(timeout=60)
    assert proc.returncode == EXIT_PIPE and err == b""


@pytest.mark.parametrize("sig, status, word", [(signal.SIGTERM, 143, "terminated"),
                                               (signal.SIGINT, 130, "interrupted")])
def test_signals_remove_partial_files(tmp_path, sig, status, word):
    (tmp_path / "t.py").write_text(SCRIPT)
    proc = subprocess.Popen([sys.executable, "t.py", "file", "out.csv"], cwd=tmp_path,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    assert proc.stdout.readline() == "writing\n"
    assert any(p.name.startswith(".out.csv.") for p in tmp_path.iterdir())
    proc.send_signal(sig)
    _, err = proc.communicate(timeout=60)
    assert proc.returncode == status
    assert err.strip() == f"tool: {word}"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["t.py"]


def test_full_stdout_is_one_line(tmp_path):
    (tmp_path / "t.py").write_text(SCRIPT)
    with open("/dev/full", "w") as full:
        r = subprocess.run([sys.executable, "t.py", "pipe"], cwd=tmp_path, stdout=full,
                           stderr=subprocess.PIPE, text=True, timeout=60)
    lines = r.stderr.strip().splitlines()
    assert r.returncode == EXIT_USER and len(lines) == 1
    assert "no space left on device" in lines[0]


def test_mujoco_warnings_stay_off_the_terminal_and_the_folder(tmp_path):
    code = textwrap.dedent("""
        import sys
        import mujoco
        from robokit.cli import run

        XML = '<mujoco><worldbody><body><freejoint/><geom size="1"/></body></worldbody></mujoco>'

        def main(argv):
            m = mujoco.MjModel.from_xml_string(XML)
            d = mujoco.MjData(m)
            d.qvel[:] = float("nan")
            mujoco.mj_step(m, d)
            print("warnings", int(d.warning[mujoco.mjtWarning.mjWARN_BADQVEL].number))
            return 0

        sys.exit(run(main, [], "tool"))
    """)
    r = subprocess.run([sys.executable, "-c", code], cwd=tmp_path, capture_output=True,
                       text=True, timeout=120)
    assert r.returncode == 0, r.stderr
    assert r.stdout.strip() == "warnings 1" and r.stderr == ""
    assert not (tmp_path / "MUJOCO_LOG.TXT").exists()


@pytest.mark.parametrize("signame, status, line", [("SIGINT", 130, "spinbot: interrupted"),
                                                     ("SIGTERM", 143, "spinbot: terminated")])
def test_a_signal_while_the_modules_load_is_held_then_one_line(signame, status, line):
    """The imports finish (an interrupted extension import is "ImportError: initialization
    failed"), then the command ends at once with the signal's status and one line."""
    code = ("import os, signal, sys, time\n"
            "from robokit.cli import launch, run\n"
            "def load():\n"
            f"    os.kill(os.getpid(), signal.{signame})  # while the modules load\n"
            "    import numpy, scipy.linalg  # extension modules initialise whole\n"
            "    return lambda: run(lambda argv: print('ran') or 0, [], 'spinbot')\n"
            "sys.exit(launch(load, 'spinbot'))")
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60)
    assert (r.returncode, r.stderr.strip(), r.stdout) == (status, line, "")


def test_a_signal_after_the_command_finished_is_still_one_line():
    code = ("import os, signal, sys\n"
            "from robokit.cli import launch, run\n"
            "def main(argv):\n"
            "    return 0\n"
            "def load():\n"
            "    def go():\n"
            "        status = run(main, [], 'gridworld')\n"
            "        os.kill(os.getpid(), signal.SIGINT)  # after run(), before the exit\n"
            "        return status\n"
            "    return go\n"
            "sys.exit(launch(load, 'gridworld'))")
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60)
    assert (r.returncode, r.stderr.strip()) == (130, "gridworld: interrupted")


def test_library_simulations_leave_no_mujoco_log(tmp_path):
    """Library code (no CLI) that may go unstable counts MuJoCo's warnings quietly."""
    code = textwrap.dedent("""
        import mujoco
        from robokit.mujoco_warnings import mujoco_warnings_counted

        XML = '<mujoco><worldbody><body><freejoint/><geom size="1"/></body></worldbody></mujoco>'
        m = mujoco.MjModel.from_xml_string(XML)
        d = mujoco.MjData(m)
        with mujoco_warnings_counted():
            d.qvel[:] = float("nan")
            mujoco.mj_step(m, d)
        assert mujoco.get_mju_user_warning() is None  # restored
        print(int(d.warning[mujoco.mjtWarning.mjWARN_BADQVEL].number))
    """)
    r = subprocess.run([sys.executable, "-c", code], cwd=tmp_path, capture_output=True,
                       text=True, timeout=120)
    assert r.returncode == 0, r.stderr
    assert r.stdout.strip() == "1" and r.stderr == ""
    assert not (tmp_path / "MUJOCO_LOG.TXT").exists()


def test_help_into_a_full_disk_is_reported(tmp_path):
    code = ("import sys\nfrom robokit.cli import Parser, run\n"
            "def main(argv):\n    Parser(prog='tool').parse_args(argv)\n    return 0\n"
            "sys.exit(run(main, ['--help'], 'tool', uses_mujoco=False))")
    with open("/dev/full", "w") as full:
        r = subprocess.run([sys.executable, "-c", code], stdout=full, stderr=subprocess.PIPE,
                           text=True, timeout=60)
    assert r.returncode == EXIT_USER and r.stderr.strip() == "tool: error: no space left on device"


def test_empty_path_arguments_are_refused(capsys):
    from pathlib import Path

    p = Parser(prog="tool")
    p.add_argument("--out", type=Path)
    with pytest.raises(SystemExit):
        p.parse_args(["--out", ""])
    assert "an empty path" in capsys.readouterr().err


def test_raw_bytes_never_reach_the_terminal(capsys):
    def fail():
        raise InputError("bad file: \x00\x1b[31m\xff" + "x" * 1000)

    status, lines = call(fail, capsys)
    assert status == EXIT_USER and len(lines) == 1
    assert lines[0].isprintable() and len(lines[0]) < 450


def test_signals_during_the_interpreters_exit_do_not_kill_it_silently():
    """After the exit status is decided, the interpreter's finalisation resets Python's
    handlers to the default; with another thread alive (MuJoCo's, BLAS's), a SIGTERM then
    killed the process with status -15 and no line. Now they are ignored: status 0."""
    code = ("import atexit, signal, sys, threading, time\n"
            "from robokit.cli import launch, run\n"
            "threading.Thread(target=time.sleep, args=(60,), daemon=True).start()\n"
            "atexit.register(lambda: print('exiting', flush=True))\n"
            "sys.exit(launch(lambda: lambda: run(lambda argv: 0, [], 'thrower'), 'thrower'))")
    for _ in range(5):
        p = subprocess.Popen([sys.executable, "-c", code], stdout=subprocess.PIPE,
                             stderr=subprocess.PIPE, text=True)
        assert p.stdout.readline() == "exiting\n"
        while p.poll() is None:  # signals all through the finalisation
            with contextlib.suppress(ProcessLookupError):
                p.send_signal(signal.SIGTERM)
        assert (p.returncode, p.stderr.read()) == (0, "")
