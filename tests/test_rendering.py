"""Headless rendering through the CLIs: videos are written, decoded back and checked (CI).
The thrower's rendering library is tested in test_thrower_render.py."""

import imageio.v3 as iio
import numpy as np
import pytest

from robokit import gl
from tests.conftest import run_cli

pytestmark = pytest.mark.render


def test_backend_choice(monkeypatch):
    monkeypatch.delenv("MUJOCO_GL", raising=False)
    monkeypatch.delenv("DISPLAY", raising=False)
    monkeypatch.delenv("WAYLAND_DISPLAY", raising=False)
    assert gl.choose_backend() == "egl"  # libEGL is installed here (scripts/gl-check.sh)
    monkeypatch.setenv("MUJOCO_GL", "osmesa")
    assert gl.choose_backend() == "osmesa"  # the user's choice wins
    monkeypatch.setenv("MUJOCO_GL", "")
    monkeypatch.setenv("DISPLAY", ":0")
    assert gl.choose_backend() is None  # a desktop keeps MuJoCo's default


def test_gif_and_cli(tmp_path):
    out = tmp_path / "z.gif"
    r = run_cli("thrower", "render", "--out", str(out), "--width", "160", "--height", "128",
                "--stride", "5", check=True)
    assert "wrote" in r.stdout
    frames = iio.imread(out)
    # 20 throw frames; the GIF encoder merges the identical frames of the final still
    assert frames.shape[1:3] == (128, 160) and frames.shape[0] >= 21


def test_spinbot_playback(tmp_path, course_data):
    out = tmp_path / "sp.mp4"
    run_cli("spinbot", "render", "--out", str(out), "--data", str(course_data), "--stride", "5",
            "--width", "320", "--height", "240", check=True)
    frames = iio.imread(out)
    assert frames.shape == (20, 240, 320, 3)
    assert np.abs(frames[0].astype(int) - frames[-1].astype(int)).mean() > 0.1  # it moves


@pytest.mark.parametrize("args,word", [
    (["--out", "x.avi"], "format"),
    (["--out", "x.mp4", "--width", "650"], "multiples of 16"),
    (["--out", "x.mp4", "--width", "4000", "--height", "3008"], "offscreen buffer"),
])
def test_render_bad_input(tmp_path, args, word):
    r = run_cli("thrower", "render", *args, cwd=tmp_path)
    assert r.returncode == 2 and word in r.stderr and "Traceback" not in r.stderr
    assert not any(tmp_path.iterdir())


def test_invalid_mujoco_gl_is_reported(tmp_path):
    import os
    import subprocess
    import sys

    env = dict(os.environ, MUJOCO_GL="nonsense")
    r = subprocess.run([sys.executable, "-m", "thrower", "render", "--out", "v.mp4", "--stride",
                        "20", "--width", "64", "--height", "48"], cwd=tmp_path, env=env,
                       capture_output=True, text=True)
    assert "not a MuJoCo GL backend" in r.stderr


def test_learning_grid_from_a_run(tmp_path):
    run = tmp_path / "run"
    run_cli("thrower", "train", "--out", str(run), "--trials", "1", "--iterations", "3",
            "--episodes", "5", check=True)
    out = tmp_path / "grid.mp4"
    r = run_cli("thrower", "render", "--from", str(run), "--iterations", "0,2,3", "--grid",
                "--width", "320", "--height", "240", "--stride", "10", "--out", str(out),
                check=True)
    frames = iio.imread(out)
    assert frames.shape[1:] == (240, 320, 3) and frames.shape[0] == 11 + 6
    assert "wrote" in r.stdout
    # four tiles (3 iterations + the best throw): the quadrants all show a scene
    for tile in (frames[5, :120, :160], frames[5, :120, 160:], frames[5, 120:, :160],
                 frames[5, 120:, 160:]):
        assert tile.std() > 5
