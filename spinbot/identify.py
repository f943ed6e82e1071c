"""Identify the Spinbot's inverse dynamics (5.1c-f): :func:`identify` is the entry point of
``spinbot identify``; the jobs live in :mod:`spinbot.identification` (this module re-exports
their public names for existing callers)."""

from __future__ import annotations

import dataclasses

from robokit.errors import InputError
from spinbot.dataset import Dataset
from spinbot.identification.compare import CompareConfig, compare_methods
from spinbot.identification.config import METHODS, IdentifyConfig
from spinbot.identification.covariance import SE_KINDS
from spinbot.identification.iv import fit_iv, simulate_reference
from spinbot.identification.lsq import WEIGHTS, Accumulator, evaluate, fit, split_holdout
from spinbot.identification.result import G_NOMINAL, Fit, g_z, verdicts
from spinbot.identification.signals import differentiate, log_dt, noise_warnings, position_noise
from spinbot.identification.terms import (
    MODELS,
    TERM_TABLE,
    TERMS,
    Term,
    design_matrix,
    features,
    model_name,
    param_names,
    param_units,
    parse_terms,
)
from spinbot.identification.termtest import term_support

__all__ = [
    "G_NOMINAL", "METHODS", "MODELS", "SE_KINDS", "TERMS", "TERM_TABLE", "WEIGHTS", "Accumulator",
    "CompareConfig", "Fit", "IdentifyConfig", "InputError", "Term", "compare_methods",
    "design_matrix", "differentiate", "evaluate", "features", "fit", "fit_iv", "g_z", "identify",
    "log_dt", "model_name", "noise_warnings", "param_names", "param_units", "parse_terms",
    "position_noise", "simulate_reference", "split_holdout", "term_support", "verdicts",
]


def fit_with(ds: Dataset, cfg: IdentifyConfig) -> Fit:
    """One fit of ``ds`` as ``cfg`` says (method, weights, standard errors)."""
    if cfg.method == "iv":
        return fit_iv(ds, cfg.terms, iterations=cfg.iv_iterations, tol=cfg.iv_tol,
                      weights=cfg.weights, se=cfg.se, hac_lags=cfg.hac_lags)
    return fit(ds, cfg.terms, coulomb_deadband=cfg.deadband, weights=cfg.weights, se=cfg.se,
               hac_lags=cfg.hac_lags)


def identify(ds: Dataset, cfg: IdentifyConfig, *, test: Dataset | None = None,
             test_label: str | None = None) -> tuple[Fit, dict]:
    """Identify ``ds`` as ``cfg`` says: (fit, result record). The record holds the fit, the
    held-out RMSE (``test``, default the last trajectory or the last 30% of one) and, for
    least squares, which grey-box terms the data supports."""
    if not isinstance(ds, Dataset) or not isinstance(cfg, IdentifyConfig):
        raise InputError("identify needs a spinbot Dataset and an IdentifyConfig, got "
                         f"{type(ds).__name__} and {type(cfg).__name__}")
    if cfg.differentiate == "savgol":
        ds = differentiate(ds, cfg.savgol_window, cfg.savgol_order)
        if test is not None:
            test = differentiate(test, cfg.savgol_window, cfg.savgol_order)
    if test is not None:
        train, label = ds, test_label or "test file"
    else:
        train, test = split_holdout(ds)
        label = "held-out: " + ("last trajectory" if len(ds.trajectories()) > 1
                                else "last 30% of samples")
    f = fit_with(ds, cfg)
    fit_train = f if train is ds else fit_with(train, cfg)
    f = dataclasses.replace(f, test_rmse=evaluate(fit_train, test))
    result = f.to_dict()
    result["test"] = label
    if cfg.method == "ls":
        result["term_support"] = term_support(train, test, coulomb_deadband=cfg.deadband)
    return f, result
