"""gridworld.config: validation lives here; the command line is generated from it."""

import math
from pathlib import Path

import pytest

from gridworld.config import (
    BenchConfig,
    HorizonConfig,
    ModelConfig,
    OutputConfig,
    PlotConfig,
    SolveConfig,
    parse_reward,
)
from robokit.config import to_dict
from robokit.errors import InputError


def test_defaults_and_records():
    assert SolveConfig(horizon=15).shown_step == 15
    assert SolveConfig(horizon=15, steps_left=3).shown_step == 3
    assert SolveConfig(gamma=0.8).label == "gamma=0.8, value"
    m = ModelConfig(map="m.txt", rewards=[("C", -500)])
    assert m.map == Path("m.txt") and m.rewards == (("C", -500),) and m.noise is None
    assert ModelConfig(stochastic=True).noise.intended == 0.7
    d = to_dict(SolveConfig(gamma=0.5))
    assert set(d) == {"horizon", "gamma", "method", "tol", "max_iter", "sweeps", "seed",
                      "steps_left", "tie_tol"}
    assert parse_reward("C=-500") == ("C", -500.0)


@pytest.mark.parametrize("cls,kwargs,msg", [
    (SolveConfig, {}, "exactly one"),
    (SolveConfig, {"horizon": 3, "gamma": 0.5}, "exactly one"),
    (SolveConfig, {"horizon": 0}, "--horizon"),
    (SolveConfig, {"horizon": True}, "--horizon"),
    (SolveConfig, {"horizon": 3, "method": "policy"}, "discounted"),
    (SolveConfig, {"horizon": 3, "steps_left": 4}, "--steps-left"),
    (SolveConfig, {"gamma": 0.5, "steps_left": 1}, "--steps-left is for finite"),
    (SolveConfig, {"gamma": 1.0}, "--gamma"),
    (SolveConfig, {"gamma": math.nan}, "--gamma"),
    (SolveConfig, {"gamma": "0.5"}, "--gamma"),
    (SolveConfig, {"gamma": 0.5, "method": "magic"}, "--method"),
    (SolveConfig, {"gamma": 0.5, "tol": -1.0}, "--tol"),
    (SolveConfig, {"gamma": 0.5, "tol": math.inf}, "--tol"),
    (SolveConfig, {"gamma": 0.5, "max_iter": 0}, "--max-iter"),
    (SolveConfig, {"gamma": 0.5, "sweeps": -5}, "--sweeps"),
    (SolveConfig, {"gamma": 0.5, "seed": -1}, "--seed"),
    (SolveConfig, {"gamma": 0.5, "seed": 1.5}, "--seed"),
    (SolveConfig, {"gamma": 0.5, "tie_tol": -1e-9}, "--tie-tol"),
    (SolveConfig, {"gamma": 0.5, "tie_tol": math.nan}, "--tie-tol"),
    (SolveConfig, {"gamma": 0.5, "tie_tol": 1.0}, "--tie-tol"),
    (ModelConfig, {"p_stay": 0.3}, "sum to 1"),
    (ModelConfig, {"p_intended": math.nan}, "--p-intended must be a finite number in"),
    (ModelConfig, {"rewards": [("X", 1.0)]}, "unknown symbol 'X'"),
    (ModelConfig, {"rewards": [("T", math.inf)]}, "finite"),
    (ModelConfig, {"rewards": [("T",)]}, "SYMBOL, VALUE"),
    (ModelConfig, {"stochastic": "yes"}, "True or False"),
    (ModelConfig, {"map": 3}, "path"),
    (HorizonConfig, {"state": (1,)}, "ROW,COL"),
    (HorizonConfig, {"max_horizon": 0}, "--max-horizon"),
    (BenchConfig, {"repeats": 0}, "--repeats"),
    (BenchConfig, {"size": -1}, "--size"),
    (BenchConfig, {"seed": -1}, "--seed"),
    (OutputConfig, {"out": Path("x.txt")}, ".npz or .json"),
    (PlotConfig, {}, "--out DIR"),
])
def test_values_that_cannot_work_are_refused(cls, kwargs, msg):
    with pytest.raises(InputError, match=msg.replace("(", r"\(").replace(")", r"\)")):
        cls(**kwargs)
