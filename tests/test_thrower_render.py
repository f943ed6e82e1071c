"""thrower.render: offscreen videos of throws, decoded back and checked (headless, in CI)."""

import imageio.v3 as iio
import numpy as np
import pytest

from thrower import ThrowTask
from thrower.render import render_grid, render_throws, target_pixel, video_fps

pytestmark = pytest.mark.render


@pytest.fixture(scope="module")
def good_theta():
    # find a decent throw quickly and deterministically instead of hard-coding one
    from thrower.search import SearchConfig, run_many

    task = ThrowTask()
    (res,) = run_many([SearchConfig(method="cmaes", trials=1, iterations=25, episodes=16,
                                    seed=0)], task.rewards, 10)
    return res.best_theta, res.best_return


def _red_pixels(frame):
    """(x, y) of the ball's (and its free-flight trail's) orange-red pixels."""
    f = frame.astype(int)
    mask = (f[..., 0] - f[..., 1] > 60) & (f[..., 0] - f[..., 2] > 60)
    return np.argwhere(mask)[:, ::-1]


def test_throw_video_decodes_and_ball_moves_towards_target(tmp_path, good_theta):
    theta, ret = good_theta
    task = ThrowTask()
    path = tmp_path / "throw.mp4"
    info = render_throws(path, task, [theta], width=640, height=480, stride=2, text=False)
    frames = iio.imread(path)
    n_expected = 51 + int(0.6 * 50)  # samples 0, 2, .., 98 and 99, plus the final still
    assert frames.shape == (n_expected, 480, 640, 3) and info["frames"] == n_expected
    assert frames.std() > 10  # not blank
    tgt = target_pixel(task, 640, 480)
    r = task.rollout(theta[None])
    dist = np.linalg.norm(r.ball_pos[0, -1] - task.target)  # where the simulated ball ends
    early, late = _red_pixels(frames[28]), _red_pixels(frames[50])  # samples 56 and 99
    assert len(early) and len(late)
    d_early = np.linalg.norm(early - tgt, axis=1).min()
    d_late = np.linalg.norm(late - tgt, axis=1).min()
    assert d_late < d_early - 20  # the ball's pixels approach the target
    px_per_m = 480 / (2 * 6.5 * np.tan(np.deg2rad(25)))
    assert d_late < px_per_m * dist + 10  # and end where the simulation says


def test_video_timing_comes_from_the_control_period(tmp_path):
    task = ThrowTask()
    assert video_fps(task, 2) == pytest.approx(1 / (2 * task.dmp.dt)) == pytest.approx(50.0)
    info = render_throws(tmp_path / "t.gif", task, [np.zeros(10)], width=64, height=48, stride=10,
                         text=False)
    assert info["fps"] == pytest.approx(10.0) and info["frames"] == 11 + int(0.6 * 10)


def test_target_pixel_follows_the_tasks_target():
    a = target_pixel(ThrowTask(), 640, 480)
    b = target_pixel(ThrowTask(target=(1.0, 1.0)), 640, 480)
    px_per_m = 480 / (2 * 6.5 * np.tan(np.deg2rad(25)))  # the side camera: 6.5 m away, fovy 50
    np.testing.assert_allclose(a - b, [px_per_m, 0.0], atol=1.0)


def test_grid_tiles(tmp_path):
    task = ThrowTask(physics="fast")
    best = np.array([16, -16, -654, -765, -1248, -31, -401, -1267, -1677, -937], float)
    info = render_grid(tmp_path / "g.mp4", task, [np.zeros(10), best], ["a", "b"],
                       width=640, height=320, stride=20, text=False)
    frames = iio.imread(tmp_path / "g.mp4")
    assert info["grid"] == [1, 2] and frames.shape == (6 + 3, 320, 640, 3)
    # at the end: the dropped ball (left tile) is nowhere near the target, the thrown one
    # (right tile) is at it
    left, right = _red_pixels(frames[-1, :, :320]), _red_pixels(frames[-1, :, 320:])
    tgt = target_pixel(task, 320, 320)
    assert len(right) and np.linalg.norm(right - tgt, axis=1).min() < 15
    assert not len(left) or np.linalg.norm(left - tgt, axis=1).min() > 50


@pytest.mark.parametrize("args,words", [
    (["--stride", "100000"], ["--stride", "1..99", "100000"]),
    (["--stride", "0"], ["--stride", ">= 1", "got 0"]),
    (["--theta", ",".join(["1e6"] * 10)], ["unstable"]),
])
def test_render_refuses_in_one_line(tmp_path, in_process, args, words):
    """Issue 19: a stride beyond the throw and an unstable throw are status 2, one line, no
    file (as `thrower rollout` refuses the same theta)."""
    out = tmp_path / "v.gif"
    rc, stdout, err = in_process("thrower", "render", "--out", out, *args)
    assert rc == 2 and len(err.strip().splitlines()) == 1, err
    assert all(w in err for w in words), err
    assert not out.exists()
    if "unstable" in words:
        rc2, _, err2 = in_process("thrower", "rollout", *args)
        assert rc2 == 2 and "unstable" in err2


def test_render_library_refuses_a_bad_stride(tmp_path):
    from robokit.errors import InputError

    with pytest.raises(InputError, match="1..99"):
        render_throws(tmp_path / "v.gif", ThrowTask(physics="fast"), [np.zeros(10)], stride=10**5)
