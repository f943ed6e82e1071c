"""The dm_env suite (robolearn.suite): every task through dm_env's conformance mixin and an
episode in its specs; then task-specific truths (rewards, determinism, rendering)."""

import unittest

import numpy as np
import pytest
from dm_env import test_utils

from robolearn import suite


def _conformance_case(domain, task):
    class Case(test_utils.EnvironmentTestMixin, unittest.TestCase):
        def make_object_under_test(self):
            return suite.load(domain, task, task_kwargs={"random": 0})

    Case.__name__ = f"{domain}_{task}"
    return Case


@pytest.mark.parametrize("domain, task", suite.ALL_TASKS)
def test_task_passes_dm_env_conformance_and_steps_in_spec(domain, task):
    """Every task of the suite: dm_env's own test mixin, then an episode of random actions in
    the action spec whose observations match the observation spec, and the same seed giving
    the same episode."""
    cases = unittest.defaultTestLoader.loadTestsFromTestCase(_conformance_case(domain, task))
    result = unittest.TestResult()
    cases.run(result)
    assert result.testsRun > 0 and result.wasSuccessful(), result.failures + result.errors

    def episode(seed):
        env = suite.load(domain, task, task_kwargs={"random": seed})
        spec, obs_spec = env.action_spec(), env.observation_spec()
        rng = np.random.default_rng(seed)
        ts, out = env.reset(), []
        while True:
            for k, s in obs_spec.items():
                s.validate(ts.observation[k])
                assert np.all(np.isfinite(ts.observation[k]))
            out.append(np.concatenate([np.ravel(v) for v in ts.observation.values()]))
            if ts.last():
                return np.array(out)
            low = np.broadcast_to(spec.minimum, spec.shape)
            high = np.broadcast_to(spec.maximum, spec.shape)
            ts = env.step(rng.uniform(low, high) * 0.1)
            assert np.isfinite(ts.reward)

    np.testing.assert_array_equal(episode(5), episode(5))


def test_specs_have_exact_dtypes_and_bounds():
    env = suite.load("spinbot", "tracking")
    a = env.action_spec()
    assert a.dtype == np.float64 and a.shape == (3,)
    np.testing.assert_allclose(a.maximum, [100, 50, 200])
    obs = env.observation_spec()
    assert set(obs) == {"position", "velocity", "reference", "reference_velocity"}
    assert all(s.dtype == np.float64 for s in obs.values())
    ep = suite.load("thrower", "episodic").action_spec()
    assert ep.shape == (10,) and ep.minimum.min() == -3000


def test_same_seed_same_episode():
    def run(seed):
        env = suite.load("spinbot", "tracking", task_kwargs={"random": seed})
        ts = env.reset()
        obs = [ts.observation["reference"]]
        for _ in range(20):
            ts = env.step(np.array([24.5, 0.0, 0.0]))
            obs.append(ts.observation["position"])
        return np.array(obs)
    np.testing.assert_array_equal(run(3), run(3))
    assert not np.array_equal(run(3), run(4))


def test_episodic_reward_is_the_task_reward():
    from thrower import ThrowTask

    env = suite.load("thrower", "episodic")
    env.reset()
    theta = np.linspace(-50, 50, 10)
    ts = env.step(theta)
    assert ts.last()
    assert ts.reward == ThrowTask().rewards(theta[None])[0]
    np.testing.assert_allclose(ts.observation["ball_position"],
                               ThrowTask().rollout(theta[None]).ball_final[0])


def test_torque_episode_return_matches_course_reward_structure():
    env = suite.load("thrower", "torque")
    ts = env.reset()
    total, steps = 0.0, 0
    while not ts.last():
        ts = env.step(np.array([10.0, -5.0]))
        total += ts.reward
        steps += 1
    assert steps == 99
    d = ts.observation["ball_position"] - np.array([2.0, 1.0])
    assert total == np.float64(total)
    np.testing.assert_allclose(total, -1e4 * d @ d - 1e-4 * 99 * 125.0, rtol=1e-9)
    assert ts.observation["holding"][0] == 0.0


def test_tracking_reward_rewards_tracking():
    env = suite.load("spinbot", "tracking", task_kwargs={"random": 1})
    env.reset()
    assert env.task.get_reward(env.physics) > 0.99  # starts on the reference


def test_physics_render_headless():
    env = suite.load("thrower", "torque")
    env.reset()
    img = env.physics.render(height=240, width=320, camera_id="side")
    assert img.shape == (240, 320, 3) and img.std() > 5


def test_unknown_names():
    from robokit.errors import InputError

    with pytest.raises(InputError, match="choose one of"):
        suite.load("cartpole", "swingup")
    with pytest.raises(InputError, match="choose one of"):
        suite.load("thrower", "juggle")


def test_docs_example_runs():
    import runpy
    from pathlib import Path

    ns = runpy.run_path(str(Path(__file__).resolve().parents[1] / "examples" / "env_loop.py"))
    assert ns["track"]() > 900  # a PD policy tracks the reference
    assert ns["random_search"](episodes=5) > -2.2e5  # better than dropping the ball
