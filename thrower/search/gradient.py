"""Gradient methods: the episodic policy gradient (5.3b-e), the natural gradient (5.3f) and PGPE.

Search distribution N(mu, diag(sigma^2)). Its log density's gradient (5.3a):

    d/dmu    log N(theta | mu, sigma) = (theta - mu) / sigma^2
    d/dsigma log N(theta | mu, sigma) = ((theta - mu)^2 - sigma^2) / sigma^3

The episodic policy gradient (REINFORCE over parameters) with a baseline b is
g = mean_i grad log N(theta_i) (R_i - b). The Fisher information of the diagonal Gaussian is
diag(1 / sigma^2) for mu and diag(2 / sigma^2) for sigma, so the natural gradient (5.3f) is
g_mu sigma^2 and g_sigma sigma^2 / 2: at a fixed sigma a rescaled vanilla step, with a learned
sigma a different path (the mean's step shrinks with sigma^2).
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

from thrower.search.config import SearchConfig


def grad_log_normal(theta: np.ndarray, mu: np.ndarray, sigma: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(d/dmu, d/dsigma) of log N(theta | mu, diag sigma^2), each shaped like theta."""
    diff = theta - mu
    return diff / sigma**2, (diff**2 - sigma**2) / sigma**3


def log_normal(theta: np.ndarray, mu: np.ndarray, sigma: np.ndarray) -> np.ndarray:
    z = (theta - mu) / sigma
    return np.sum(-0.5 * z**2 - np.log(sigma) - 0.5 * math.log(2 * math.pi), axis=-1)


def baseline_value(grads: np.ndarray, returns: np.ndarray, kind: str) -> np.ndarray:
    """Baseline per trial (and dimension for 'optimal'); grads (T, N, D), returns (T, N)."""
    if kind == "none":
        return np.zeros((returns.shape[0], 1, 1))
    if kind == "mean":
        return returns.mean(axis=1)[:, None, None]
    g2 = grads**2  # variance-optimal, per dimension: b_d = E[g_d^2 R] / E[g_d^2]
    return (np.sum(g2 * returns[..., None], axis=1) / np.maximum(g2.sum(axis=1), 1e-300))[:, None]


def pg_gradient(theta, mu, sigma, returns, baseline: str = "mean"):
    """Episodic policy gradient estimates for mu and sigma, (T, D) each."""
    gmu, gsig = grad_log_normal(theta, mu[:, None], sigma[:, None])
    bmu = baseline_value(gmu, returns, baseline)
    bsig = baseline_value(gsig, returns, baseline)
    adv_mu = returns[..., None] - bmu
    adv_sig = returns[..., None] - bsig
    return np.mean(gmu * adv_mu, axis=1), np.mean(gsig * adv_sig, axis=1)


def rank_utilities(n: int) -> np.ndarray:
    """NES fitness shaping (Wierstra et al. 2014): the utility of rank k = 1 (best) .. n,
    u_k = max(0, log(n/2 + 1) - log k) / sum_j max(0, log(n/2 + 1) - log j) - 1/n."""
    k = np.arange(1, n + 1)
    raw = np.maximum(0.0, math.log(n / 2 + 1) - np.log(k))
    return raw / raw.sum() - 1.0 / n


def ranks(returns: np.ndarray) -> np.ndarray:
    """Rank of each return per row, 0 = best (ties: the earlier sample ranks first)."""
    order = np.argsort(-returns, axis=-1, kind="stable")
    out = np.empty_like(order)
    np.put_along_axis(out, order, np.arange(returns.shape[-1])[None], axis=-1)
    return out


def shape_returns(returns: np.ndarray, kind: str) -> np.ndarray:
    """The returns (T, N) as the gradient methods see them: raw, z-scores per trial, or the
    rank utilities of :func:`rank_utilities`."""
    if kind == "raw":
        return returns
    if kind == "zscore":
        sd = returns.std(axis=1, keepdims=True)
        z = (returns - returns.mean(axis=1, keepdims=True)) / np.where(sd > 0, sd, 1.0)
        return np.where(sd > 0, z, 0.0)
    return rank_utilities(returns.shape[1])[ranks(returns)]


class Gaussian:
    """Diagonal Gaussian search distributions, one numpy Generator per trial."""

    def __init__(self, cfg: SearchConfig, dim: int, seeds: Sequence[np.random.SeedSequence]):
        self.cfg = cfg
        self.rngs = [np.random.default_rng(s) for s in seeds]
        self.mu = np.zeros((len(seeds), dim))
        self.sigma = np.full((len(seeds), dim), cfg.sigma0)

    def ask(self, live: np.ndarray) -> np.ndarray:
        out = np.zeros((len(self.rngs), self.cfg.episodes, self.mu.shape[1]))
        for t in np.flatnonzero(live):
            out[t] = self.mu[t] + self.sigma[t] * self.rngs[t].standard_normal(out[t].shape)
        return out


class PolicyGradient(Gaussian):
    """Episodic REINFORCE on (mu, and optionally sigma) with a baseline (5.3b-e):
    mu += alpha g_mu, sigma = max(sigma + alpha_sigma g_sigma, sigma_min)."""

    def _direction(self, gmu: np.ndarray, gsig: np.ndarray, sig: np.ndarray):
        return gmu, gsig

    def tell(self, theta: np.ndarray, returns: np.ndarray, live: np.ndarray) -> None:
        cfg = self.cfg
        mu, sig = self.mu[live], self.sigma[live]
        with np.errstate(over="ignore", invalid="ignore"):
            R = shape_returns(returns[live], cfg.shaping)
            gmu, gsig = pg_gradient(theta[live], mu, sig, R, cfg.baseline)
            gmu, gsig = self._direction(gmu, gsig, sig)
            mu = mu + cfg.alpha * gmu
            if cfg.learn_sigma:
                a_sig = cfg.alpha if cfg.alpha_sigma is None else cfg.alpha_sigma
                sig = np.maximum(sig + a_sig * gsig, cfg.sigma_min)
        self.mu[live], self.sigma[live] = mu, sig


class NaturalGradient(PolicyGradient):
    """The policy gradient preconditioned by the inverse Fisher information (5.3f):
    F^-1 g = (g_mu sigma^2, g_sigma sigma^2 / 2), F evaluated at the current sigma."""

    def _direction(self, gmu, gsig, sig):
        return gmu * sig**2, gsig * sig**2 / 2


class PGPE(Gaussian):
    """PGPE with symmetric sampling and reward normalization (Sehnke et al. 2010, Neural
    Networks 23(4), Algorithm "symmetric sampling"): per iteration P = episodes / 2 pairs
    theta = mu +- eps_p, eps_p ~ N(0, diag sigma^2), returns r+_p, r-_p; m the best return seen
    so far, b a moving average of the mean return.

        mu    += alpha_mu    sum_p eps_p (r+_p - r-_p) / (2 m - r+_p - r-_p)
        sigma += alpha_sigma sum_p (eps_p^2 - sigma^2) / sigma ((r+_p + r-_p) / 2 - b) / (m - b)
        b     <- d b + (1 - d) mean_p (r+_p + r-_p) / 2      (b starts at the first mean)

    Samples are laid out as [mu + eps_1, mu - eps_1, mu + eps_2, ...]."""

    def __init__(self, cfg: SearchConfig, dim: int, seeds: Sequence[np.random.SeedSequence]):
        super().__init__(cfg, dim, seeds)
        self.best = np.full(len(seeds), -np.inf)  # m
        self.base = np.full(len(seeds), np.nan)  # b

    def ask(self, live: np.ndarray) -> np.ndarray:
        out = np.zeros((len(self.rngs), self.cfg.episodes, self.mu.shape[1]))
        for t in np.flatnonzero(live):
            eps = self.sigma[t] * self.rngs[t].standard_normal((self.cfg.episodes // 2,
                                                                 self.mu.shape[1]))
            out[t, 0::2] = self.mu[t] + eps
            out[t, 1::2] = self.mu[t] - eps
        return out

    def tell(self, theta: np.ndarray, returns: np.ndarray, live: np.ndarray) -> None:
        cfg = self.cfg
        for t in np.flatnonzero(live):
            mu, sig = self.mu[t], self.sigma[t]
            eps = theta[t, 0::2] - mu
            rp, rm = returns[t, 0::2], returns[t, 1::2]
            m = max(self.best[t], float(np.max(returns[t])))
            rs = (rp + rm) / 2
            b = float(np.mean(rs)) if np.isnan(self.base[t]) else self.base[t]
            with np.errstate(divide="ignore", invalid="ignore"):
                den_t = 2 * m - rp - rm
                r_t = np.where(den_t > 0, (rp - rm) / den_t, 0.0)
                r_s = (rs - b) / (m - b) if m > b else np.zeros_like(rs)
                self.mu[t] = mu + cfg.pgpe_alpha * (r_t @ eps)
                s_grad = ((eps**2 - sig**2) / sig).T @ r_s
                self.sigma[t] = np.maximum(sig + cfg.pgpe_alpha_sigma * s_grad, cfg.sigma_min)
            self.best[t] = m
            d = cfg.pgpe_baseline_decay
            self.base[t] = d * b + (1 - d) * float(np.mean(rs))
