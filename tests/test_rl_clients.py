"""Third-party clients of the environments, used the way their docs say: Shimmy's dm_env
wrapper under Gymnasium's checker, Stable-Baselines3's checker, headless rendering without
MUJOCO_GL, and recording a throw."""

import os
import subprocess
import sys
import warnings

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import robolearn
from robolearn import suite


@pytest.mark.parametrize("domain, task", suite.ALL_TASKS)
def test_shimmy_wrapper_of_every_suite_task_passes_check_env_and_agrees(domain, task):
    """Shimmy's DmControlCompatibilityV0 reads the same terminal convention as the project's
    adapter: a throw is terminated (discount 0), the Spinbot's time limit truncated."""
    from shimmy import DmControlCompatibilityV0

    env = DmControlCompatibilityV0(suite.load(domain, task, task_kwargs={"random": 0}))
    check_env(env)
    env.reset(seed=0)
    spec = env._env.action_spec()
    terminated = truncated = False
    steps = 0
    while not (terminated or truncated):
        _, reward, terminated, truncated, _ = env.step(np.zeros(spec.shape))
        assert np.isfinite(reward)
        steps += 1
    assert (terminated, truncated) == ((True, False) if domain == "thrower" else (False, True))


@pytest.mark.parametrize("env_id", sorted(robolearn.GYM_ENVS))
def test_sb3_check_env_passes_without_warnings(env_id):
    from stable_baselines3.common.env_checker import check_env as sb3_check_env

    env = gym.make(env_id)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        sb3_check_env(env)
    assert [str(w.message) for w in caught] == []


def _bare_env() -> dict:
    env = {k: v for k, v in os.environ.items()
           if k not in ("MUJOCO_GL", "PYOPENGL_PLATFORM", "DISPLAY", "WAYLAND_DISPLAY")}
    return env


@pytest.mark.render
@pytest.mark.parametrize("code", [
    # the suite alone, as the docs show it
    "from robolearn import suite; import os; e = suite.load('thrower', 'torque'); e.reset();"
    "assert 'MUJOCO_GL' not in os.environ;"  # importing and stepping change nothing
    "i = e.physics.render(height=48, width=64, camera_id='side'); print(i.shape, i.std() > 5)",
    # the Gymnasium environment through gym.make's module form
    "import gymnasium as gym; e = gym.make('robolearn:robolearn/SpinbotTracking-v0',"
    "render_mode='rgb_array', width=64, height=48); e.reset(seed=0);"
    "i = e.render(); print(i.shape, i.std() > 5)",
])
def test_headless_rendering_without_mujoco_gl(code):
    """No MUJOCO_GL, no display: the backend is chosen when rendering starts (EGL on Mesa's
    software renderer here), and nothing of GLFW or absl reaches stderr."""
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         env=_bare_env(), timeout=300)
    assert out.returncode == 0, out.stderr
    assert out.stdout.strip() == "(48, 64, 3) True"
    assert out.stderr == ""


def test_stepping_with_nan_keeps_stderr_clean():
    code = ("import numpy as np; from robolearn import suite\n"
            "for d, t, n in (('thrower', 'torque', 2), ('spinbot', 'tracking', 3)):\n"
            "    e = suite.load(d, t); e.reset()\n"
            "    try:\n"
            "        e.step(np.full(n, np.nan))\n"
            "    except ValueError as exc:\n"
            "        print(type(exc).__name__)\n")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         env=_bare_env(), timeout=300)
    assert out.stdout.split() == ["InputError", "InputError"] and out.stderr == "", out.stderr


def test_suite_load_refuses_a_bad_seed():
    from robokit.errors import InputError

    for bad in ("x", -1, 1.5, True):
        with pytest.raises(InputError, match="random"):
            suite.load("thrower", "torque", task_kwargs={"random": bad})
    with pytest.raises(InputError, match="unknown task_kwargs"):
        suite.load("spinbot", "tracking", task_kwargs={"seed": 1})
    with pytest.raises(InputError, match="dict"):
        suite.load("spinbot", "tracking", task_kwargs=3)
    suite.load("spinbot", "tracking", task_kwargs={"random": np.random.RandomState(1)})


@pytest.mark.render
def test_episodic_rgb_array_list_returns_the_throw_at_render_fps():
    """Recording a throw: with render_mode='rgb_array_list', render() after the step returns
    the throw's frames; at metadata['render_fps'] they last as long as the throw (0.99 s)."""
    env = gym.make("robolearn/ThrowerEpisodic-v0", render_mode="rgb_array_list", width=96,
                   height=64, si_actions=True)
    env.reset(seed=0)
    assert len(env.render()) == 1  # the arm at rest after the reset
    theta = np.array([0, 0, 0, 0, -400, -400, -200, 0, 0, 0.0])
    env.step(theta)
    frames = env.render()
    fps = env.metadata["render_fps"]
    throw = env.unwrapped.dm_env.task.last_throw
    assert len(frames) / fps == pytest.approx(throw.time[0, -1], abs=1.0 / fps)
    assert all(f.shape == (64, 96, 3) for f in frames)
    assert np.abs(frames[0].astype(int) - frames[-1].astype(int)).mean() > 0.1  # it moves
    assert env.render() == []  # taken
    single = gym.make("robolearn/ThrowerEpisodic-v0", render_mode="rgb_array", width=96,
                      height=64, si_actions=True)
    single.reset(seed=0)
    single.step(theta)
    last = single.render().astype(int)  # the state after the throw: its last frame
    assert np.abs(last - frames[-1]).mean() < np.abs(last - frames[0]).mean()
