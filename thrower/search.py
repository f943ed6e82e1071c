"""Episodic policy search over DMP weights: policy gradients, natural gradients, REPS, CMA-ES.

Search distribution N(mu, diag(sigma^2)). Its log density's gradient (5.3a):

    d/dmu    log N(theta | mu, sigma) = (theta - mu) / sigma^2
    d/dsigma log N(theta | mu, sigma) = ((theta - mu)^2 - sigma^2) / sigma^3

The episodic policy gradient (REINFORCE over parameters) with a baseline b is
g = mean_i grad log N(theta_i) (R_i - b). The Fisher information of the diagonal Gaussian is
diag(1 / sigma^2) for mu and diag(2 / sigma^2) for sigma, so the natural gradient (5.3f) is
g_mu * sigma^2 and g_sigma * sigma^2 / 2.

Every optimizer follows one small ask/tell protocol (:class:`Optimizer`) over several
independent trials at once: ``ask`` draws every trial's samples, ``tell`` updates every trial's
distribution from their returns. :func:`run_many` drives any number of configurations side by
side, so each iteration evaluates all their samples in one batched call. Trial ``i`` of a
configuration draws from ``SeedSequence(seed).spawn(trials)[i]`` whatever else runs beside it,
so a trial run alone (:func:`run_trials`, one task of a cluster sweep) gives bit for bit what it
gives in the full sweep, and :func:`merge_trials` assembles the pieces.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import asdict, dataclass
from typing import Protocol

import numpy as np
from scipy.optimize import minimize_scalar

from robokit.config import is_int, is_real, option
from robokit.errors import InputError

METHODS = ("pg", "natural", "reps", "cmaes")
BASELINES = ("none", "mean", "optimal")
#: a trial whose mean leaves this box (or turns non-finite) has diverged
DIVERGED_ABOVE = 1e8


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


#: the largest step size and initial std accepted: a step above it moves the weights past the
#: divergence bound (|mu| > 1e8) on the first update at any useful return scale, and weights
#: drawn with a std of 1e5 already make every throw of the thrower unstable (measured)
STEP_LIMIT = 1e6


def _optional_float(text: str) -> float | None:
    if text.strip().lower() in ("none", ""):
        return None
    try:
        return float(text)
    except ValueError:
        import argparse

        raise argparse.ArgumentTypeError(f"expected a number or 'none', got {text!r}") from None


@dataclass(frozen=True)
class SearchConfig:
    """One configuration of the episodic search (the homework's protocol by default).

    ``sigma_min`` bounds a learned sigma from below (pg and natural with ``learn_sigma``, and
    REPS); trial i draws from ``SeedSequence(seed).spawn(trials)[i]``."""

    method: str = option("pg", choices=METHODS,
                         help="optimizer: pg (vanilla policy gradient), natural (natural "
                              "gradient), reps (episodic REPS), cmaes (CMA-ES)")
    alpha: float = option(0.1, unit="1", help="learning rate of the mean (pg, natural)")
    baseline: str = option("mean", choices=BASELINES,
                           help="baseline subtracted from the returns (pg, natural): none, the "
                                "mean return, or the variance-optimal one per weight")
    learn_sigma: bool = option(False, help="also follow the gradient in sigma (pg, natural)")
    alpha_sigma: float | None = option(
        None, unit="1", parse=_optional_float, default_text="--alpha",
        help="learning rate of sigma (pg, natural with --learn-sigma); the sigma gradient's "
             "noise is of the order of the returns, so 0.01 is stable here where 0.4 is not")
    sigma0: float = option(10.0, unit="weight units", help="initial exploration std per weight")
    sigma_min: float = option(0.1, unit="weight units",
                              help="lower bound on a learned sigma (pg/natural with "
                                   "--learn-sigma, reps); at most --sigma0")
    episodes: int = option(25, help="episodes (rollouts) per iteration; the CMA-ES population")
    iterations: int = option(100, help="iterations per trial")
    trials: int = option(10, help="independent trials")
    epsilon: float = option(0.5, unit="nats", help="REPS: KL bound per iteration")
    seed: int = option(0, help="master seed (>= 0); trial i uses SeedSequence(seed).spawn(trials)[i]")
    label: str = option("", cli=False, help="name in figures (default: from the settings)")

    def __post_init__(self):
        if self.method not in METHODS:
            raise InputError(f"unknown method {self.method!r}; use one of {', '.join(METHODS)}")
        if self.baseline not in BASELINES:
            raise InputError(f"unknown baseline {self.baseline!r}; use {', '.join(BASELINES)}")
        if not isinstance(self.learn_sigma, bool | np.bool_):
            raise InputError(f"learn_sigma must be True or False, got {self.learn_sigma!r}")
        for name in ("alpha", "alpha_sigma", "sigma0"):
            v = getattr(self, name)
            if v is None and name == "alpha_sigma":
                continue
            if not (is_real(v) and math.isfinite(v) and 0 < v <= STEP_LIMIT):
                raise InputError(f"{name} must be a number in (0, {STEP_LIMIT:g}], got {v!r}"
                                 + (f": above {STEP_LIMIT:g} the search diverges at once" if
                                    is_real(v) and v > STEP_LIMIT else ""))
        if not (is_real(self.sigma_min) and math.isfinite(self.sigma_min) and self.sigma_min > 0):
            raise InputError(f"sigma_min must be > 0, got {self.sigma_min!r}")
        if self.sigma_min > self.sigma0:
            raise InputError(f"sigma_min ({self.sigma_min:g}) must be <= sigma0 "
                             f"({self.sigma0:g}): it is a lower bound on the exploration std, "
                             "which starts at sigma0")
        for name in ("episodes", "iterations", "trials"):
            v = getattr(self, name)
            if not (is_int(v) and v >= 1):
                raise InputError(f"{name} must be an integer >= 1, got {v!r}")
        if not (is_int(self.seed) and self.seed >= 0):
            raise InputError(f"seed must be an integer >= 0, got {self.seed!r}")
        if not (is_real(self.epsilon) and math.isfinite(self.epsilon) and self.epsilon > 0):
            raise InputError(f"epsilon must be > 0, got {self.epsilon!r}")
        if self.method == "cmaes" and self.episodes < 2:
            raise InputError("cmaes needs at least 2 episodes per iteration")
        if not isinstance(self.label, str):
            raise InputError(f"label must be a string, got {self.label!r}")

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

    def trial_seeds(self) -> list[np.random.SeedSequence]:
        """The seed of every trial: ``SeedSequence(seed).spawn(trials)``."""
        return np.random.SeedSequence(self.seed).spawn(self.trials)


# ---------------------------------------------------------------------------- optimizers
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


class _Gaussian:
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


class PolicyGradient(_Gaussian):
    """Episodic REINFORCE on (mu, and optionally sigma) with a baseline (5.3b-e)."""

    def _direction(self, gmu: np.ndarray, gsig: np.ndarray, sig: np.ndarray):
        return gmu, gsig

    def tell(self, theta: np.ndarray, returns: np.ndarray, live: np.ndarray) -> None:
        cfg = self.cfg
        mu, sig = self.mu[live], self.sigma[live]
        with np.errstate(over="ignore", invalid="ignore"):
            gmu, gsig = pg_gradient(theta[live], mu, sig, returns[live], cfg.baseline)
            gmu, gsig = self._direction(gmu, gsig, sig)
            mu = mu + cfg.alpha * gmu
            if cfg.learn_sigma:
                a_sig = cfg.alpha if cfg.alpha_sigma is None else cfg.alpha_sigma
                sig = np.maximum(sig + a_sig * gsig, cfg.sigma_min)
        self.mu[live], self.sigma[live] = mu, sig


class NaturalGradient(PolicyGradient):
    """The policy gradient preconditioned by the inverse Fisher information (5.3f)."""

    def _direction(self, gmu, gsig, sig):
        return gmu * sig**2, gsig * sig**2 / 2


class REPS(_Gaussian):
    """Episodic relative entropy policy search (:func:`reps_update`)."""

    def tell(self, theta: np.ndarray, returns: np.ndarray, live: np.ndarray) -> None:
        mu, sig = reps_update(theta[live], returns[live], self.mu[live], self.cfg.epsilon,
                              self.cfg.sigma_min)
        self.mu[live], self.sigma[live] = mu, sig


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


#: the optimizer class of every method
OPTIMIZERS: dict[str, type] = {"pg": PolicyGradient, "natural": NaturalGradient, "reps": REPS,
                               "cmaes": CMAES}


def make_optimizer(cfg: SearchConfig, dim: int, trials: Sequence[int] | None = None) -> Optimizer:
    """The optimizer of ``cfg.method`` for the given trial indices (default: all)."""
    seeds = cfg.trial_seeds()
    idx = range(cfg.trials) if trials is None else trials
    return OPTIMIZERS[cfg.method](cfg, dim, [seeds[i] for i in idx])


# ---------------------------------------------------------------------------- runner
class _Unit:
    """Some trials of one configuration: optimizer, divergence bookkeeping and history."""

    def __init__(self, cfg: SearchConfig, dim: int, trials: Sequence[int]):
        self.cfg, self.trials = cfg, list(trials)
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

    def result(self) -> dict:
        r = self.returns
        cnt = np.sum(np.isfinite(r), axis=2)
        mean_ret = np.where(cnt > 0, np.nansum(r, axis=2) / np.maximum(cnt, 1), np.nan)
        for t in np.flatnonzero(self.diverged_at >= 0):
            mean_ret[t, self.diverged_at[t]:] = np.nan
        return {"trials": self.trials, "returns": r, "mean_return": mean_ret, "mu": self.mu,
                "sigma": self.sigma, "diverged_at": self.diverged_at,
                "best_return": self.best_return, "best_theta": self.best_theta,
                "best_iteration": self.best_iteration}


def run_trials(units: Sequence[tuple[SearchConfig, Sequence[int]]],
               evaluate: Callable[[np.ndarray], np.ndarray], dim: int,
               progress: bool = False) -> list[dict]:
    """Run (configuration, trial indices) units side by side; each iteration is one batched
    ``evaluate`` call on every unit's samples. Returns one partial result per unit (arrays over
    its trials, for :func:`merge_trials`)."""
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


def merge_trials(cfg: SearchConfig, parts: Sequence[dict]) -> dict:
    """One configuration's result from partial results covering each of its trials once.

    Returns returns (trials, iterations, episodes) (NaN after divergence), mean_return
    (trials, iterations), mu and sigma (trials, iterations + 1, D), diverged_at (trials,), and
    the best episode over all trials (best_return, best_theta; the first one found on ties,
    in the order iteration, trial, episode)."""
    order = [(t, p, k) for p in parts for k, t in enumerate(p["trials"])]
    order.sort(key=lambda x: x[0])
    if [t for t, _, _ in order] != list(range(cfg.trials)):
        raise InputError(f"{cfg.name}: partial results cover trials {[t for t, _, _ in order]}, "
                         f"need each of 0..{cfg.trials - 1} once")

    def stack(key):
        return np.stack([p[key][k] for _, p, k in order])

    best_return, best_it = stack("best_return"), stack("best_iteration")
    best_theta = stack("best_theta")
    out = {"config": asdict(cfg), "name": cfg.name, "returns": stack("returns"),
           "mean_return": stack("mean_return"), "mu": stack("mu"), "sigma": stack("sigma"),
           "diverged_at": stack("diverged_at"), "best_return": -np.inf,
           "best_theta": np.zeros(best_theta.shape[1])}
    found = np.flatnonzero(best_it >= 0)
    if found.size:
        top = max(best_return[found])
        t = min((int(best_it[i]), int(i)) for i in found if best_return[i] == top)[1]
        out["best_return"], out["best_theta"] = float(best_return[t]), best_theta[t].copy()
    return out


def run_many(configs: Sequence[SearchConfig], evaluate: Callable[[np.ndarray], np.ndarray],
             dim: int, progress: bool = False) -> list[dict]:
    """Run several configurations (all their trials) side by side, one batched ``evaluate``
    call per iteration; one :func:`merge_trials` result per configuration."""
    parts = run_trials([(c, range(c.trials)) for c in configs], evaluate, dim, progress)
    return [merge_trials(c, [p]) for c, p in zip(configs, parts, strict=True)]
