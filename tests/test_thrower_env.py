"""thrower.env: the environments share the task's model; time_limit and bad keywords."""

import numpy as np
import pytest

from robokit.errors import InputError
from thrower import ThrowTask
from thrower import env as tenv


def test_episodic_shares_the_tasks_compiled_model():
    task = ThrowTask(threads=1)
    env = tenv.episodic(task=task)
    assert env.physics.model.ptr is task.model
    env.reset()
    theta = np.linspace(-50, 50, 10)
    ts = env.step(theta)
    assert ts.reward == task.rewards(theta[None])[0]
    np.testing.assert_array_equal(ts.observation["ball_position"],
                                  task.rollout(theta).ball_final[0])
    np.testing.assert_array_equal(ts.observation["target"], task.target)


def test_episodic_default_task_and_time_limit():
    env = tenv.episodic(environment_kwargs={"time_limit": 3 * 0.0025})
    env.reset()
    steps = 0
    ts = env.reset()
    while not ts.last():
        ts = env.step(np.zeros(10))
        steps += 1
    assert steps == 3  # three throws per episode


@pytest.mark.parametrize("limit", [0.2, 0.6])
def test_torque_time_limit_sets_the_episode_and_its_final_reward(limit):
    env = tenv.torque(environment_kwargs={"time_limit": limit})
    ts = env.reset()
    rewards = []
    while not ts.last():
        ts = env.step(np.array([10.0, -5.0]))
        rewards.append(ts.reward)
    assert len(rewards) == round(limit / 0.01)
    effort = -1e-4 * 125.0
    np.testing.assert_allclose(rewards[:-1], effort)  # effort only, until the last step
    d = ts.observation["ball_position"] - np.array([2.0, 1.0])
    np.testing.assert_allclose(rewards[-1], effort - 1e4 * d @ d, rtol=1e-12)
    assert ts.observation["holding"][0] == (1.0 if limit < 0.5 else 0.0)


@pytest.mark.parametrize("kwargs,words", [
    ({"time_limit": -1.0}, ["time_limit", "> 0"]),
    ({"time_limit": "1"}, ["time_limit"]),
    ({"time_limt": 1.0}, ["unknown environment_kwargs", "'time_limt'", "time_limit"]),
])
@pytest.mark.parametrize("make", [tenv.torque, tenv.episodic])
def test_bad_environment_kwargs(make, kwargs, words):
    with pytest.raises(InputError) as exc:
        make(environment_kwargs=kwargs)
    assert all(w in str(exc.value) for w in words), str(exc.value)


def test_torque_env_runs_on_the_models_timestep():
    env = tenv.torque()
    task = ThrowTask()
    assert env.physics.model.opt.timestep == task.params.timestep
    assert env.physics.model.nu == 2 and np.all(env.physics.model.actuator_biasprm == 0)
    np.testing.assert_array_equal(env.action_spec().maximum, [tenv.TORQUE_LIMIT] * 2)
