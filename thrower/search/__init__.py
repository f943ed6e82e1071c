"""Episodic policy search over DMP weights, behind one ask/tell protocol.

The family, one module per kind (each with its paper's update; see the classes' docstrings):

* :mod:`~thrower.search.gradient`: the episodic policy gradient (5.3b-e), the natural gradient
  (5.3f, with a learned sigma where it differs from the vanilla one), PGPE with symmetric
  sampling; fitness shaping (z-scores, rank utilities) for the gradient methods;
* :mod:`~thrower.search.weighted`: episodic REPS, PoWER, PI2 black-box (PI-BB), the
  cross-entropy method;
* :mod:`~thrower.search.es`: CMA-ES (the ``cma`` package) and the separable NES;
* :mod:`~thrower.search.runner`: the :class:`Optimizer` protocol, the runner over trials and the
  typed results (:class:`TrialResult`, :class:`SearchResult`);
* :mod:`~thrower.search.config`: :class:`SearchConfig`, every method's hyperparameters.
"""

from thrower.search.config import (
    BASELINES,
    GRADIENT_METHODS,
    METHODS,
    SHAPINGS,
    STEP_LIMIT,
    SearchConfig,
)
from thrower.search.es import CMAES, SNES, snes_eta_sigma
from thrower.search.gradient import (
    PGPE,
    NaturalGradient,
    PolicyGradient,
    baseline_value,
    grad_log_normal,
    log_normal,
    pg_gradient,
    rank_utilities,
    ranks,
    shape_returns,
)
from thrower.search.runner import (
    ADAPTS_SIGMA,
    DIVERGED_ABOVE,
    OPTIMIZERS,
    STEP_SIZE,
    Optimizer,
    SearchResult,
    TrialResult,
    adapts_sigma,
    make_optimizer,
    merge_trials,
    run_many,
    run_trials,
)
from thrower.search.weighted import (
    CEM,
    PIBB,
    REPS,
    PoWER,
    n_elites,
    reps_update,
    reps_weights,
    softmax_weights,
    weighted_fit,
)

__all__ = [
    "ADAPTS_SIGMA", "BASELINES", "CEM", "CMAES", "DIVERGED_ABOVE", "GRADIENT_METHODS", "METHODS",
    "OPTIMIZERS", "PGPE", "PIBB", "REPS", "SHAPINGS", "SNES", "STEP_LIMIT", "STEP_SIZE",
    "NaturalGradient", "Optimizer", "PoWER", "PolicyGradient", "SearchConfig", "SearchResult",
    "TrialResult", "adapts_sigma", "baseline_value", "grad_log_normal", "log_normal",
    "make_optimizer", "merge_trials", "n_elites", "pg_gradient", "rank_utilities", "ranks",
    "reps_update", "reps_weights", "run_many", "run_trials", "shape_returns", "snes_eta_sigma",
    "softmax_weights", "weighted_fit",
]
