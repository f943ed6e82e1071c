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

from robokit.errors import InputError
from spinbot.dataset import Dataset
from spinbot.identification.lsq import evaluate, fit
from spinbot.identification.terms import TERM_TABLE, TERMS

ALPHA, MIN_GAIN, MIN_EFFECT = 0.01, 0.05, 0.002


def torque_filter(window: int, order: int, dt: float) -> np.ndarray:
    """The filter the Savitzky-Golay second derivative applies to the accelerations of a log
    whose torques are held over each period (zero-order hold, as ``spinbot generate`` logs):
    the derivative kernel c2 factors exactly as c2 = d2 * s2 with d2 = [1, -2, 1] / dt^2, and
    d2 q at t_k is (a_{k-1} + a_k) / 2 for piecewise-constant accelerations a_k. So the torques
    that match the derived qdd are s2 * (u_{k-1} + u_k) / 2: that kernel, length window."""
    from scipy.signal import savgol_coeffs

    c2 = savgol_coeffs(window, order, deriv=2, delta=dt, use="conv")
    s2, rem = np.polydiv(c2, np.array([1.0, -2.0, 1.0]) / dt**2)
    return np.convolve(s2, [0.5, 0.5])


def parallel_filter(ds: Dataset) -> Dataset:
    """When qd, qdd were derived from the positions (Savitzky-Golay): ``ds`` with its torques
    passed through the filter the derivative applies (:func:`torque_filter`) and the
    half-window at each end of every trajectory dropped (where the filter is not a
    convolution); else ``ds``."""
    from spinbot.identification.signals import derived_from_positions, log_dt

    how = derived_from_positions(ds)
    if not how:
        return ds
    window, order = int(how.get("window", 21)), int(how.get("order", 3))
    h = torque_filter(window, order, log_dt(ds))
    half = window // 2
    u, keep = ds.u.copy(), np.zeros(len(ds), dtype=bool)
    for k in ds.trajectories():
        idx = np.flatnonzero(ds.traj == k)
        if len(idx) <= 2 * half + 1:
            continue
        # SG2(q)[k] = (h * a)[k + half - 1] for a held a (full convolution)
        full = np.stack([np.convolve(ds.u[idx, j], h, mode="full") for j in range(3)], axis=1)
        inner = np.arange(half, len(idx) - half)
        u[idx[inner]] = full[inner + half - 1]
        keep[idx[inner]] = True
    return dataclasses.replace(ds.select(keep), u=u[keep])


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


def _compare(fits, test, with_terms, without, term, *, alpha, min_gain, min_effect,
             scale) -> dict:
    """The nested test of ``term``: the model ``with_terms`` against ``without`` (not passed
    when the training data cannot determine the larger model)."""
    try:
        big, small = fits(with_terms), fits(without)
    except InputError as exc:
        return {"term": term, "model": list(with_terms), "against": list(without),
                "undetermined": str(exc), "wald": None, "p_value": 1.0, "significant": False,
                "max_abs_t": None, "test_rmse": [], "passes": False}
    params = TERM_TABLE[term].params
    idx = [big.names.index(p) for p in params]
    stat, pval = wald(big, params)
    rm, base = evaluate(big, test), evaluate(small, test)
    drop = base - rm
    with np.errstate(divide="ignore", invalid="ignore"):
        rel = np.where(base > 0, drop / base, 0.0)
    matters = (rel >= min_gain) & (drop >= min_effect * scale)
    worse = (rel <= -min_gain) & (-drop >= min_effect * scale)
    return {
        "term": term, "model": list(with_terms), "against": list(without),
        "parameters": {p: float(big.theta[i]) for p, i in zip(params, idx, strict=True)},
        "stderr": {p: float(big.stderr[i]) for p, i in zip(params, idx, strict=True)},
        "wald": stat, "p_value": pval, "significant": bool(pval < alpha),
        "max_abs_t": float(np.max(np.abs(big.theta[idx]) / np.maximum(big.stderr[idx], 1e-300))),
        "test_rmse": rm.tolist(), "test_rmse_without": base.tolist(),
        "held_out_gain": rel.tolist(),
        "passes": bool(pval < alpha and np.any(matters) and not np.any(worse)),
    }


def term_support(train: Dataset, test: Dataset, *, coulomb_deadband: float = 0.0,
                 se: str = "hac", alpha: float = ALPHA, min_gain: float = MIN_GAIN,
                 min_effect: float = MIN_EFFECT, filtered: bool = True) -> list[dict]:
    """One record per grey-box term (module docstring): backward elimination from the model
    with every term, dropping the term that fails its nested test by the largest p-value until
    every remaining term passes; then each term's record compares the final model with and
    without it, and ``supported`` says whether it is in the final model."""
    if filtered:
        train, test = parallel_filter(train), parallel_filter(test)
    kw = {"alpha": alpha, "min_gain": min_gain, "min_effect": min_effect,
          "scale": np.std(test.u, axis=0)}
    cache: dict[tuple, object] = {}

    def fits(terms):
        key = tuple(t for t in TERMS if t in terms)
        if key not in cache:
            cache[key] = fit(train, key, coulomb_deadband=coulomb_deadband, se=se, warn=False)
        return cache[key]

    model = list(TERMS)
    while model:
        tests = [_compare(fits, test, model, [t for t in model if t != term], term, **kw)
                 for term in model]
        failed = [r for r in tests if not r["passes"]]
        if not failed:
            break
        model.remove(max(failed, key=lambda r: r["p_value"])["term"])
    rows = []
    for term in TERMS:
        if term in model:
            r = _compare(fits, test, model, [t for t in model if t != term], term, **kw)
        else:
            r = _compare(fits, test, [t for t in TERMS if t in model or t == term], model, term,
                         **kw)
        r["supported"] = term in model
        rows.append(r)
    return rows
