"""Evolution strategies that adapt their own step: CMA-ES (the ``cma`` package) and the
separable natural evolution strategy (SNES). Both rank the returns, so their scale is
irrelevant."""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence

import numpy as np

from thrower.search.config import SearchConfig
from thrower.search.gradient import Gaussian, rank_utilities, ranks


def _randn(rng: np.random.Generator) -> Callable[..., np.ndarray]:
    return lambda *shape: rng.standard_normal(shape)


class CMAES:
    """CMA-ES (the ``cma`` package, full covariance, population = episodes) per trial;
    ``sigma`` reports the marginal std sigma sqrt(diag C).

    Each trial samples from its own Generator (cma's ``randn`` option), never from numpy's
    global random state: cma's default reseeds and draws from ``np.random``, so a trial's
    result depended on the trials beside it and the user's own global state was changed."""

    def __init__(self, cfg: SearchConfig, dim: int, seeds: Sequence[np.random.SeedSequence]):
        import cma

        self.cfg = cfg
        self.mu = np.zeros((len(seeds), dim))
        self.sigma = np.full((len(seeds), dim), cfg.sigma0)
        self.es = [cma.CMAEvolutionStrategy(
            np.zeros(dim), cfg.sigma0,
            {"popsize": cfg.episodes, "randn": _randn(np.random.default_rng(s)),
             "seed": np.nan, "verbose": -9, "CMA_diagonal": False, "tolfun": 0, "tolx": 0,
             "tolstagnation": 10**9, "tolflatfitness": 10**9})
            for s in seeds]

    def ask(self, live: np.ndarray) -> np.ndarray:
        out = np.zeros((len(self.es), self.cfg.episodes, self.mu.shape[1]))
        for t in np.flatnonzero(live):
            out[t] = np.asarray(self.es[t].ask())
        return out

    def tell(self, theta: np.ndarray, returns: np.ndarray, live: np.ndarray) -> None:
        idx = np.flatnonzero(live)
        for t in idx:
            self.es[t].tell(list(theta[t]), list(-returns[t]))
        self.mu[live] = np.array([self.es[t].mean for t in idx])
        self.sigma[live] = np.array([self.es[t].sigma * np.sqrt(np.diag(self.es[t].C))
                                     for t in idx])


def snes_eta_sigma(dim: int) -> float:
    """Schaul et al.'s default learning rate of log sigma: (3 + ln d) / (5 sqrt d)."""
    return (3 + math.log(dim)) / (5 * math.sqrt(dim))


class SNES(Gaussian):
    """Separable natural evolution strategy (Schaul, Glasmachers and Schmidhuber 2011;
    Wierstra et al. 2014, Algorithm 6): theta_k = mu + sigma s_k, s_k ~ N(0, I), utilities u_k
    by rank (:func:`thrower.search.gradient.rank_utilities`),

        mu    <- mu + eta_mu sigma sum_k u_k s_k
        sigma <- sigma exp(eta_sigma / 2 sum_k u_k (s_k^2 - 1))

    the natural gradient of the expected utility in (mu, log sigma)."""

    def tell(self, theta: np.ndarray, returns: np.ndarray, live: np.ndarray) -> None:
        cfg = self.cfg
        eta_s = cfg.eta_sigma if cfg.eta_sigma is not None else snes_eta_sigma(self.mu.shape[1])
        u = rank_utilities(cfg.episodes)
        for t in np.flatnonzero(live):
            s = (theta[t] - self.mu[t]) / self.sigma[t]
            ut = u[ranks(returns[t])]
            self.mu[t] = self.mu[t] + cfg.eta_mu * self.sigma[t] * (ut @ s)
            self.sigma[t] = self.sigma[t] * np.exp(eta_s / 2 * (ut @ (s**2 - 1)))
