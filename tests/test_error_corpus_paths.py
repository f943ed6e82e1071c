"""The error corpus of issue 19, "Outputs and paths" and the foundation's cases: each row a
command (or a library call), its status, its one line, and nothing left behind.

The commands run in process through their ``main`` (file descriptors captured); the cases a
process of its own must show (a closed pipe, an address Ray would hang on) run in one.
"""

from __future__ import annotations

import importlib
import os
import socket
import subprocess
import sys
import threading
import time

import numpy as np
import pytest

from robokit.errors import InputError

MAP = ". D .\n. O T\n"


def _run(line: str, monkeypatch, capfd, cwd):
    prog, *argv = line.split()
    monkeypatch.chdir(cwd)
    try:
        status = importlib.import_module(f"{prog}.cli").main(argv)
    except SystemExit as exc:  # argparse
        status = exc.code
    out, err = capfd.readouterr()
    return status, out, err


def _hidden(folder) -> list[str]:
    return sorted(p.name for p in folder.rglob(".*"))


# (command line run in an empty folder, status, phrase of the one line)
REFUSED = [
    ("gridworld plot --horizon 2 --out .", 2, "cannot be the current folder"),
    ("gridworld solve --horizon 2 --plot .", 2, "cannot be the current folder"),
    ("thrower train --out . --iterations 2 --trials 1", 2, "cannot be the current folder"),
    ("thrower render --out v.gif --stride 100000", 2, "--stride must be an integer in 1.."),
    ("thrower render --out v.gif --stride 0", 2, "--stride: must be an integer >= 1"),
    ("thrower render --out v.gif --width 8", 2, "--width: must be an integer in"),
    ("thrower bench --batch 0", 2, "--batch: must be an integer >= 1"),
    ("thrower train --out run --ray nohost", 2, "expected 'auto', host:port"),
    ("spinbot generate --out d/ --shards 2 --ray h:0", 2, "expected 'auto', host:port"),
    ("gridworld solve --horizon 0", 2, "--horizon must be an integer >= 1"),
    ("gridworld random-map --rows 0 --out m.txt", 2, "--rows must be an integer >= 1"),
]


@pytest.mark.parametrize("line, status, phrase", REFUSED, ids=[r[0] for r in REFUSED])
def test_refused_before_any_work_in_one_line(line, status, phrase, tmp_path, monkeypatch, capfd):
    t0 = time.perf_counter()
    got, out, err = _run(line, monkeypatch, capfd, tmp_path)
    lines = err.strip().splitlines()
    assert got == status and len(lines) == 1, (got, err)
    assert phrase in lines[0].lower() and "Traceback" not in err
    assert list(tmp_path.iterdir()) == []
    assert time.perf_counter() - t0 < 60  # refused up front, not after the job


def test_a_symlink_to_a_run_folder_stays_a_link(tmp_path, monkeypatch, capfd):
    (tmp_path / "runs").mkdir()
    assert _run("gridworld plot --horizon 2 --out runs/a", monkeypatch, capfd, tmp_path)[0] == 0
    (tmp_path / "link").symlink_to("runs/a")
    status, out, err = _run("gridworld plot --horizon 3 --out link", monkeypatch, capfd, tmp_path)
    assert status == 0 and err == ""
    assert (tmp_path / "link").is_symlink() and os.readlink(tmp_path / "link") == "runs/a"
    import json

    run = json.loads((tmp_path / "runs" / "a" / "run.json").read_text())
    assert run["configs"]["solve"]["horizon"] == 3  # the new run, written through the link
    assert _hidden(tmp_path) == []


def _drain(fd: int, sink: list) -> threading.Thread:
    def read():
        chunks = []
        while chunk := os.read(fd, 65536):
            chunks.append(chunk)
        os.close(fd)
        sink.append(b"".join(chunks))
    t = threading.Thread(target=read, daemon=True)
    t.start()
    return t


def test_an_output_that_is_a_pipe_is_written_into(tmp_path, monkeypatch, capfd):
    """``--out >(cat)`` and ``--out /dev/stdout | ...``: /dev/fd/N of a pipe."""
    r, w = os.pipe()
    got: list = []
    reader = _drain(r, got)
    try:
        status, out, err = _run(f"gridworld random-map --rows 3 --cols 4 --out /dev/fd/{w}",
                                monkeypatch, capfd, tmp_path)
    finally:
        os.close(w)
    reader.join(10)
    assert status == 0 and err == ""
    text = got[0].decode()
    assert text.startswith("# random map 3 x 4") and len(text.splitlines()) == 4
    assert list(tmp_path.iterdir()) == []


def test_a_closed_pipe_on_an_output_is_quiet(tmp_path):
    """``gridworld random-map --out /dev/stdout | head -1``: 141 or 0, nothing on stderr."""
    p = subprocess.Popen([sys.executable, "-m", "gridworld", "random-map", "--rows", "2000",
                          "--cols", "2000", "--out", "/dev/stdout"], cwd=tmp_path,
                         stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    first = p.stdout.readline()
    p.stdout.close()
    err = p.stderr.read()
    p.wait(120)
    assert first.startswith(b"# random map 2000 x 2000")
    assert p.returncode in (0, 141) and err == b""
    assert list(tmp_path.iterdir()) == []


@pytest.mark.parametrize("kind", ["pipe", "fifo"])
def test_a_map_from_a_pipe_or_fifo_is_read_once(kind, tmp_path, monkeypatch, capfd):
    """``--map <(cat m.txt)`` and ``--map FIFO``."""
    (tmp_path / "m.txt").write_text(MAP)
    ref = _run("gridworld solve --horizon 3 --json --map m.txt", monkeypatch, capfd, tmp_path)
    if kind == "pipe":
        r, w = os.pipe()
        path = f"/dev/fd/{r}"
    else:
        path = str(tmp_path / "m.fifo")
        os.mkfifo(path)

    def write():
        fd = w if kind == "pipe" else os.open(path, os.O_WRONLY)
        os.write(fd, MAP.encode())
        os.close(fd)
    threading.Thread(target=write, daemon=True).start()
    try:
        got = _run(f"gridworld solve --horizon 3 --json --map {path}", monkeypatch, capfd,
                   tmp_path)
    finally:
        if kind == "pipe":
            os.close(r)
    assert got[0] == 0 and got[2] == "" and ref[0] == 0
    import json

    a, b = json.loads(got[1]), json.loads(ref[1])
    assert a["policy"] == b["policy"] and a["values"] == b["values"]


@pytest.mark.parametrize("call", ["parse_map(123)", "load_map(123)", "parse_map(None)",
                                  "load_map(b'm.txt')"])
def test_maps_of_the_wrong_type_are_input_errors(call):
    from gridworld import maps

    with pytest.raises(InputError, match="got"):
        eval(call, vars(maps))


def test_a_horizon_of_1e8_stops_where_the_policy_is_stationary(monkeypatch, capfd, tmp_path):
    t0 = time.perf_counter()
    status, out, err = _run("gridworld solve --horizon 100000000 --json", monkeypatch, capfd,
                            tmp_path)
    assert status == 0 and time.perf_counter() - t0 < 60
    lines = err.strip().splitlines()
    assert len(lines) == 1 and "stationary from 33 steps left" in lines[0]
    import json

    from gridworld import maps, mdp, solvers

    got = json.loads(out)
    # the same policy as the full backward induction of a horizon well past stationarity
    m = mdp.build(maps.load_map(None))
    full = solvers.finite_horizon(m, 200, keep=[200], stationary=False)
    np.testing.assert_array_equal(np.array(got["policy"]).ravel(), full.policy[0])


@pytest.mark.parametrize("stochastic", [False, True])
def test_stopping_at_stationarity_changes_no_result(stochastic):
    from gridworld import maps, mdp, solvers
    from gridworld.config import ModelConfig

    m = mdp.build(maps.load_map(None), noise=ModelConfig(stochastic=stochastic).noise)
    keep = [2, 30, 40, 700, 1500]
    a = solvers.finite_horizon(m, 1500, keep=keep)
    b = solvers.finite_horizon(m, 1500, keep=keep, stationary=False)
    assert a.stationary_from is not None and a.stationary_from < 1500
    np.testing.assert_array_equal(a.policy, b.policy)
    np.testing.assert_array_equal(a.n_optimal, b.n_optimal)
    np.testing.assert_allclose(a.values, b.values, rtol=1e-12, atol=0)


def test_a_port_that_is_not_ray_fails_fast_in_one_line(tmp_path):
    """``--ray 127.0.0.1:PORT`` where something else listens: one line within seconds (Ray
    itself hangs 90 s printing its C++ log); a process of its own, as no Ray runs there."""
    srv = socket.socket()
    srv.bind(("127.0.0.1", 0))
    srv.listen()
    port = srv.getsockname()[1]
    try:
        t0 = time.perf_counter()
        r = subprocess.run([sys.executable, "-m", "thrower", "train", "--out", "run", "--ray",
                            f"127.0.0.1:{port}", "--iterations", "2", "--trials", "1"],
                           cwd=tmp_path, capture_output=True, text=True, timeout=120,
                           env={**os.environ, "RAY_ADDRESS": ""})
        elapsed = time.perf_counter() - t0
    finally:
        srv.close()
    assert r.returncode == 2 and "is not a Ray cluster" in r.stderr, r.stderr
    assert len(r.stderr.strip().splitlines()) == 1 and elapsed < 60
    assert list(tmp_path.iterdir()) == []


@pytest.mark.render
@pytest.mark.parametrize("ext", ["gif", "mp4"])
def test_a_video_onto_a_full_disk_is_one_line_and_leaves_nothing(ext, tmp_path, monkeypatch,
                                                                 capfd):
    """/dev/full behind a link: the encoder's output and its copy fail as on a full disk."""
    (tmp_path / f"v.{ext}").symlink_to("/dev/full")
    status, out, err = _run(f"thrower render --out v.{ext} --stride 20 --width 160 --height 128",
                            monkeypatch, capfd, tmp_path)
    lines = err.strip().splitlines()
    assert status == 2 and len(lines) == 1, err
    assert "no space left on device" in lines[0] and "Exception ignored" not in err
    assert sorted(p.name for p in tmp_path.iterdir()) == [f"v.{ext}"]  # the link alone


@pytest.mark.render
def test_a_truncated_mp4_is_refused(tmp_path):
    from robokit import video

    frames = [np.full((64, 64, 3), i * 20, dtype=np.uint8) for i in range(10)]
    video.write(tmp_path / "ok.mp4", frames, fps=10)
    data = (tmp_path / "ok.mp4").read_bytes()
    cut = tmp_path / "cut.mp4"
    cut.write_bytes(data[: len(data) // 2])
    video._check_mp4(tmp_path / "ok.mp4", tmp_path / "ok.mp4")  # the whole one passes
    with pytest.raises(InputError, match="not written completely"):
        video._check_mp4(cut, cut)
