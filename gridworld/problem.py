"""One planning problem from its configurations: the dispatcher behind ``gridworld solve``.

    from gridworld.config import ModelConfig, SolveConfig
    from gridworld.problem import solve
    sol = solve(ModelConfig(stochastic=True), SolveConfig(horizon=15))
    sol.values, sol.policy          # (rows, cols) each

Everything that cannot work is refused before the work starts (InputError): values that would
overflow, and memory that this machine does not have.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field

import numpy as np

from gridworld import maps, mdp, solvers
from gridworld.config import HorizonConfig, ModelConfig, SolveConfig
from robokit.errors import InputError

TIE_RULE = "stay, then lowest ID (down, right, up, left)"
#: values must stay below this in magnitude (float64 overflows at 1.8e308; sums of a few terms
#: of this size stay finite)
VALUE_LIMIT = 1e300


@dataclass(frozen=True, eq=False)
class Solution:
    """The solved problem: values, greedy policy and ties per cell, and how it was obtained.

    ``values`` (rows, cols) float64, ``policy`` (rows, cols) int8 action IDs
    (:data:`gridworld.mdp.ACTIONS`), ``n_optimal`` (rows, cols) the number of optimal actions
    (> 1: a tie). Finite horizons: at ``steps_left``; ``panels`` maps further steps left to
    their policies (for figures). Discounted: ``iterations``, ``residual`` (the final Bellman
    residual), ``converged`` (False: stopped at the iteration cap, ``reason`` says why).
    """

    model: ModelConfig
    config: SolveConfig
    mdp: mdp.GridMDP
    values: np.ndarray
    policy: np.ndarray
    n_optimal: np.ndarray
    steps_left: int | None = None
    iterations: int | None = None
    residual: float | None = None
    converged: bool = True
    reason: str | None = None
    panels: dict[int, np.ndarray] = field(default_factory=dict)
    timings: dict[str, float] = field(default_factory=dict)
    #: finite horizons: steps left from which on the policy is stationary (the solver stopped
    #: there; later steps follow exactly: same policy, values + gain per step); None: no stop
    stationary_from: int | None = None

    @property
    def grid(self) -> np.ndarray:
        return self.mdp.grid

    @property
    def shape(self) -> tuple[int, int]:
        return self.mdp.shape

    @property
    def ties(self) -> np.ndarray:
        """(n, 2) the tied cells, ROW,COL counted from 1."""
        return np.argwhere(self.n_optimal > 1) + 1


def build_mdp(model: ModelConfig) -> mdp.GridMDP:
    """Load the map and build its MDP."""
    grid = maps.load_map(model.map)
    return mdp.build(grid, noise=model.noise, rewards=dict(model.rewards))


def check_values_fit(m: mdp.GridMDP, config: SolveConfig) -> None:
    """Refuse rewards whose values cannot be represented: |V| <= T max|r| (finite horizon) or
    max|r| / (1 - gamma) (discounted) must stay below :data:`VALUE_LIMIT`."""
    rmax = float(np.abs(m.rewards).max(initial=0.0))
    if config.finite:
        bound, how = config.horizon * rmax, f"horizon {config.horizon}"
    else:
        bound, how = rmax / (1.0 - config.gamma), f"1 / (1 - gamma) = {1 / (1 - config.gamma):.3g}"
    if not (math.isfinite(bound) and bound <= VALUE_LIMIT):
        shown = (f"{bound:.3g}" if math.isfinite(bound)
                 else "more than 1.8e+308 (float64 overflows)")
        raise InputError(f"the largest reward magnitude {rmax:.3g} times {how} gives values up to "
                         f"{shown}; values must stay below {VALUE_LIMIT:.0e}: use smaller "
                         "rewards (--reward SYM=VALUE)")


def panel_steps(horizon: int, n: int = 8) -> list[int]:
    """Steps left shown in the figure of policies over steps left (up to ``n`` of 2..T)."""
    if horizon < 2:
        return []
    return sorted({int(k) for k in np.linspace(2, horizon, min(n, horizon - 1))})


def solve(model: ModelConfig, config: SolveConfig, *, m: mdp.GridMDP | None = None,
          panels: bool = False, progress: bool = False) -> Solution:
    """Solve the problem ``config`` on the MDP of ``model`` (or the MDP ``m`` already built
    from it). ``panels``: also keep the finite-horizon policies of :func:`panel_steps`."""
    if not isinstance(model, ModelConfig) or not isinstance(config, SolveConfig):
        raise InputError("solve(model, config) takes a ModelConfig and a SolveConfig, got "
                         f"{type(model).__name__} and {type(config).__name__}")
    times: dict[str, float] = {}
    t0 = time.perf_counter()
    if m is None:
        m = build_mdp(model)
        times["build_s"] = time.perf_counter() - t0
    check_values_fit(m, config)
    t0 = time.perf_counter()
    shape = m.shape
    if config.finite:
        k = config.shown_step
        extra = panel_steps(config.horizon) if panels else []
        res = solvers.finite_horizon(m, config.horizon, config.tie_tol, keep=[k, *extra],
                                     progress=progress)
        i = res.index(k)
        out = dict(values=res.values[i], policy=res.policy[i], n_optimal=res.n_optimal[i],
                   steps_left=k, stationary_from=res.stationary_from,
                   panels={s: res.policy[res.index(s)].reshape(shape) for s in extra})
    else:
        method = config.method
        if method == "value":
            res = solvers.value_iteration(m, config.gamma, config.tol, config.max_iter,
                                          config.tie_tol, progress=progress)
        elif method in ("policy", "policy-iterative"):
            res = solvers.policy_iteration(m, config.gamma, exact=method == "policy",
                                           max_iter=config.max_iter, tie_tol=config.tie_tol)
        else:
            res = solvers.q_learning(m, config.gamma, rng=np.random.default_rng(config.seed),
                                     sweeps=config.sweeps, tie_tol=config.tie_tol)
        out = dict(values=res.values, policy=res.policy, n_optimal=res.n_optimal,
                   iterations=res.iterations, residual=res.residual, converged=res.converged,
                   reason=res.info.get("reason"))
    times["solve_s"] = time.perf_counter() - t0
    for key in ("values", "policy", "n_optimal"):
        out[key] = np.asarray(out[key]).reshape(shape)
    return Solution(model, config, m, timings=times, **out)


def horizon_sweep(model: ModelConfig, config: HorizonConfig) -> dict:
    """The action in ``config.state`` for every horizon 1..max_horizon (see
    :func:`gridworld.answers.horizon_sweep`), with the state's symbol."""
    from gridworld import answers

    m = build_mdp(model)
    r, c = config.state
    rows, cols = m.shape
    if not (1 <= r <= rows and 1 <= c <= cols):
        raise InputError(f"state ({r},{c}) is outside the {rows} x {cols} map (rows and columns "
                         "count from 1)")
    check_values_fit(m, SolveConfig(horizon=config.max_horizon))
    out = answers.horizon_sweep(m, r - 1, c - 1, config.max_horizon, config.tie_tol)
    out["symbol"] = str(m.grid[r - 1, c - 1])
    return out
