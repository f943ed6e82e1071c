"""Gymnasium environments (robolearn.gym): Gymnasium's own checker, vector environments,
seeding, rendering, and agreement with the dm_env suite they adapt."""

import subprocess
import sys
import warnings

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import robolearn
from robolearn import suite

IDS = {"robolearn/ThrowerTorque-v0": ("thrower", "torque", 99),
       "robolearn/ThrowerEpisodic-v0": ("thrower", "episodic", 1),
       "robolearn/SpinbotTracking-v0": ("spinbot", "tracking", 1000)}


def test_registered_ids_cover_the_suite():
    assert set(robolearn.GYM_ENVS) == set(IDS)
    assert {(d, t) for d, t, _ in IDS.values()} == set(suite.ALL_TASKS)
    for env_id, (_, _, steps) in IDS.items():
        assert gym.spec(env_id).max_episode_steps == steps


@pytest.mark.parametrize("env_id", sorted(IDS))
def test_check_env_passes_without_warnings(env_id):
    env = gym.make(env_id, render_mode="rgb_array")
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        check_env(env.unwrapped)  # the raw environment, as check_env asks
    assert [str(w.message) for w in caught] == []
    env.close()


@pytest.mark.parametrize("env_id", sorted(IDS))
def test_episode_matches_the_dm_env_episode(env_id):
    """The same actions give the same observations and rewards, exactly, and the episode
    ends at the same step."""
    domain, task, steps = IDS[env_id]
    env = gym.make(env_id)
    obs, info = env.reset(seed=7)
    dm = suite.load(domain, task, task_kwargs={"random": info["task_seed"]})
    ts = dm.reset()
    layout = env.unwrapped.observation_slices
    limit = np.broadcast_to(dm.action_spec().maximum, dm.action_spec().shape)

    def same(flat, observation):
        assert list(layout) == list(observation)
        for k, v in observation.items():
            np.testing.assert_array_equal(flat[layout[k]], np.ravel(v))

    same(obs, ts.observation)
    rng = np.random.default_rng(0)
    n = 0
    while True:
        a = rng.uniform(-1, 1, env.action_space.shape)
        obs, reward, terminated, truncated, _ = env.step(a)
        ts = dm.step(a * limit)  # the Gymnasium action is a fraction of the actuator limit
        n += 1
        same(obs, ts.observation)
        assert reward == ts.reward
        assert (terminated or truncated) == ts.last()
        if ts.last():
            break
    assert n == steps
    # the thrower's horizon is part of its task; the Spinbot's 2 s limit is a truncation
    assert terminated == (domain == "thrower")


def test_same_seed_same_episode():
    def episode(seed):
        env = gym.make("robolearn/SpinbotTracking-v0")
        obs, _ = env.reset(seed=seed)
        out = [obs]
        for _ in range(30):
            out.append(env.step(np.array([0.3, 0.0, -0.1]))[0])
        return np.array(out)

    np.testing.assert_array_equal(episode(3), episode(3))
    assert not np.array_equal(episode(3), episode(4))  # the seed draws the reference


def test_make_vec_sync_steps():
    envs = gym.make_vec("robolearn/ThrowerTorque-v0", num_envs=2, vectorization_mode="sync")
    obs, _ = envs.reset(seed=0)
    assert obs.shape == (2, 10)
    returns = np.zeros(2)
    for _ in range(99):
        obs, reward, terminated, truncated, _ = envs.step(np.array([[0.02, -0.01], [0.0, 0.0]]))
        returns += reward
    assert terminated.all()
    # with no torque the arm hangs, holds the ball till 0.5 s, and the ball misses the target
    assert returns[1] < returns[0] < 0
    envs.close()


def test_render_is_640x480_headless():
    env = gym.make("robolearn/ThrowerTorque-v0", render_mode="rgb_array")
    env.reset(seed=0)
    frame = env.render()
    assert frame.shape == (480, 640, 3) and frame.dtype == np.uint8 and frame.std() > 5
    env.close()


def test_episodic_batch_is_the_single_steps():
    env = gym.make("robolearn/ThrowerEpisodic-v0", si_actions=True)
    thetas = np.random.default_rng(1).normal(0, 300, (6, 10))
    thetas[5] = 3000.0  # a wild throw: the suite's score for it comes through too
    obs, rewards, terminated, truncated, _ = env.unwrapped.step(thetas)
    assert obs.shape == (6, 4) and rewards.shape == (6,) and terminated and not truncated
    for theta, o, r in zip(thetas, obs, rewards, strict=True):
        env.reset(seed=0)
        o1, r1, term, trunc, _ = env.step(theta)
        assert term  # (the TimeLimit wrapper also sets truncated at its one step)
        assert r1 == r
        np.testing.assert_array_equal(o1, o)


def test_si_actions_and_scale():
    env = gym.make("robolearn/SpinbotTracking-v0", si_actions=True)
    np.testing.assert_array_equal(env.action_space.high, [100, 50, 200])
    norm = gym.make("robolearn/SpinbotTracking-v0").unwrapped
    np.testing.assert_array_equal(norm.to_si([1, -1, 0.5]), [100, -50, 100])


def test_step_before_reset_and_bad_render_mode():
    from robokit.errors import InputError
    from robolearn.gym import ThrowerTorque

    env = ThrowerTorque()
    with pytest.raises(gym.error.ResetNeeded):
        env.step(np.zeros(2))
    with pytest.raises(InputError, match="render_mode"):
        ThrowerTorque(render_mode="human")


def test_module_form_and_cheap_import():
    """``gym.make("robolearn:robolearn/...")`` works without an import, and importing
    robolearn imports neither MuJoCo nor dm_control."""
    code = ("import sys, gymnasium as gym; env = gym.make('robolearn:robolearn/ThrowerTorque-v0');"
            "print(env.reset(seed=0)[0].shape)")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "(10,)"
    code = ("import sys, robolearn, gymnasium as gym; gym.spec('robolearn/SpinbotTracking-v0');"
            "print(sorted(m for m in ('mujoco', 'dm_control', 'robolearn.gym') if m in sys.modules))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "[]"


def test_cma_example_learns():
    import runpy
    from pathlib import Path

    ns = runpy.run_path(str(Path(__file__).resolve().parents[1] / "examples" / "cma_episodic.py"))
    best, theta = ns["train"](seed=1, generations=30)
    assert theta.shape == (10,)
    assert best > -1000  # a throw near the target (dropping the ball scores about -2.2e5)
