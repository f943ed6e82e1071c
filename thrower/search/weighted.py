"""Reward-weighted methods: episodic REPS, PoWER, PI2 black-box (PI-BB) and the cross-entropy
method. Each refits the Gaussian from weighted samples; none needs a step size on the mean."""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np
from scipy.optimize import minimize_scalar

from thrower.search.config import SearchConfig
from thrower.search.gradient import Gaussian, ranks


def reps_weights(returns: np.ndarray, epsilon: float) -> np.ndarray:
    """Episodic REPS sample weights (N,), summing to 1, for the returns (N,) of one iteration.

    w_i ~ exp(R_i / eta) with the temperature eta minimizing the dual
    g(eta) = eta epsilon + eta log mean_i exp(R_i / eta), so that the reweighted distribution
    stays within KL <= epsilon of the sampling one."""
    a = returns - returns.max()
    scale = max(float(np.std(a)), 1e-12)

    def dual(log_eta):
        eta = np.exp(log_eta) * scale
        return eta * epsilon + eta * np.log(np.mean(np.exp(a / eta)))

    res = minimize_scalar(dual, bounds=(-10, 10), method="bounded")
    w = np.exp(a / (np.exp(res.x) * scale))
    w /= w.sum()
    return w


def reps_update(theta: np.ndarray, returns: np.ndarray, mu_old: np.ndarray, epsilon: float,
                sigma_min: float) -> tuple[np.ndarray, np.ndarray]:
    """REPS step for T trials: theta (T, N, D), returns (T, N), mu_old (T, D) -> mu, sigma (T, D).

    The weights of :func:`reps_weights`, then a weighted maximum-likelihood fit of the Gaussian.
    The variance is taken about the old mean and its effective sample size is corrected
    (weighted variance of 25 samples in 10 dimensions otherwise collapses sigma within a few
    iterations, a known failure of the plain weighted ML fit)."""
    mus, sigs = [], []
    for th, r, m_old in zip(theta, returns, mu_old, strict=True):
        w = reps_weights(r, epsilon)
        mu = w @ th
        n_eff = 1.0 / np.sum(w**2)
        var = (w @ (th - m_old) ** 2) * n_eff / max(n_eff - 1.0, 1.0)
        mus.append(mu)
        sigs.append(np.clip(np.sqrt(var), sigma_min, None))
    return np.array(mus), np.array(sigs)


def softmax_weights(returns: np.ndarray, h: float) -> np.ndarray:
    """PI2's weights (Theodorou et al. 2010; Stulp and Sigaud 2012), normalized to sum 1:
    P_i ~ exp(-h (R_max - R_i) / (R_max - R_min)), the temperature from the returns' range
    (equal weights when every return is the same)."""
    lo, hi = float(np.min(returns)), float(np.max(returns))
    if hi <= lo:
        return np.full(returns.shape, 1.0 / returns.size)
    p = np.exp(-h * (hi - returns) / (hi - lo))
    return p / p.sum()


def weighted_fit(theta: np.ndarray, w: np.ndarray, mu_old: np.ndarray
                 ) -> tuple[np.ndarray, np.ndarray]:
    """Weighted mean sum w_i theta_i and per-weight std about the old mean,
    sqrt(sum w_i (theta_i - mu_old)^2), for weights w summing to 1."""
    return w @ theta, np.sqrt(w @ (theta - mu_old) ** 2)


class REPS(Gaussian):
    """Episodic relative entropy policy search (:func:`reps_update`)."""

    def tell(self, theta: np.ndarray, returns: np.ndarray, live: np.ndarray) -> None:
        mu, sig = reps_update(theta[live], returns[live], self.mu[live], self.cfg.epsilon,
                              self.cfg.sigma_min)
        self.mu[live], self.sigma[live] = mu, sig


class PIBB(Gaussian):
    """PI2 as a black-box optimizer (PI-BB / PI2-CMA, Stulp and Sigaud 2012, diagonal):
    mu <- sum_i P_i theta_i with the weights of :func:`softmax_weights` (temperature h),
    and with ``adapt_sigma`` sigma^2 <- sum_i P_i (theta_i - mu_old)^2 (floored at sigma_min)."""

    def tell(self, theta: np.ndarray, returns: np.ndarray, live: np.ndarray) -> None:
        cfg = self.cfg
        for t in np.flatnonzero(live):
            w = softmax_weights(returns[t], cfg.temperature)
            mu, sig = weighted_fit(theta[t], w, self.mu[t])
            self.mu[t] = mu
            if cfg.adapt_sigma:
                self.sigma[t] = np.maximum(sig, cfg.sigma_min)


class PoWER(Gaussian):
    """Policy learning by weighting exploration with the returns (Kober and Peters 2009,
    episodic form with parameter-space exploration and importance sampling):

        mu <- mu + sum_{i in best} u_i (theta_i - mu) / sum_{i in best} u_i

    over the ``power_best`` best rollouts of this and every earlier iteration (the importance
    sampler: old samples are reused, not only the current ones). PoWER needs non-negative
    weights; the returns here are negative, so u_i = exp(-h (R_max - R_i) / (R_max - R_min))
    over the kept set (the exponential transformation Kober and Peters use for costs). With
    ``adapt_sigma``, sigma^2 <- sum u_i (theta_i - mu)^2 / sum u_i about the old mean."""

    def __init__(self, cfg: SearchConfig, dim: int, seeds: Sequence[np.random.SeedSequence]):
        super().__init__(cfg, dim, seeds)
        self.kept_theta = [np.zeros((0, dim)) for _ in seeds]
        self.kept_return = [np.zeros(0) for _ in seeds]

    def tell(self, theta: np.ndarray, returns: np.ndarray, live: np.ndarray) -> None:
        cfg = self.cfg
        for t in np.flatnonzero(live):
            th = np.concatenate([self.kept_theta[t], theta[t]])
            r = np.concatenate([self.kept_return[t], returns[t]])
            keep = np.argsort(-r, kind="stable")[: cfg.power_best]
            th, r = th[keep], r[keep]
            self.kept_theta[t], self.kept_return[t] = th, r
            w = softmax_weights(r, cfg.temperature)
            mu, sig = weighted_fit(th, w, self.mu[t])
            self.mu[t] = mu
            if cfg.adapt_sigma:
                self.sigma[t] = np.maximum(sig, cfg.sigma_min)


def n_elites(cfg: SearchConfig) -> int:
    """The number of elites of the cross-entropy method: ceil(fraction x episodes), >= 1."""
    return max(1, math.ceil(cfg.elite_fraction * cfg.episodes - 1e-9))


class CEM(Gaussian):
    """The cross-entropy method (Rubinstein; de Boer et al. 2005) with smoothing a:
    the elites are the best ceil(rho N) samples; mu <- (1 - a) mu + a mean(elites),
    sigma <- max((1 - a) sigma + a std(elites), sigma_min) (std about the elites' mean), and
    with ``cem_noise`` z > 0 (noisy CEM, Szita and Lorincz 2006) sigma <- sqrt(sigma^2 + z^2)."""

    def tell(self, theta: np.ndarray, returns: np.ndarray, live: np.ndarray) -> None:
        cfg, a = self.cfg, self.cfg.smoothing
        k = n_elites(cfg)
        for t in np.flatnonzero(live):
            elite = theta[t][ranks(returns[t]) < k]
            self.mu[t] = (1 - a) * self.mu[t] + a * elite.mean(axis=0)
            sig = np.maximum((1 - a) * self.sigma[t] + a * elite.std(axis=0), cfg.sigma_min)
            self.sigma[t] = np.sqrt(sig**2 + cfg.cem_noise**2) if cfg.cem_noise else sig
