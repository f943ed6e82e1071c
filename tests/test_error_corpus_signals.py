"""Signals at random moments (issue 19): every command answers SIGINT with 130 and SIGTERM with
143, one line on stderr, at any moment, start-up included, and leaves nothing behind.

Each run starts a command in a process of its own (``python -m TOOL``, through
``robokit.cli.launch`` as the console scripts do), sends one signal after a random delay
between 0 and about the command's own run time (so the interpreter's start-up, the imports,
the work and the exit are all hit), and checks the status, the one line and the folder. A
command that finished before the signal was sent is checked as a success instead. Bounded:
``RUNS`` runs per command and ``BUDGET_S`` seconds in all.

Start-up means from the moment the interpreter runs its first line of the project (measured
here as the time of ``python -c pass``): before that no Python code, ours or anyone's, can
hold a signal.
"""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

pytestmark = pytest.mark.slow

#: (command line, output it writes, seconds it takes about on a quiet 2-core machine)
COMMANDS = [
    ("gridworld plot --horizon 15 --stochastic --out run", "run", 3.0),
    ("spinbot generate --out data.npz --samples 4000 --trajectories 4", "data.npz", 3.0),
    ("thrower train --out run --iterations 30 --trials 2 --episodes 10", "run", 4.0),
]
RUNS = 8
BUDGET_S = 300.0
LINES = {signal.SIGINT: (130, "interrupted"), signal.SIGTERM: (143, "terminated")}


def _complete(folder: Path, output: str) -> bool:
    """The output is whole: a run folder with its run.json, or a dataset numpy can read."""
    path = folder / output
    if output.endswith(".npz"):
        try:
            with np.load(path) as f:
                return len(f.files) > 0
        except (OSError, ValueError):
            return False
    return (path / "run.json").is_file()


def _one_run(line: str, output: str, delay: float, signum: int, folder: Path) -> str | None:
    """Run ``line`` in ``folder``, signal it after ``delay`` s; None if all held, else what
    went wrong."""
    prog, *argv = line.split()
    p = subprocess.Popen([sys.executable, "-m", prog, *argv], cwd=folder, stdout=subprocess.PIPE,
                         stderr=subprocess.PIPE, text=True)
    time.sleep(delay)
    sent = p.poll() is None
    if sent:
        p.send_signal(signum)
    try:
        out, err = p.communicate(timeout=120)
    except subprocess.TimeoutExpired:
        p.kill()
        return f"still running 120 s after {signal.Signals(signum).name}"
    left = sorted(x.name for x in folder.iterdir())
    hidden = [x for x in left if x.startswith(".")]
    where = f"{line!r} {signal.Signals(signum).name} after {delay:.2f} s"
    if hidden:
        return f"{where}: left {hidden}"
    if p.returncode == 0:
        return None if _complete(folder, output) and err == "" else \
            f"{where}: status 0 but output incomplete or stderr {err!r}"
    status, word = LINES[signum]
    if not sent or p.returncode != status or err != f"{prog}: {word}\n":
        return f"{where}: status {p.returncode}, stderr {err[-300:]!r}"
    if left and not _complete(folder, output):  # a signal as the command ended: output whole
        return f"{where}: left an incomplete {left}"
    return None


def _interpreter_start_s() -> float:
    """A bound on the interpreter's own start-up here: twice the slowest of three bare
    ``python -c pass``. Before the interpreter runs the first line of the project's code (it
    still looks up the package), no program can answer a signal; on a loaded machine that
    moment varies by tens of milliseconds, so the bound is generous."""
    times = []
    for _ in range(3):
        t0 = time.perf_counter()
        subprocess.run([sys.executable, "-c", "pass"], check=True)
        times.append(time.perf_counter() - t0)
    return 2 * max(times)


def test_signals_at_random_moments_are_one_line_and_leave_nothing(tmp_path):
    rng = np.random.default_rng(19)
    t_py = _interpreter_start_s()
    t_end = time.monotonic() + BUDGET_S
    problems, runs = [], 0
    for i in range(RUNS):
        for j, (line, output, seconds) in enumerate(COMMANDS):
            if time.monotonic() > t_end:
                break
            # a quarter of the runs in the start-up (its first half second), the rest anywhere
            delay = (rng.uniform(t_py, t_py + 0.5) if i % 4 == 0
                     else rng.uniform(t_py, 1.5 * seconds))
            signum = (signal.SIGINT, signal.SIGTERM)[(i + j) % 2]
            folder = tmp_path / f"{i}-{j}"
            folder.mkdir()
            problem = _one_run(line, output, delay, signum, folder)
            runs += 1
            if problem:
                problems.append(problem)
    assert runs >= len(COMMANDS) * 2, "the budget allowed too few runs to mean anything"
    assert not problems, "\n".join(problems)


@pytest.mark.ray
def test_sigterm_with_ray_is_143_and_one_line(tmp_path):
    """Ray's own SIGTERM handling (status 15, a stack dump from its C++ core) stays out."""
    env = {**os.environ, "RAY_ADDRESS": ""}
    for delay, signum in ((3.0, signal.SIGTERM), (12.0, signal.SIGTERM), (12.0, signal.SIGINT)):
        folder = tmp_path / f"{delay}-{signum}"
        folder.mkdir()
        p = subprocess.Popen([sys.executable, "-m", "thrower", "train", "--out", "run", "--ray",
                              "--iterations", "400", "--trials", "2"], cwd=folder, env=env,
                             stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
        time.sleep(delay)
        assert p.poll() is None, "the run ended before the signal"
        p.send_signal(signum)
        out, err = p.communicate(timeout=120)
        status, word = LINES[signum]
        assert (p.returncode, err) == (status, f"thrower: {word}\n"), \
            f"{signal.Signals(signum).name} after {delay} s: status {p.returncode}, stderr {err!r}"
        assert list(folder.iterdir()) == []
