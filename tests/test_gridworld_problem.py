"""gridworld.problem: the dispatcher from configs to solvers, and what it refuses up front."""

import numpy as np
import pytest

from gridworld import maps, problem, solvers
from gridworld import mdp as M
from gridworld.config import HorizonConfig, ModelConfig, SolveConfig
from robokit.errors import InputError


@pytest.mark.parametrize("method", ["value", "policy", "policy-iterative"])
def test_discounted_methods_agree(method):
    sol = problem.solve(ModelConfig(stochastic=True), SolveConfig(gamma=0.8, method=method))
    ref = solvers.value_iteration(M.build(maps.load_map(None), noise=M.Noise()), 0.8)
    assert sol.values.shape == sol.policy.shape == (9, 10) and sol.converged
    np.testing.assert_allclose(sol.values.ravel(), ref.values, rtol=1e-7, atol=1e-4)
    np.testing.assert_array_equal(sol.policy.ravel(), ref.policy)


def test_finite_horizon_and_steps_left():
    model = ModelConfig()
    m = problem.build_mdp(model)
    full = solvers.finite_horizon(m, 15)
    for k in (15, 4):
        sol = problem.solve(model, SolveConfig(horizon=15, steps_left=k), m=m)
        assert sol.steps_left == k
        np.testing.assert_array_equal(sol.values.ravel(), full.at(k)[0])
        np.testing.assert_array_equal(sol.policy.ravel(), full.at(k)[1])
    assert sol.ties.shape[1] == 2 and (sol.ties >= 1).all()


def test_reward_overrides_reach_the_mdp():
    sol = problem.solve(ModelConfig(rewards=(("T", 10.0), ("D", -1.0))), SolveConfig(horizon=1))
    np.testing.assert_array_equal(sol.values[sol.grid == "T"], 10.0)
    np.testing.assert_array_equal(sol.values[sol.grid == "D"], -1.0)
    np.testing.assert_array_equal(sol.values[sol.grid == "C"], -3000.0)


@pytest.mark.parametrize("rewards,cfg", [
    ((("T", 1e308),), SolveConfig(horizon=15)),
    ((("O", -1e299),), SolveConfig(gamma=0.999)),
])
def test_values_that_would_overflow_are_refused(rewards, cfg):
    with pytest.raises(InputError, match="largest reward magnitude"):
        problem.solve(ModelConfig(rewards=rewards), cfg)


def test_wrong_types_are_refused():
    with pytest.raises(InputError, match="ModelConfig and a SolveConfig"):
        problem.solve({"stochastic": True}, SolveConfig(horizon=3))


def test_horizon_sweep():
    res = problem.horizon_sweep(ModelConfig(), HorizonConfig(state=(9, 4)))
    assert res["symbol"] == "D" and res["changes_at"] == [11]
    with pytest.raises(InputError, match="outside the 9 x 10 map"):
        problem.horizon_sweep(ModelConfig(), HorizonConfig(state=(10, 1)))
