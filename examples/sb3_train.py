"""Train Stable-Baselines3 PPO or SAC on the robolearn Gymnasium environments, with settings
that beat the zero-action policy (the `rl` extra: pip install 'hw5-robot-learning[rl]').

    python examples/sb3_train.py --env thrower-torque --algo ppo --steps 30000
    python examples/sb3_train.py --env all --json results.json      # the docs' table

What the settings do (see SETTINGS; docs/environments.md has the measured table):

* ``reward_scale``: the thrower's returns are the course's R, of size 1e5 to 1e7; x 1e-4
  brings them to 1 to 1e3, where default learning rates work.
* ``VecNormalize``: running normalization of observations (SI units from 0.01 to tens of
  rad/s) and of rewards (by the running std of the discounted return: its ``gamma`` must be
  the algorithm's). Keep its statistics with the model (``venv.save``); evaluate with
  ``training=False, norm_reward=False``.
* ``action_repeat`` (Spinbot): one action held for k steps of 500 Hz control (k = 10:
  50 Hz decisions), rewards summed: a 2 s episode is 100 decisions instead of 1000.
* ``log_std_init``: the initial exploration noise, in units of the action Box (1.0 = the
  actuator limit): small for the episodic thrower, whose action 1.0 is a DMP weight of 3000.

Each run prints one JSON line: the mean return (the environment's own, unscaled reward,
deterministic policy, ``--eval-episodes`` episodes) of the zero action, of the untrained and
of the trained policy, the training steps and their rate.
"""

from __future__ import annotations

import argparse
import json
import time

import gymnasium as gym
import numpy as np

import robolearn  # noqa: F401  (registers robolearn/...)

ENVS = {"thrower-torque": "robolearn/ThrowerTorque-v0",
        "thrower-episodic": "robolearn/ThrowerEpisodic-v0",
        "spinbot": "robolearn/SpinbotTracking-v0"}

#: (env, algo) -> settings: make kwargs, action repeat, VecNormalize, algorithm kwargs
SETTINGS = {
    ("thrower-torque", "ppo"): dict(make={"reward_scale": 1e-4}, repeat=1, normalize=True,
                                    algo={"n_steps": 1024, "batch_size": 256, "gamma": 0.99,
                                          "policy_kwargs": {"log_std_init": -1.0}}),
    ("thrower-torque", "sac"): dict(make={"reward_scale": 1e-4}, repeat=1, normalize=True,
                                    algo={"learning_starts": 1000, "gamma": 0.99}),
    ("thrower-episodic", "ppo"): dict(make={"reward_scale": 1e-4}, repeat=1, normalize=True,
                                      algo={"n_steps": 256, "batch_size": 64, "gamma": 0.99,
                                            "policy_kwargs": {"log_std_init": -3.0}}),
    ("spinbot", "ppo"): dict(make={}, repeat=10, normalize=True,
                             algo={"n_steps": 1024, "batch_size": 256, "gamma": 0.98,
                                   "policy_kwargs": {"log_std_init": -1.5}}),
    ("spinbot", "sac"): dict(make={}, repeat=10, normalize=True,
                             algo={"learning_starts": 500, "gamma": 0.98}),
}


class ActionRepeat(gym.Wrapper):
    """Hold each action for ``k`` environment steps; the rewards are summed."""

    def __init__(self, env: gym.Env, k: int):
        super().__init__(env)
        self.k = int(k)

    def step(self, action):
        total = 0.0
        for _ in range(self.k):
            obs, reward, terminated, truncated, info = self.env.step(action)
            total += float(reward)
            if terminated or truncated:
                break
        return obs, total, terminated, truncated, info


def make_env(name: str, algo: str, seed: int = 0, n_envs: int = 1):
    """The training VecEnv for (name, algo): its settings' wrappers and VecNormalize."""
    from stable_baselines3.common.env_util import make_vec_env
    from stable_baselines3.common.vec_env import VecNormalize

    s = SETTINGS[(name, algo)]

    def wrap(env):
        return ActionRepeat(env, s["repeat"]) if s["repeat"] > 1 else env

    venv = make_vec_env(ENVS[name], n_envs=n_envs, seed=seed, env_kwargs=s["make"],
                        wrapper_class=wrap)
    if s["normalize"]:
        venv = VecNormalize(venv, norm_obs=True, norm_reward=True,
                            gamma=s["algo"].get("gamma", 0.99))
    return venv


def evaluate(name: str, policy, episodes: int, seed: int = 1000) -> float:
    """Mean return over ``episodes`` of the environment's own reward (unscaled, no repeat).
    ``policy(obs) -> action`` in the Gymnasium action Box."""
    env = gym.make(ENVS[name])
    total = 0.0
    for i in range(episodes):
        obs, _ = env.reset(seed=seed + i)
        done = False
        while not done:
            obs, reward, terminated, truncated, _ = env.step(policy(obs))
            total += float(reward)
            done = terminated or truncated
    env.close()
    return total / episodes


def model_policy(model, venv, repeat: int):
    """The trained model as a policy on raw observations (VecNormalize's statistics, frozen;
    each action held ``repeat`` steps as in training)."""
    from stable_baselines3.common.vec_env import VecNormalize

    state = {"left": 0, "action": None}

    def policy(obs):
        if state["left"] == 0:
            o = obs[None]
            if isinstance(venv, VecNormalize):
                o = venv.normalize_obs(o)
            state["action"] = model.predict(o, deterministic=True)[0][0]
            state["left"] = repeat
        state["left"] -= 1
        return state["action"]

    return policy


def train(name: str, algo: str, steps: int, seed: int = 0, eval_episodes: int = 5,
          **overrides) -> dict:
    """Train ``algo`` on ``name`` for ``steps`` environment steps of the training VecEnv (one
    step = ``repeat`` environment steps); returns the JSON row."""
    import torch
    from stable_baselines3 import PPO, SAC

    torch.set_num_threads(1)
    s = SETTINGS[(name, algo)]
    venv = make_env(name, algo, seed)
    cls = {"ppo": PPO, "sac": SAC}[algo]
    kwargs = {**s["algo"], **overrides}
    model = cls("MlpPolicy", venv, seed=seed, verbose=0, device="cpu", **kwargs)
    zero = evaluate(name, lambda o: np.zeros(venv.action_space.shape, np.float32), eval_episodes)
    before = evaluate(name, model_policy(model, venv, s["repeat"]), eval_episodes)
    t0 = time.perf_counter()
    model.learn(total_timesteps=steps)
    seconds = time.perf_counter() - t0
    if hasattr(venv, "training"):
        venv.training = False
    after = evaluate(name, model_policy(model, venv, s["repeat"]), eval_episodes)
    env_steps = steps * s["repeat"]
    return {"env": ENVS[name], "algo": algo, "seed": seed, "zero_action_return": zero,
            "untrained_return": before, "trained_return": after, "agent_steps": steps,
            "env_steps": env_steps, "train_seconds": seconds,
            "env_steps_per_s": env_steps / seconds, "eval_episodes": eval_episodes}


DEFAULT_STEPS = {("thrower-torque", "ppo"): 50_000, ("thrower-torque", "sac"): 10_000,
                 ("thrower-episodic", "ppo"): 3_000, ("spinbot", "ppo"): 20_000,
                 ("spinbot", "sac"): 5_000}


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0],
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--env", choices=[*ENVS, "all"], default="thrower-torque")
    p.add_argument("--algo", choices=["ppo", "sac", "all"], default="all",
                   help="the algorithm (all: those SETTINGS has for the env)")
    p.add_argument("--steps", type=int, default=None,
                   help="agent steps (default: DEFAULT_STEPS per env and algorithm)")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--eval-episodes", type=int, default=5)
    p.add_argument("--json", help="also write the rows to this JSON file")
    args = p.parse_args(argv)
    rows = []
    for name, algo in SETTINGS:
        if args.env not in ("all", name) or args.algo not in ("all", algo):
            continue
        steps = args.steps or DEFAULT_STEPS[(name, algo)]
        row = train(name, algo, steps, args.seed, args.eval_episodes)
        print(json.dumps(row), flush=True)
        rows.append(row)
    if args.json:
        with open(args.json, "w") as f:
            json.dump(rows, f, indent=1)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
