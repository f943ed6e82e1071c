"""thrower.env: the environments share the task's model; terminal ends, divergence, action
checks, time_limit and bad keywords."""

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


def test_episodic_throw_is_a_true_terminal_step():
    env = tenv.episodic()
    ts = env.reset()
    ts = env.step(np.zeros(10))
    assert ts.last() and ts.discount == 0.0  # one throw, then the episode is over
    assert env.task.last_throw.state_qpos.shape[:2] == (1, 100)  # the throw's frames
    with pytest.raises(InputError, match="time_limit does not apply"):
        tenv.episodic(environment_kwargs={"time_limit": 3 * 0.0025})


def test_torque_last_step_is_terminal():
    env = tenv.torque()
    ts, steps = env.reset(), 0
    while not ts.last():
        assert ts.first() or ts.discount == 1.0
        ts = env.step(np.zeros(2))
        steps += 1
    assert steps == 99 and ts.discount == 0.0


@pytest.mark.parametrize("kind", ["uniform", "bang-bang"])
def test_in_bounds_torques_never_raise_and_stay_finite(kind):
    """Actions anywhere in the action spec: no exception, finite rewards and observations
    (at the old 500 N m limit, 9 of 40 bang-bang episodes raised PhysicsError)."""
    env = tenv.torque()
    rng = np.random.default_rng(0)
    lim = tenv.TORQUE_LIMIT
    diverged = 0
    for _ in range(10):
        ts = env.reset()
        while not ts.last():
            a = rng.uniform(-lim, lim, 2) if kind == "uniform" else rng.choice([-lim, lim], 2)
            ts = env.step(a)
            assert np.isfinite(ts.reward)
            assert all(np.all(np.isfinite(v)) for v in ts.observation.values())
        diverged += ts.reward == tenv.DIVERGED_PENALTY
    assert diverged == 0  # 150 N m keeps the simulation stable


def test_divergence_ends_the_episode_with_the_penalty(capfd):
    """A simulation that blows up (forced here by a huge torque limit and a long timestep)
    ends as terminal with DIVERGED_PENALTY and the last finite observation, and MuJoCo's
    warning text stays off the terminal."""
    env = tenv.torque()
    m = env.physics.model
    m.actuator_ctrlrange[:] = [[-1e9, 1e9]] * 2
    m.opt.timestep = 0.01
    ts = env.reset()
    limit = tenv.TORQUE_LIMIT
    try:
        tenv.TORQUE_LIMIT = 1e9
        while not ts.last():
            ts = env.step(np.array([1e9, -1e9]))
    finally:
        tenv.TORQUE_LIMIT = limit
    assert ts.discount == 0.0 and ts.reward == tenv.DIVERGED_PENALTY
    assert all(np.all(np.isfinite(v)) for v in ts.observation.values())
    err = capfd.readouterr().err
    assert "WARNING" not in err and "mjWARN" not in err and "unstable" not in err.lower(), err


@pytest.mark.parametrize("make, n", [(tenv.torque, 2), (tenv.episodic, 10)])
@pytest.mark.parametrize("bad, words", [
    ("nan", "NaN or infinite"), ("inf", "NaN or infinite"), ("shape", "must have shape"),
    ("text", "real numbers"), ("none", "real numbers")])
def test_bad_actions_are_input_errors(make, n, bad, words):
    env = make()
    env.reset()
    action = {"nan": np.full(n, np.nan), "inf": np.full(n, np.inf), "shape": np.zeros(n + 1),
              "text": ["a"] * n, "none": None}[bad]
    with pytest.raises(InputError, match=words):
        env.step(action)
    assert issubclass(InputError, ValueError)


def test_out_of_range_torques_are_clipped_and_so_is_their_effort():
    env = tenv.torque()
    env.reset()
    ts = env.step(np.array([5e6, -1e300]))
    lim = tenv.TORQUE_LIMIT
    np.testing.assert_allclose(ts.reward, -1e-4 * 2 * lim**2)  # the applied torques' effort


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
