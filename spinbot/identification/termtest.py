"""Which grey-box terms the data supports: a nested-model test with a minimum effect size.

For each term T, the rigid model and rigid + T are fitted on the training data (least squares
with the per-joint sandwich covariance, :mod:`spinbot.identification.lsq`). T is supported when

1. its parameters are jointly significant: the Wald statistic theta_T^T cov_T^-1 theta_T of the
   nested model exceeds the chi-square quantile at level ``alpha`` (default 1 %), with the
   honest covariance (one noise variance per joint; Newey-West by default, since residuals
   along a trajectory are correlated), and
2. it matters on held-out data, joint by joint: on some joint the held-out RMSE falls by at
   least ``min_gain`` (default 5 %) of the rigid model's and by at least ``min_effect``
   (default 0.2 %) of that joint's torque variation (std of u_j), and no joint's held-out RMSE
   rises by as much.

When qd, qdd were derived from the positions by a Savitzky-Golay filter, the torques pass
through the same filter's smoothing first (parallel filtering, as in IDIM practice): the
derived accelerations are a smoothed version of the true ones, and a term must not be credited
for absorbing that mismatch.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
from scipy.stats import chi2

from spinbot.dataset import Dataset
from spinbot.identification.lsq import evaluate, fit
from spinbot.identification.terms import TERM_TABLE, TERMS

ALPHA, MIN_GAIN, MIN_EFFECT = 0.01, 0.05, 0.002


def parallel_filter(ds: Dataset) -> Dataset:
    """``ds`` with its torques smoothed like its derived qd, qdd (Savitzky-Golay smoothing of
    the same window and order, trajectory by trajectory), when they were derived; else ``ds``."""
    from scipy.signal import savgol_filter

    from spinbot.identification.signals import derived_from_positions

    how = derived_from_positions(ds)
    if not how:
        return ds
    window, order = int(how.get("window", 21)), int(how.get("order", 3))
    u = np.empty_like(ds.u)
    for k in ds.trajectories():
        idx = np.flatnonzero(ds.traj == k)
        if len(idx) < window:
            return ds
        u[idx] = savgol_filter(ds.u[idx], window, order, axis=0, mode="interp")
    return dataclasses.replace(ds, u=u)


def wald(f, params) -> tuple[float, float]:
    """(Wald statistic, p-value) of H0: the named parameters are zero."""
    idx = [f.names.index(p) for p in params]
    th, cov = f.theta[idx], f.cov[np.ix_(idx, idx)]
    if not np.all(np.isfinite(cov)):
        return 0.0, 1.0
    try:
        w = float(th @ np.linalg.solve(cov, th))
    except np.linalg.LinAlgError:
        w = float(th @ np.linalg.pinv(cov) @ th)
    if not math.isfinite(w) or w < 0:
        w = math.inf if math.isfinite(float(np.sum(th**2))) and np.any(th) else 0.0
    return w, float(chi2.sf(w, len(idx)))


def term_support(train: Dataset, test: Dataset, *, coulomb_deadband: float = 0.0,
                 se: str = "hac", alpha: float = ALPHA, min_gain: float = MIN_GAIN,
                 min_effect: float = MIN_EFFECT, filtered: bool = True) -> list[dict]:
    """One record per grey-box term: its parameters, Wald statistic and p-value, held-out
    RMSE per joint with and without it, and whether the data supports it (module docstring)."""
    if filtered:
        train, test = parallel_filter(train), parallel_filter(test)
    base = fit(train, "rigid", se=se)
    base_rmse = evaluate(base, test)
    scale = np.std(test.u, axis=0)
    rows = []
    for term in TERMS:
        f = fit(train, (term,), coulomb_deadband=coulomb_deadband, se=se)
        params = TERM_TABLE[term].params
        stat, pval = wald(f, params)
        rm = evaluate(f, test)
        drop = base_rmse - rm
        with np.errstate(divide="ignore", invalid="ignore"):
            rel = np.where(base_rmse > 0, drop / base_rmse, 0.0)
        gains = (rel >= min_gain) & (drop >= min_effect * scale)
        worse = bool(np.any((rel < -min_gain) & (-drop >= min_effect * scale)))
        rows.append({
            "term": term,
            "parameters": {p: float(f.theta[f.names.index(p)]) for p in params},
            "stderr": {p: float(f.stderr[f.names.index(p)]) for p in params},
            "wald": stat, "p_value": pval, "significant": bool(pval < alpha),
            "max_abs_t": float(np.max(np.abs(f.theta[[f.names.index(p) for p in params]])
                                      / np.maximum(f.stderr[[f.names.index(p) for p in params]],
                                                   1e-300))),
            "test_rmse": rm.tolist(),
            "test_rmse_rigid": base_rmse.tolist(),
            "held_out_gain": rel.tolist(),
            "supported": bool(pval < alpha and np.any(gains) and not worse),
        })
    return rows
