"""Smoke runs of the reinforcement-learning examples (a few hundred steps each, no learning
asserted: the measured training results are tabled in docs/environments.md)."""

import runpy
from pathlib import Path

import numpy as np
import pytest

EXAMPLES = Path(__file__).resolve().parents[1] / "examples"


@pytest.fixture(scope="module")
def sb3_train():
    return runpy.run_path(str(EXAMPLES / "sb3_train.py"))


@pytest.mark.slow
@pytest.mark.parametrize("env, algo", [("thrower-torque", "ppo"), ("thrower-torque", "sac"),
                                       ("thrower-episodic", "ppo"), ("spinbot", "ppo"),
                                       ("spinbot", "sac")])
def test_sb3_example_smoke_run(sb3_train, env, algo):
    small = {"ppo": {"n_steps": 64, "batch_size": 32, "n_epochs": 1},
             "sac": {"learning_starts": 50, "batch_size": 32}}[algo]
    row = sb3_train["train"](env, algo, steps=200, eval_episodes=1, **small)
    assert row["agent_steps"] == 200 and row["env_steps_per_s"] > 0
    for key in ("zero_action_return", "untrained_return", "trained_return"):
        assert np.isfinite(row[key])


def test_sb3_example_settings_cover_every_environment(sb3_train):
    names = {name for name, _ in sb3_train["SETTINGS"]}
    assert names == set(sb3_train["ENVS"])
    assert set(sb3_train["DEFAULT_STEPS"]) == set(sb3_train["SETTINGS"])
