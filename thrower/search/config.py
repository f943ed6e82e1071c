"""The configuration of one episodic search: method, its hyperparameters, the protocol."""

from __future__ import annotations

import argparse
from dataclasses import dataclass

import numpy as np

from robokit.config import check_fields, option
from robokit.errors import InputError

#: every method, in the order of the comparison's table
METHODS = ("pg", "natural", "reps", "cmaes", "power", "pibb", "cem", "snes", "pgpe")
#: the methods whose update is a gradient step with a step size (they take ``shaping``)
GRADIENT_METHODS = ("pg", "natural")
BASELINES = ("none", "mean", "optimal")
#: how the gradient methods see the returns: raw (the course's), z-scores, rank utilities
SHAPINGS = ("raw", "zscore", "ranks")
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
        raise argparse.ArgumentTypeError(f"expected a number or 'none', got {text!r}") from None


def _step(default, help: str, unit: str = "1", **kw):
    return option(default, unit=unit, help=help, low=0, low_open=True, high=STEP_LIMIT, **kw)


@dataclass(frozen=True)
class SearchConfig:
    """One configuration of the episodic search (the homework's protocol by default).

    Every method searches over N(mu, diag sigma^2) from mu = 0, sigma = ``sigma0`` (CMA-ES
    over a full covariance); the fields a method does not use are ignored by it. Trial i draws
    from ``SeedSequence(seed).spawn(trials)[i]``."""

    method: str = option("pg", choices=METHODS,
                         help="optimizer: pg (vanilla policy gradient), natural (natural "
                              "gradient), reps (episodic REPS), cmaes (CMA-ES), power (PoWER), "
                              "pibb (PI2 black-box), cem (cross-entropy method), snes "
                              "(separable NES), pgpe (PGPE, symmetric sampling)")
    alpha: float = _step(0.1, "pg, natural: learning rate of the mean")
    baseline: str = option("mean", choices=BASELINES,
                           help="pg, natural: baseline subtracted from the returns: none, the "
                                "mean return, or the variance-optimal one per weight")
    shaping: str = option("raw", choices=SHAPINGS,
                          help="pg, natural: the returns the gradient sees: raw (the course's; "
                               "returns here are of size 1e5), zscore ((R - mean) / std per "
                               "iteration) or ranks (NES rank utilities, summing to 0)")
    learn_sigma: bool = option(False, help="pg, natural: also follow the gradient in sigma")
    alpha_sigma: float | None = _step(
        None, "pg, natural with --learn-sigma: learning rate of sigma; the sigma gradient's "
              "noise is of the order of the returns, so 0.01 is stable here where 0.4 is not",
        parse=_optional_float, default_text="--alpha", nullable=True)
    sigma0: float = _step(10.0, "initial exploration std per weight", unit="weight units")
    sigma_min: float = option(0.1, unit="weight units", low=0, low_open=True,
                              help="lower bound on an adapted sigma (pg/natural with "
                                   "--learn-sigma, reps, power, pibb, cem, pgpe); at most --sigma0")
    episodes: int = option(25, integer=True, low=1,
                           help="episodes (rollouts) per iteration; the population of cmaes and "
                                "snes; even for pgpe (pairs theta = mu +- epsilon)")
    iterations: int = option(100, integer=True, low=1, help="iterations per trial")
    trials: int = option(10, integer=True, low=1, help="independent trials")
    epsilon: float = option(0.5, unit="nats", low=0, low_open=True,
                            help="reps: KL bound per iteration")
    temperature: float = option(10.0, unit="1", low=0, low_open=True,
                                help="power, pibb: h in the weights exp(-h (R_max - R) / "
                                     "(R_max - R_min)) (Stulp and Sigaud's 10)")
    power_best: int = option(10, integer=True, low=1,
                             help="power: the best rollouts, of this and every earlier iteration, "
                                  "that the importance-sampled update averages (Kober and "
                                  "Peters' 10)")
    adapt_sigma: bool = option(True, help="power, pibb: refit sigma from the weighted samples "
                                          "about the old mean (PoWER's exploration update, "
                                          "PI2-CMA's diagonal); --no-adapt-sigma keeps sigma0")
    elite_fraction: float = option(0.2, unit="1", low=0, low_open=True, high=1,
                                   help="cem: fraction of each iteration's episodes kept as "
                                        "elites (at least one)")
    smoothing: float = option(0.7, unit="1", low=0, low_open=True, high=1,
                              help="cem: mu, sigma <- (1 - a) old + a elite estimate (de Boer "
                                   "et al.'s 0.7; 1: no smoothing)")
    cem_noise: float = option(0.0, unit="weight units", low=0,
                              help="cem: extra std added in quadrature to the refitted sigma "
                                   "each iteration (Szita and Lorincz's noisy CEM; 0: plain CEM)")
    eta_mu: float = _step(1.0, "snes: learning rate of the mean (Schaul et al.'s 1)")
    eta_sigma: float | None = _step(
        None, "snes: learning rate of log sigma", parse=_optional_float, nullable=True,
        default_text="(3 + ln d) / (5 sqrt d), 0.27 for the 10 weights")
    pgpe_alpha: float = _step(0.2, "pgpe: learning rate of the mean (Sehnke et al.'s 0.2)")
    pgpe_alpha_sigma: float = _step(0.1, "pgpe: learning rate of sigma (Sehnke et al.'s 0.1)")
    pgpe_baseline_decay: float = option(0.9, unit="1", low=0, high=1, high_open=True,
                                        help="pgpe: b <- d b + (1 - d) mean return, the moving "
                                             "baseline of the sigma update")
    seed: int = option(0, integer=True, low=0,
                       help="master seed (>= 0); trial i uses SeedSequence(seed).spawn(trials)[i]")
    label: str = option("", cli=False, help="name in figures (default: from the settings)")

    def __post_init__(self):
        if self.method not in METHODS:
            raise InputError(f"unknown method {self.method!r}; use one of {', '.join(METHODS)}")
        if self.baseline not in BASELINES:
            raise InputError(f"unknown baseline {self.baseline!r}; use {', '.join(BASELINES)}")
        if self.shaping not in SHAPINGS:
            raise InputError(f"unknown shaping {self.shaping!r}; use {', '.join(SHAPINGS)}")
        for name in ("learn_sigma", "adapt_sigma"):
            if not isinstance(getattr(self, name), bool | np.bool_):
                raise InputError(f"{name} must be True or False, got {getattr(self, name)!r}")
        check_fields(self)
        if self.sigma_min > self.sigma0:
            raise InputError(f"sigma_min ({self.sigma_min:g}) must be <= sigma0 "
                             f"({self.sigma0:g}): it is a lower bound on the exploration std, "
                             "which starts at sigma0")
        if self.method in ("cmaes", "snes", "cem", "pibb", "power") and self.episodes < 2:
            raise InputError(f"{self.method} needs at least 2 episodes per iteration")
        if self.method == "pgpe" and self.episodes % 2:
            raise InputError(f"pgpe needs an even number of episodes (pairs mu +- epsilon), "
                             f"got {self.episodes}")
        if not isinstance(self.label, str):
            raise InputError(f"label must be a string, got {self.label!r}")

    @property
    def name(self) -> str:
        if self.label:
            return self.label
        if self.method in GRADIENT_METHODS:
            s = "fixed sigma"
            if self.learn_sigma:
                s = ("learned sigma" if self.alpha_sigma is None
                     else f"learned sigma (alpha_sigma={self.alpha_sigma:g})")
            shaped = "" if self.shaping == "raw" else f" {self.shaping}"
            return f"{self.method} alpha={self.alpha:g} baseline={self.baseline}{shaped} {s}"
        return self.method

    @property
    def budget(self) -> int:
        """Episodes per trial."""
        return self.iterations * self.episodes

    def trial_seeds(self) -> list[np.random.SeedSequence]:
        """The seed of every trial: ``SeedSequence(seed).spawn(trials)``."""
        return np.random.SeedSequence(self.seed).spawn(self.trials)
