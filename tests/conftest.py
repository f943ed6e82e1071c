import os
import subprocess
import sys
from pathlib import Path

import pytest

from robokit import gl

gl.setup()  # the tests are an entry point: headless GL before anything imports mujoco

ROOT = Path(__file__).resolve().parents[1]


def run_cli(module: str, *args: str, cwd=None, check=False) -> subprocess.CompletedProcess:
    """Run ``python -m module args`` and capture its output."""
    env = dict(os.environ)  # the CLIs choose their GL backend themselves
    proc = subprocess.run(
        [sys.executable, "-m", module, *args], cwd=cwd, capture_output=True, text=True, env=env,
        timeout=600,
    )
    if check and proc.returncode != 0:
        raise AssertionError(f"{module} {' '.join(args)} failed:\n{proc.stdout}\n{proc.stderr}")
    return proc


def run_in_process(module: str, *args, check=False) -> subprocess.CompletedProcess:
    """``module``'s command run by its ``main`` in this process (as :func:`run_cli` runs it in
    a new one, about 1 s of start-up saved per call): the same CompletedProcess fields."""
    import contextlib
    import importlib
    import io

    main = importlib.import_module(f"{module}.cli").main
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        try:
            rc = main([str(a) for a in args])
        except SystemExit as exc:  # argparse
            rc = exc.code
    proc = subprocess.CompletedProcess([module, *map(str, args)], rc, out.getvalue(), err.getvalue())
    if check and rc != 0:
        raise AssertionError(f"{module} {' '.join(map(str, args))} failed:\n{proc.stdout}\n{proc.stderr}")
    return proc


@pytest.fixture
def course_data() -> Path:
    from spinbot.data import course_data_path

    return course_data_path()


@pytest.fixture(scope="session")
def ray_session():
    """One local Ray (2 CPUs) for the whole test session, shared by every test file."""
    from robokit import cluster

    with cluster.session(num_cpus=2) as s:
        yield s


@pytest.fixture
def in_process(capsys):
    """``in_process(module, *args)``: run a command's ``main`` in this process; returns
    (status, stdout, stderr)."""
    import importlib

    def run(module: str, *args):
        main = importlib.import_module(f"{module}.cli").main
        try:
            rc = main([str(a) for a in args])
        except SystemExit as exc:  # argparse
            rc = exc.code
        out = capsys.readouterr()
        return rc, out.out, out.err
    return run
