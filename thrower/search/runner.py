"""The ask/tell protocol, the optimizer of every method, and the runner over trials.

Every optimizer follows one small ask/tell protocol (:class:`Optimizer`) over several
independent trials at once: ``ask`` draws every trial's samples, ``tell`` updates every trial's
distribution from their returns. :func:`run_many` drives any number of configurations side by
side, so each iteration evaluates all their samples in one batched call. Trial ``i`` of a
configuration draws from ``SeedSequence(seed).spawn(trials)[i]`` whatever else runs beside it,
so a trial run alone (:func:`run_trials`, one task of a cluster sweep) gives bit for bit what it
gives in the full sweep, and :func:`merge_trials` assembles the pieces. Results are frozen
dataclasses (:class:`TrialResult` for some trials, :class:`SearchResult` for a configuration),
like pycma's result tuple.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Protocol

import numpy as np

from robokit.errors import InputError
from thrower.search.config import SearchConfig
from thrower.search.es import CMAES, SNES
from thrower.search.gradient import PGPE, NaturalGradient, PolicyGradient
from thrower.search.weighted import CEM, PIBB, REPS, PoWER

#: a trial whose mean leaves this box (or turns non-finite) has diverged
DIVERGED_ABOVE = 1e8


class Optimizer(Protocol):
    """Ask/tell over T independent trials of one configuration, each with its own distribution.

    ``mu`` and ``sigma`` (T, D) are the trials' current means and per-weight stds. ``live`` (T,)
    says which trials still run: ``ask`` leaves the samples of the others zero (and draws no
    random numbers for them), ``tell`` updates only the live ones."""

    mu: np.ndarray
    sigma: np.ndarray

    def ask(self, live: np.ndarray) -> np.ndarray:
        """Samples (T, episodes, D) to evaluate."""

    def tell(self, theta: np.ndarray, returns: np.ndarray, live: np.ndarray) -> None:
        """Update the live trials from their samples (T, episodes, D) and returns (T, episodes)."""


#: the optimizer class of every method
OPTIMIZERS: dict[str, type] = {"pg": PolicyGradient, "natural": NaturalGradient, "reps": REPS,
                               "cmaes": CMAES, "power": PoWER, "pibb": PIBB, "cem": CEM,
                               "snes": SNES, "pgpe": PGPE}
#: the methods that adapt their exploration (sigma) by themselves, whatever the settings
#: (pg/natural adapt it only with learn_sigma; power and pibb only with adapt_sigma)
ADAPTS_SIGMA = ("reps", "cmaes", "cem", "snes", "pgpe")
#: the methods with a step size on the mean (a learning rate to choose)
STEP_SIZE = {"pg": "alpha", "natural": "alpha", "snes": "eta_mu", "pgpe": "pgpe_alpha"}


def adapts_sigma(cfg: SearchConfig) -> bool:
    """Whether this configuration changes its exploration std as it learns."""
    return (cfg.method in ADAPTS_SIGMA or (cfg.method in ("pg", "natural") and cfg.learn_sigma)
            or (cfg.method in ("power", "pibb") and cfg.adapt_sigma))


def make_optimizer(cfg: SearchConfig, dim: int, trials: Sequence[int] | None = None) -> Optimizer:
    """The optimizer of ``cfg.method`` for the given trial indices (default: all)."""
    seeds = cfg.trial_seeds()
    idx = range(cfg.trials) if trials is None else trials
    return OPTIMIZERS[cfg.method](cfg, dim, [seeds[i] for i in idx])


@dataclass(frozen=True, eq=False)
class TrialResult:
    """Some trials of one configuration (what :func:`run_trials` gives per unit).

    Arrays over these trials: ``returns`` (n, iterations, episodes), NaN after divergence;
    ``mean_return`` (n, iterations), the exploratory average of each iteration; ``mu`` and
    ``sigma`` (n, iterations + 1, D); ``diverged_at`` (n,), -1 if never; the best episode of
    each trial (``best_return``, ``best_theta``, ``best_iteration``, -1 if none was finite)."""

    trials: tuple[int, ...]
    returns: np.ndarray
    mean_return: np.ndarray
    mu: np.ndarray
    sigma: np.ndarray
    diverged_at: np.ndarray
    best_return: np.ndarray
    best_theta: np.ndarray
    best_iteration: np.ndarray


@dataclass(frozen=True, eq=False)
class SearchResult:
    """Every trial of one configuration (:func:`merge_trials`): the arrays of
    :class:`TrialResult` over trials 0..T-1, and the best episode over all of them (the first
    found on ties, in the order iteration, trial, episode; -inf and zeros if none was finite)."""

    config: SearchConfig
    returns: np.ndarray
    mean_return: np.ndarray
    mu: np.ndarray
    sigma: np.ndarray
    diverged_at: np.ndarray
    best_return: float
    best_theta: np.ndarray

    @property
    def name(self) -> str:
        return self.config.name

    @property
    def final_mu(self) -> np.ndarray:
        """(trials, D) every trial's final mean policy (NaN where the trial diverged)."""
        return self.mu[:, -1]


class _Unit:
    """Some trials of one configuration: optimizer, divergence bookkeeping and history."""

    def __init__(self, cfg: SearchConfig, dim: int, trials: Sequence[int]):
        self.cfg, self.trials = cfg, tuple(int(i) for i in trials)
        for i in self.trials:
            if not 0 <= i < cfg.trials:
                raise InputError(f"trial {i} outside 0..{cfg.trials - 1}")
        n = len(self.trials)
        self.opt = make_optimizer(cfg, dim, self.trials)
        self.alive = np.ones(n, bool)
        self.diverged_at = np.full(n, -1)
        self.returns = np.full((n, cfg.iterations, cfg.episodes), np.nan)
        self.mu = np.full((n, cfg.iterations + 1, dim), np.nan)
        self.sigma = np.full((n, cfg.iterations + 1, dim), np.nan)
        self.mu[:, 0], self.sigma[:, 0] = self.opt.mu, self.opt.sigma
        self.best_return = np.full(n, -np.inf)
        self.best_theta = np.zeros((n, dim))
        self.best_iteration = np.full(n, -1)

    def ask(self) -> np.ndarray:
        return self.opt.ask(self.alive)

    def tell(self, theta: np.ndarray, R: np.ndarray, it: int) -> None:
        alive = self.alive.copy()
        R_masked = np.where(alive[:, None], R, np.nan)
        self.returns[:, it] = R_masked
        for t in range(len(self.trials)):
            finite = np.isfinite(R_masked[t])
            if finite.any():
                e = int(np.argmax(np.where(finite, R_masked[t], -np.inf)))
                if R[t, e] > self.best_return[t]:
                    self.best_return[t], self.best_theta[t] = float(R[t, e]), theta[t, e].copy()
                    self.best_iteration[t] = it
        returns = np.where(alive[:, None], R, 0.0)
        bad = ~np.all(np.isfinite(returns), axis=1)
        self._kill(bad & self.alive, it)
        if self.alive.any():
            self.opt.tell(theta, returns, self.alive)
            mu = self.opt.mu
            huge = ~np.all(np.isfinite(mu), axis=1) | (np.abs(mu).max(axis=1) > DIVERGED_ABOVE)
            self._kill(huge & self.alive, it)
        self.mu[:, it + 1] = np.where(self.alive[:, None], self.opt.mu, np.nan)
        self.sigma[:, it + 1] = np.where(self.alive[:, None], self.opt.sigma, np.nan)

    def _kill(self, mask: np.ndarray, it: int) -> None:
        self.alive[mask] = False
        self.diverged_at[mask] = it

    def result(self) -> TrialResult:
        r = self.returns
        cnt = np.sum(np.isfinite(r), axis=2)
        mean_ret = np.where(cnt > 0, np.nansum(r, axis=2) / np.maximum(cnt, 1), np.nan)
        for t in np.flatnonzero(self.diverged_at >= 0):
            mean_ret[t, self.diverged_at[t]:] = np.nan
        return TrialResult(trials=self.trials, returns=r, mean_return=mean_ret, mu=self.mu,
                           sigma=self.sigma, diverged_at=self.diverged_at,
                           best_return=self.best_return, best_theta=self.best_theta,
                           best_iteration=self.best_iteration)


def run_trials(units: Sequence[tuple[SearchConfig, Sequence[int]]],
               evaluate: Callable[[np.ndarray], np.ndarray], dim: int,
               progress: bool = False) -> list[TrialResult]:
    """Run (configuration, trial indices) units side by side; each iteration is one batched
    ``evaluate`` call on every unit's samples (units with fewer iterations drop out when
    done). Returns one :class:`TrialResult` per unit, for :func:`merge_trials`."""
    from robokit import memory

    # history (returns, mu, sigma per iteration) and one iteration's samples, before allocating
    need = sum(len(t) * (c.iterations * c.episodes + 2 * (c.iterations + 1) * dim
                         + 2 * c.episodes * dim) * 8.0 for c, t in units)
    memory.check(need, "the search's history", "fewer trials, iterations or episodes")
    states = [_Unit(c, dim, t) for c, t in units]
    n_iter = max((s.cfg.iterations for s in states), default=0)
    bar = None
    if progress:
        from tqdm import tqdm

        bar = tqdm(total=n_iter, unit="it", desc="policy search")
    for it in range(n_iter):
        asks = [st.ask() if it < st.cfg.iterations else None for st in states]
        flat = [a.reshape(-1, dim) for a in asks if a is not None]
        returns_all = evaluate(np.concatenate(flat)) if flat else np.zeros(0)
        off = 0
        for st, a in zip(states, asks, strict=True):
            if a is None:
                continue
            n = a.shape[0] * a.shape[1]
            st.tell(a, returns_all[off : off + n].reshape(a.shape[:2]), it)
            off += n
        if bar is not None:
            bar.update(1)
    if bar is not None:
        bar.close()
    return [st.result() for st in states]


def merge_trials(cfg: SearchConfig, parts: Sequence[TrialResult]) -> SearchResult:
    """One configuration's :class:`SearchResult` from partial results covering each of its
    trials once."""
    order = [(t, p, k) for p in parts for k, t in enumerate(p.trials)]
    order.sort(key=lambda x: x[0])
    if [t for t, _, _ in order] != list(range(cfg.trials)):
        raise InputError(f"{cfg.name}: partial results cover trials {[t for t, _, _ in order]}, "
                         f"need each of 0..{cfg.trials - 1} once")

    def stack(key):
        return np.stack([getattr(p, key)[k] for _, p, k in order])

    best_return, best_it = stack("best_return"), stack("best_iteration")
    best_theta = stack("best_theta")
    top_return, top_theta = -np.inf, np.zeros(best_theta.shape[1])
    found = np.flatnonzero(best_it >= 0)
    if found.size:
        top = max(best_return[found])
        t = min((int(best_it[i]), int(i)) for i in found if best_return[i] == top)[1]
        top_return, top_theta = float(best_return[t]), best_theta[t].copy()
    return SearchResult(config=cfg, returns=stack("returns"), mean_return=stack("mean_return"),
                        mu=stack("mu"), sigma=stack("sigma"), diverged_at=stack("diverged_at"),
                        best_return=top_return, best_theta=top_theta)


def run_many(configs: Sequence[SearchConfig], evaluate: Callable[[np.ndarray], np.ndarray],
             dim: int, progress: bool = False) -> list[SearchResult]:
    """Run several configurations (all their trials) side by side, one batched ``evaluate``
    call per iteration; one :class:`SearchResult` per configuration."""
    parts = run_trials([(c, range(c.trials)) for c in configs], evaluate, dim, progress)
    return [merge_trials(c, [p]) for c, p in zip(configs, parts, strict=True)]
