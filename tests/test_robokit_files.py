"""robokit.atomic and robokit.runfolder: atomic files with the user's umask, whole run folders.

Faults (disk full, read-only file system) are injected through the code path, so the tests
hold when they run as root (root ignores file permissions)."""

import errno
import json
import os
import stat
import threading

import numpy as np
import pytest

from robokit import atomic
from robokit.atomic import atomic_open, check_writable, dumps, write_json
from robokit.errors import InputError
from robokit.runfolder import run_folder


def mode(path):
    return stat.S_IMODE(os.stat(path).st_mode)


def test_new_files_honour_the_umask(tmp_path):
    old = os.umask(0o002)
    try:
        write_json(tmp_path / "a.json", {"x": 1})
    finally:
        os.umask(old)
    assert mode(tmp_path / "a.json") == 0o664


def test_overwrite_keeps_the_files_mode(tmp_path):
    p = tmp_path / "shared.json"
    p.write_text("{}")
    os.chmod(p, 0o664)
    write_json(p, {"x": 2})
    assert mode(p) == 0o664 and json.loads(p.read_text()) == {"x": 2}


def test_failed_write_leaves_nothing(tmp_path):
    p = tmp_path / "out.txt"
    with pytest.raises(RuntimeError), atomic_open(p) as fh:
        fh.write("half")
        raise RuntimeError("boom")
    assert list(tmp_path.iterdir()) == []


def test_disk_full_leaves_nothing(tmp_path, monkeypatch):
    real = os.replace

    def full(src, dst):
        raise OSError(errno.ENOSPC, "No space left on device", str(dst))

    monkeypatch.setattr(atomic.os, "replace", full)
    with pytest.raises(OSError) as e:
        write_json(tmp_path / "a.json", {"x": 1})
    assert atomic.describe_os_error(e.value) == f"{tmp_path / 'a.json'}: no space left on device"
    monkeypatch.setattr(atomic.os, "replace", real)
    assert list(tmp_path.iterdir()) == []


def test_strict_json():
    text = dumps({"a": np.float64("nan"), "b": [1.0, float("inf")], "c": np.arange(2)})
    assert json.loads(text) == {"a": None, "b": [1.0, None], "c": [0, 1]}
    assert "NaN" not in text and "Infinity" not in text


def test_check_writable(tmp_path, monkeypatch):
    (tmp_path / "afile").write_text("x")
    (tmp_path / "adir.npz").mkdir()
    with pytest.raises(InputError, match="is a file, not a folder"):
        check_writable(tmp_path / "afile" / "x.npz")
    with pytest.raises(InputError, match="is a folder, not a file"):
        check_writable(tmp_path / "adir.npz")
    assert check_writable(tmp_path / "new" / "x.npz") == tmp_path / "new" / "x.npz"

    def ro(*a, **k):
        raise OSError(errno.EROFS, "Read-only file system", str(tmp_path))

    monkeypatch.setattr(atomic.tempfile, "mkstemp", ro)
    with pytest.raises(InputError, match="read-only file system"):
        check_writable(tmp_path / "y.npz")


def test_run_folder_is_replaced_whole(tmp_path):
    out = tmp_path / "run"
    with run_folder(out, configs={"a": {"x": 1}}, command=["tool", "first"]) as tmp:
        (tmp / "old_figure.png").write_text("1")
        (tmp / "summary.json").write_text("{}")
        assert not out.exists()
    assert sorted(p.name for p in out.iterdir()) == ["old_figure.png", "run.json", "summary.json"]
    rec = json.loads((out / "run.json").read_text())
    assert rec["command"] == ["tool", "first"] and rec["configs"] == {"a": {"x": 1}}
    assert rec["versions"]["mujoco"]
    with run_folder(out, configs={}) as tmp:
        (tmp / "summary.json").write_text('{"new": 1}')
    assert sorted(p.name for p in out.iterdir()) == ["run.json", "summary.json"]  # no stale file
    assert sorted(p.name for p in tmp_path.iterdir()) == ["run"]  # no temp, lock or old folder


def test_interrupted_run_leaves_the_old_one(tmp_path):
    out = tmp_path / "run"
    with run_folder(out) as tmp:
        (tmp / "summary.json").write_text("old")
    with pytest.raises(KeyboardInterrupt), run_folder(out) as tmp:
        (tmp / "summary.json").write_text("new")
        (tmp / "curves.npz").write_text("new")
        raise KeyboardInterrupt
    assert (out / "summary.json").read_text() == "old" and not (out / "curves.npz").exists()
    assert sorted(p.name for p in tmp_path.iterdir()) == ["run"]


def test_second_writer_is_refused(tmp_path):
    out = tmp_path / "run"
    inside, release = threading.Event(), threading.Event()

    def first():
        with run_folder(out):
            inside.set()
            release.wait(10)

    t = threading.Thread(target=first)
    t.start()
    assert inside.wait(10)
    try:
        with pytest.raises(InputError, match="another run is writing this folder"), \
                run_folder(out):
            pass
    finally:
        release.set()
        t.join()
    assert (out / "run.json").is_file()


def test_run_folder_refuses_what_is_not_a_run_folder(tmp_path):
    (tmp_path / "file").write_text("x")
    with pytest.raises(InputError, match="is a file"), run_folder(tmp_path / "file"):
        pass
    (tmp_path / "mine").mkdir()
    (tmp_path / "mine" / "thesis.tex").write_text("x")
    with pytest.raises(InputError, match="not a run folder"), run_folder(tmp_path / "mine"):
        pass
    assert (tmp_path / "mine" / "thesis.tex").read_text() == "x"


def test_run_folder_checks_the_location_before_the_work(tmp_path, monkeypatch):
    def ro(*a, **k):
        raise OSError(errno.EROFS, "Read-only file system", str(tmp_path))

    monkeypatch.setattr("robokit.runfolder.tempfile.mkdtemp", ro)
    work = []
    with pytest.raises(InputError, match="read-only file system"), run_folder(tmp_path / "r"):
        work.append("done")  # never reached
    assert work == []


def test_devices_and_links_are_written_through_not_replaced(tmp_path):
    link = tmp_path / "link.json"
    link.symlink_to(tmp_path / "real.json")
    write_json(link, {"x": 1})
    assert link.is_symlink() and json.loads((tmp_path / "real.json").read_text()) == {"x": 1}
    with pytest.raises(OSError) as e:  # /dev/full stays a device: the write fails, as open() would
        write_json("/dev/full", {"x": 1})
    assert e.value.errno == errno.ENOSPC
    assert stat.S_ISCHR(os.stat("/dev/full").st_mode)


def test_empty_output_path_is_refused():
    with pytest.raises(InputError, match="empty output path"):
        write_json("", {"x": 1})
    with pytest.raises(InputError, match="empty output path"):
        check_writable("")
