"""robokit.viewer: playback timing (pure), the playback loop on a fake viewer, the failure
paths (no display, the viewer failing to open, bad frames). No window is opened."""

import contextlib

import mujoco
import numpy as np
import pytest

from robokit import viewer
from robokit.errors import InputError

XML = """<mujoco><worldbody><body><joint name="s" type="slide"/><geom size="0.1"/></body>
</worldbody></mujoco>"""


@pytest.fixture
def model():
    return mujoco.MjModel.from_xml_string(XML)


def test_frame_at_shows_frame_i_during_its_interval():
    dt, n = 0.01, 5
    # brute force against the definition: frame i during [i dt, (i + 1) dt), period n dt
    for t in np.linspace(0, 0.2, 401):
        k = int(np.floor(round(t / dt, 9)))
        assert viewer.frame_at(t, n, dt) == k % n
        assert viewer.frame_at(t, n, dt, loop=False) == min(k, n - 1)
    # boundaries that rounding puts a hair below the exact value still switch frames
    assert viewer.frame_at(0.3, 10, 0.1) == 3  # 0.3 / 0.1 = 2.9999999999999996
    assert viewer.frame_at(-1.0, 3, 0.1) == 0
    assert viewer.frame_at(123.0, 1, 0.1) == 0


def test_next_change():
    assert viewer.next_change(0.0, 5, 0.1) == pytest.approx(0.1)
    assert viewer.next_change(0.25, 5, 0.1) == pytest.approx(0.3)
    assert viewer.next_change(0.45, 5, 0.1) == pytest.approx(0.5)  # loops on to frame 0
    assert viewer.next_change(0.45, 5, 0.1, loop=False) is None    # the last frame stays
    assert viewer.next_change(0.0, 1, 0.1) is None


class FakeHandle:
    """A passive viewer that stays open for a fixed number of syncs."""

    def __init__(self, syncs):
        self.left, self.syncs, self.locked = syncs, 0, 0

    def is_running(self):
        return self.left > 0

    def sync(self):
        self.syncs += 1
        self.left -= 1

    @contextlib.contextmanager
    def lock(self):
        self.locked += 1
        yield


class FakeClock:
    """Wall time that advances only when the loop sleeps (plus a fixed cost per read)."""

    def __init__(self, cost=0.0):
        self.t, self.cost = 0.0, cost

    def __call__(self):
        self.t += self.cost
        return self.t

    def sleep(self, s):
        assert s > 0
        self.t += s


def test_playback_loop_real_time_and_looping():
    clock, shown = FakeClock(), []
    handle = FakeHandle(syncs=25)
    n = viewer.playback_loop(handle, shown.append, 10, 0.02, loop=True, clock=clock,
                             sleep=clock.sleep)
    # one frame per 20 ms of (fake) wall time, in order, wrapping after frame 9
    assert shown == [i % 10 for i in range(25)] and n == 25
    assert handle.locked == 25  # the data is written under the viewer's lock
    assert clock.t == pytest.approx(25 * 0.02)


def test_playback_loop_skips_frames_when_slow_and_holds_the_last():
    clock, shown = FakeClock(cost=0.015), []  # each clock read costs 15 ms: slower than dt
    viewer.playback_loop(FakeHandle(syncs=40), shown.append, 8, 0.01, loop=False, clock=clock,
                         sleep=clock.sleep)
    assert shown[-1] == 7  # the clip ends on its last frame, which stays
    assert all(b > a for a, b in zip(shown, shown[1:], strict=False))  # never back in time
    assert len(shown) < 8  # late frames are skipped, not replayed


def test_no_display_is_one_line_pointing_to_render(model, monkeypatch):
    monkeypatch.delenv("DISPLAY", raising=False)
    monkeypatch.delenv("WAYLAND_DISPLAY", raising=False)
    monkeypatch.setattr(viewer.sys, "platform", "linux")
    with pytest.raises(InputError) as err:
        viewer.play(model, np.zeros((3, 1)), 0.01, prog="thrower")
    msg = str(err.value)
    assert msg == ("no display: the interactive viewer needs one; use `thrower render` to write "
                   "a video instead")


def test_viewer_failing_to_open_is_an_input_error(model, monkeypatch):
    monkeypatch.setenv("DISPLAY", ":12345")
    monkeypatch.setattr(viewer.sys, "platform", "linux")

    def fail(*args, **kwargs):
        raise RuntimeError("could not initialize GLFW\nmore detail")

    import mujoco.viewer

    monkeypatch.setattr(mujoco.viewer, "launch_passive", fail)
    with pytest.raises(InputError) as err:
        viewer.play(model, np.zeros((3, 1)), 0.01, prog="spinbot")
    msg = str(err.value)
    assert "\n" not in msg and msg.startswith("no display") and "`spinbot render`" in msg


def test_play_shows_the_frames_on_the_viewer(model, monkeypatch):
    """play() with the window replaced by a fake: the viewer's data holds the frames."""
    monkeypatch.setenv("DISPLAY", ":0")
    monkeypatch.setattr(viewer.sys, "platform", "linux")
    seen = []

    class Handle(FakeHandle):
        def __init__(self, data):
            super().__init__(syncs=3)
            self.data, self.closed = data, False

        def sync(self):
            seen.append(float(self.data.qpos[0]))
            super().sync()

        def close(self):
            self.closed = True

    handles = []
    monkeypatch.setattr(viewer, "_open",
                        lambda m, d, prog: handles.append(Handle(d)) or handles[-1])
    qpos = np.array([[0.0], [0.5], [1.0]])
    viewer.play(model, qpos, 1e-4, loop=False)
    assert seen[0] == 0.0 and set(seen) <= {0.0, 0.5, 1.0}
    assert handles[0].closed


@pytest.mark.parametrize("qpos, dt, match", [
    (np.zeros((3, 2)), 0.01, r"shape \(n_frames, 1\)"),
    (np.zeros((0, 1)), 0.01, r"shape"),
    (np.full((3, 1), np.nan), 0.01, "NaN"),
    (np.zeros((3, 1)), 0.0, "positive"),
])
def test_bad_frames(model, qpos, dt, match):
    with pytest.raises(InputError, match=match):
        viewer.play(model, qpos, dt)


def test_robokit_viewer_imports_no_domain(loaded_after):
    names = ("spinbot", "thrower", "gridworld", "robolearn", "mujoco")
    assert loaded_after("import robokit.viewer", names) == []


@pytest.mark.parametrize("gl_value", ["bogus", "egl"])
def test_view_without_display_is_one_line_whatever_mujoco_gl(gl_value):
    """`MUJOCO_GL=bogus thrower view` on a machine without a display: status 2 and one line
    (an invalid MUJOCO_GL is set aside silently; the viewer's reason is the missing display)."""
    import os
    import subprocess
    import sys

    env = {k: v for k, v in os.environ.items() if k not in ("DISPLAY", "WAYLAND_DISPLAY")}
    env["MUJOCO_GL"] = gl_value
    out = subprocess.run([sys.executable, "-m", "thrower", "view"], capture_output=True,
                         text=True, env=env, timeout=300)
    assert out.returncode == 2
    lines = out.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("thrower: error: no display"), out.stderr
