"""Episodic policy search over DMP weights: policy gradients, natural gradients, REPS, CMA-ES.

Search distribution N(mu, diag(sigma^2)). Its log density's gradient (5.3a):

    d/dmu    log N(theta | mu, sigma) = (theta - mu) / sigma^2
    d/dsigma log N(theta | mu, sigma) = ((theta - mu)^2 - sigma^2) / sigma^3

The episodic policy gradient (REINFORCE over parameters) with a baseline b is
g = mean_i grad log N(theta_i) (R_i - b). The Fisher information of the diagonal Gaussian is
diag(1 / sigma^2) for mu and diag(2 / sigma^2) for sigma, so the natural gradient (5.3f) is
g_mu * sigma^2 and g_sigma * sigma^2 / 2.

All optimizers run many independent trials at once: every iteration evaluates the samples of
every trial in one batched call, so throughput is that of the batched rollouts.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import asdict, dataclass

import numpy as np
from scipy.optimize import minimize_scalar

from robokit.errors import InputError

METHODS = ("pg", "natural", "reps", "cmaes")
BASELINES = ("none", "mean", "optimal")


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


@dataclass(frozen=True)
class SearchConfig:
    """One configuration of the episodic search (the homework's protocol by default).

    Attributes:
      method: pg (vanilla gradient), natural (Fisher-preconditioned), reps, cmaes.
      alpha: learning rate (pg, natural).
      baseline: none | mean | optimal (pg, natural).
      learn_sigma: also follow the gradient in sigma (pg, natural); sigma >= sigma_min.
      alpha_sigma: learning rate for sigma (default: alpha). The sigma gradient's variance is
        of the order of the returns themselves, so sigma usually needs a much smaller step.
      sigma0: initial exploration std per weight.
      sigma_min: lower bound on sigma when it is learned (and for REPS).
      episodes: samples per iteration.
      iterations: iterations per trial.
      trials: independent trials.
      epsilon: REPS KL bound.
      seed: master seed; trial i uses SeedSequence(seed).spawn(trials)[i].
    """

    method: str = "pg"
    alpha: float = 0.1
    baseline: str = "mean"
    learn_sigma: bool = False
    alpha_sigma: float | None = None
    sigma0: float = 10.0
    sigma_min: float = 0.1
    episodes: int = 25
    iterations: int = 100
    trials: int = 10
    epsilon: float = 0.5
    seed: int = 0
    label: str = ""

    def __post_init__(self):
        if self.method not in METHODS:
            raise InputError(f"unknown method {self.method!r}; use one of {', '.join(METHODS)}")
        if self.baseline not in BASELINES:
            raise InputError(f"unknown baseline {self.baseline!r}; use {', '.join(BASELINES)}")
        if not (math.isfinite(self.alpha) and self.alpha > 0):
            raise InputError(f"alpha must be > 0, got {self.alpha}")
        if self.alpha_sigma is not None and not (math.isfinite(self.alpha_sigma)
                                                 and self.alpha_sigma > 0):
            raise InputError(f"alpha_sigma must be > 0, got {self.alpha_sigma}")
        if not (math.isfinite(self.sigma0) and self.sigma0 > 0):
            raise InputError(f"sigma0 must be > 0, got {self.sigma0}")
        if not (math.isfinite(self.sigma_min) and self.sigma_min > 0):
            raise InputError(f"sigma_min must be > 0, got {self.sigma_min}")
        for name in ("episodes", "iterations", "trials"):
            if getattr(self, name) < 1:
                raise InputError(f"{name} must be >= 1")
        if not (math.isfinite(self.epsilon) and self.epsilon > 0):
            raise InputError(f"epsilon must be > 0, got {self.epsilon}")
        if self.method == "cmaes" and self.episodes < 2:
            raise InputError("cmaes needs at least 2 episodes per iteration")

    @property
    def name(self) -> str:
        if self.label:
            return self.label
        if self.method in ("pg", "natural"):
            s = "fixed sigma"
            if self.learn_sigma:
                s = ("learned sigma" if self.alpha_sigma is None
                     else f"learned sigma (alpha_sigma={self.alpha_sigma:g})")
            return f"{self.method} alpha={self.alpha:g} baseline={self.baseline} {s}"
        return self.method


class _Trials:
    """State of several trials of one configuration."""

    def __init__(self, cfg: SearchConfig, dim: int):
        self.cfg = cfg
        seqs = np.random.SeedSequence(cfg.seed).spawn(cfg.trials)
        self.rngs = [np.random.default_rng(s) for s in seqs]
        self.mu = np.zeros((cfg.trials, dim))
        self.sigma = np.full((cfg.trials, dim), cfg.sigma0)
        self.alive = np.ones(cfg.trials, bool)
        self.diverged_at = np.full(cfg.trials, -1)
        self.es = None
        if cfg.method == "cmaes":
            import cma

            self.es = [cma.CMAEvolutionStrategy(
                np.zeros(dim), cfg.sigma0,
                {"popsize": cfg.episodes, "seed": int(s.generate_state(1)[0] % 2**31) + 1,
                 "verbose": -9, "CMA_diagonal": False, "tolfun": 0, "tolx": 0,
                 "tolstagnation": 10**9, "tolflatfitness": 10**9})
                for s in seqs]

    def ask(self) -> np.ndarray:
        cfg = self.cfg
        out = np.zeros((cfg.trials, cfg.episodes, self.mu.shape[1]))
        for t in range(cfg.trials):
            if not self.alive[t]:
                continue
            if self.es is not None:
                out[t] = np.asarray(self.es[t].ask())
            else:
                out[t] = self.mu[t] + self.sigma[t] * self.rngs[t].standard_normal(out[t].shape)
        return out

    def tell(self, theta: np.ndarray, returns: np.ndarray, it: int) -> None:
        cfg = self.cfg
        bad = ~np.all(np.isfinite(returns), axis=1)
        self._kill(bad & self.alive, it)
        live = self.alive
        if not live.any():
            return
        th, R = theta[live], returns[live]
        mu, sig = self.mu[live], self.sigma[live]
        if cfg.method in ("pg", "natural"):
            with np.errstate(over="ignore", invalid="ignore"):
                gmu, gsig = pg_gradient(th, mu, sig, R, cfg.baseline)
                if cfg.method == "natural":
                    gmu, gsig = gmu * sig**2, gsig * sig**2 / 2
                mu = mu + cfg.alpha * gmu
                if cfg.learn_sigma:
                    a_sig = cfg.alpha if cfg.alpha_sigma is None else cfg.alpha_sigma
                    sig = np.maximum(sig + a_sig * gsig, cfg.sigma_min)
        elif cfg.method == "reps":
            mu, sig = _reps_update(th, R, mu, cfg.epsilon, cfg.sigma_min)
        else:
            for t in np.flatnonzero(live):
                self.es[t].tell(list(theta[t]), list(-returns[t]))
            mu = np.array([self.es[t].mean for t in np.flatnonzero(live)])
            sig = np.array([self.es[t].sigma * np.sqrt(np.diag(self.es[t].C))
                            for t in np.flatnonzero(live)])
        self.mu[live], self.sigma[live] = mu, sig
        # overflow of the parameters themselves: the trial has diverged
        huge = ~np.all(np.isfinite(self.mu), axis=1) | (np.abs(self.mu).max(axis=1) > 1e8)
        self._kill(huge & self.alive, it)

    def _kill(self, mask: np.ndarray, it: int) -> None:
        self.alive[mask] = False
        self.diverged_at[mask] = it


def _reps_update(theta, returns, mu_old, epsilon, sigma_min):
    """Episodic REPS: weights exp(R / eta) with eta from the dual under KL(p_new||p) <= eps,
    then a weighted maximum-likelihood fit of the Gaussian.

    The variance is taken about the old mean and its effective sample size is corrected
    (weighted variance of 25 samples in 10 dimensions otherwise collapses sigma within a few
    iterations, a known failure of the plain weighted ML fit)."""
    mus, sigs = [], []
    for th, r, m_old in zip(theta, returns, mu_old, strict=True):
        a = r - r.max()
        scale = max(float(np.std(a)), 1e-12)

        def dual(log_eta, a=a, scale=scale):
            eta = np.exp(log_eta) * scale
            return eta * epsilon + eta * np.log(np.mean(np.exp(a / eta)))

        res = minimize_scalar(dual, bounds=(-10, 10), method="bounded")
        w = np.exp(a / (np.exp(res.x) * scale))
        w /= w.sum()
        mu = w @ th
        n_eff = 1.0 / np.sum(w**2)
        var = (w @ (th - m_old) ** 2) * n_eff / max(n_eff - 1.0, 1.0)
        mus.append(mu)
        sigs.append(np.clip(np.sqrt(var), sigma_min, None))
    return np.array(mus), np.array(sigs)


def run_many(configs: list[SearchConfig], evaluate: Callable[[np.ndarray], np.ndarray], dim: int,
             progress: bool = False) -> list[dict]:
    """Run several configurations side by side; each iteration is one batched evaluate() call.

    Returns per configuration: returns (trials, iterations, episodes) (NaN after divergence),
    mean_return (trials, iterations), mu and sigma per iteration, diverged_at, best theta.
    """
    states = [_Trials(c, dim) for c in configs]
    n_iter = max(c.iterations for c in configs)
    hist = [{"returns": np.full((c.trials, c.iterations, c.episodes), np.nan),
             "mu": np.full((c.trials, c.iterations + 1, dim), np.nan),
             "sigma": np.full((c.trials, c.iterations + 1, dim), np.nan),
             "best_return": -np.inf, "best_theta": np.zeros(dim)} for c in configs]
    for st, h in zip(states, hist, strict=True):
        h["mu"][:, 0], h["sigma"][:, 0] = st.mu, st.sigma
    bar = None
    if progress:
        from tqdm import tqdm

        bar = tqdm(total=n_iter, unit="it", desc="policy search")
    for it in range(n_iter):
        asks = [st.ask() if it < st.cfg.iterations else None for st in states]
        flat = [a.reshape(-1, dim) for a in asks if a is not None]
        returns_all = evaluate(np.concatenate(flat)) if flat else np.zeros(0)
        off = 0
        for st, h, a in zip(states, hist, asks, strict=True):
            if a is None:
                continue
            n = a.shape[0] * a.shape[1]
            R = returns_all[off : off + n].reshape(a.shape[:2])
            off += n
            alive_before = st.alive.copy()
            R_masked = np.where(alive_before[:, None], R, np.nan)
            h["returns"][:, it] = R_masked
            finite = np.isfinite(R_masked)
            if finite.any():
                k = np.nanargmax(np.where(finite, R_masked, -np.inf))
                ti, ei = np.unravel_index(k, R.shape)
                if R[ti, ei] > h["best_return"]:
                    h["best_return"], h["best_theta"] = float(R[ti, ei]), a[ti, ei].copy()
            st.tell(a, np.where(alive_before[:, None], R, 0.0), it)
            h["mu"][:, it + 1] = np.where(st.alive[:, None], st.mu, np.nan)
            h["sigma"][:, it + 1] = np.where(st.alive[:, None], st.sigma, np.nan)
        if bar is not None:
            bar.update(1)
    if bar is not None:
        bar.close()
    out = []
    for st, h in zip(states, hist, strict=True):
        r = np.where(np.isfinite(h["returns"]), h["returns"], np.nan)
        cnt = np.sum(np.isfinite(r), axis=2)
        mean_ret = np.where(cnt > 0, np.nansum(r, axis=2) / np.maximum(cnt, 1), np.nan)
        diverged = st.diverged_at >= 0
        for t in np.flatnonzero(diverged):
            mean_ret[t, st.diverged_at[t]:] = np.nan
        out.append({"config": asdict(st.cfg), "name": st.cfg.name, "returns": h["returns"],
                    "mean_return": mean_ret, "mu": h["mu"], "sigma": h["sigma"],
                    "diverged_at": st.diverged_at, "best_return": h["best_return"],
                    "best_theta": h["best_theta"]})
    return out
