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
#: the TimeLimit each id is registered with (the thrower's episodes end themselves, terminal)
TIME_LIMITS = {"robolearn/ThrowerTorque-v0": None, "robolearn/ThrowerEpisodic-v0": None,
               "robolearn/SpinbotTracking-v0": 1000}


def test_registered_ids_cover_the_suite():
    assert set(robolearn.GYM_ENVS) == set(IDS)
    assert {(d, t) for d, t, _ in IDS.values()} == set(suite.ALL_TASKS)
    for env_id, steps in TIME_LIMITS.items():
        assert gym.spec(env_id).max_episode_steps == steps


@pytest.mark.parametrize("env_id", sorted(IDS))
def test_check_env_on_gym_make_passes(env_id):
    """Gymnasium's checker on what users pass it, ``gym.make(id)`` (wrappers included): the
    only warning is the checker's own note that it prefers the unwrapped environment."""
    env = gym.make(env_id)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        check_env(env)
    assert all("unwrapped" in str(w.message) for w in caught), [str(w.message) for w in caught]
    env.close()


@pytest.mark.parametrize("env_id", sorted(IDS))
def test_spaces_are_float32_and_observations_finite(env_id):
    env = gym.make(env_id)
    assert env.action_space.dtype == np.float32 and env.observation_space.dtype == np.float32
    obs, _ = env.reset(seed=0)
    assert obs.dtype == np.float32 and env.observation_space.contains(obs)
    obs, reward, *_ = env.step(env.action_space.high)  # the most violent action in the Box
    assert obs.dtype == np.float32 and np.all(np.isfinite(obs)) and np.isfinite(reward)


@pytest.mark.parametrize("env_id", sorted(IDS))
@pytest.mark.parametrize("bad, words", [("nan", "NaN or infinite"), ("shape", "must have shape"),
                                        ("text", "real numbers")])
def test_bad_actions_are_one_line_input_errors(env_id, bad, words):
    from robokit.errors import InputError

    env = gym.make(env_id).unwrapped
    env.reset(seed=0)
    n = env.action_space.shape[0]
    action = {"nan": np.full(n, np.nan), "shape": np.zeros(n + 1), "text": ["x"] * n}[bad]
    with pytest.raises(InputError, match=words) as exc:
        env.step(action)
    assert "\n" not in str(exc.value)


def test_reward_scale_scales_the_reward():
    a = gym.make("robolearn/ThrowerTorque-v0")
    b = gym.make("robolearn/ThrowerTorque-v0", reward_scale=1e-4)
    a.reset(seed=0)
    b.reset(seed=0)
    for _ in range(99):
        _, ra, terminated, _, _ = a.step(np.array([0.1, -0.2]))
        _, rb, *_ = b.step(np.array([0.1, -0.2]))
        assert rb == pytest.approx(1e-4 * ra, rel=1e-12)
    assert terminated
    from robokit.errors import InputError

    with pytest.raises(InputError, match="reward_scale"):
        gym.make("robolearn/ThrowerTorque-v0", reward_scale=0.0)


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
        for k, v in observation.items():  # float32 observations of the float64 suite's
            np.testing.assert_array_equal(flat[layout[k]], np.ravel(v).astype(np.float32))

    same(obs, ts.observation)
    rng = np.random.default_rng(0)
    n = 0
    while True:
        a = rng.uniform(-1, 1, env.action_space.shape).astype(np.float32)
        obs, reward, terminated, truncated, _ = env.step(a)
        ts = dm.step(a * limit)  # the Gymnasium action is a fraction of the actuator limit
        n += 1
        same(obs, ts.observation)
        assert reward == ts.reward
        assert (terminated or truncated) == ts.last()
        assert not (terminated and truncated)
        if ts.last():
            break
    assert n == steps
    # a throw ends in a true terminal state (discount 0); the Spinbot's 2 s limit truncates
    assert terminated == (domain == "thrower") == (ts.discount == 0.0)
    assert truncated == (domain == "spinbot")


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
        assert term and not trunc  # a true terminal state, no TimeLimit
        assert r1 == r
        np.testing.assert_array_equal(o1, o)


def test_si_actions_and_scale():
    env = gym.make("robolearn/SpinbotTracking-v0", si_actions=True)
    np.testing.assert_array_equal(env.action_space.high, [100, 50, 200])
    assert env.action_space.dtype == np.float32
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
