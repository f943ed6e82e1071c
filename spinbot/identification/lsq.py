"""Least squares of the Spinbot's linear model, streamed, with per-joint standard errors (5.1d).

Least squares never forms Phi^T Phi: the data is reduced chunk by chunk to the triangular
factor R_j of [Phi_j | y_j] of each joint j (a streaming QR, :class:`Accumulator`), so a dataset
of any size, in memory or in shards, is one pass with memory independent of its length; the
estimate is the SVD solution of the column-scaled stacked R, identical to ``numpy.linalg.lstsq``
on the stacked data up to rounding.

``weights='ols'`` (default) is the homework's estimate (Phi^T Phi)^-1 Phi^T y. ``'joint'`` is
feasible GLS: rows of joint j weighted by 1 / sigma_j^2, the per-joint residual variance,
re-estimated until the estimate stops changing. Either way the covariance is the sandwich with
one noise variance per joint (:mod:`spinbot.identification.covariance`): the joints' torques are
in different units and carry noise of different size, so one pooled variance would be wrong for
every parameter. ``se='hac'`` replaces the independent-samples meat by Newey-West's, robust to
the autocorrelation of residuals along a trajectory (in-memory data only).
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Sequence

import numpy as np

from robokit.errors import InputError
from spinbot.dataset import Dataset
from spinbot.identification import covariance
from spinbot.identification.result import Fit, finish
from spinbot.identification.terms import features, param_names, parse_terms

#: features or torques beyond this cannot be squared and summed in float64 (a Spinbot in SI
#: units is nowhere near it)
_MAX_VALUE = 1e150
WEIGHTS = ("ols", "joint")
#: feasible GLS: re-estimate the weights at most this often, until theta changes by < GLS_TOL
GLS_ITERATIONS, GLS_TOL = 50, 1e-10


def qr_update(R: np.ndarray, rows: np.ndarray) -> np.ndarray:
    """The triangular factor of [R; rows]."""
    if len(rows) == 0:
        return R
    stacked = np.vstack([R, rows]) if len(R) else np.asarray(rows, dtype=float)
    return np.linalg.qr(stacked, mode="r")


def _check_finite(ds: Dataset, phi: np.ndarray, u: np.ndarray) -> None:
    if (np.all(np.isfinite(phi)) and np.all(np.isfinite(u))
            and np.max(np.abs(phi), initial=0.0) < _MAX_VALUE
            and np.max(np.abs(u), initial=0.0) < _MAX_VALUE):
        return
    with np.errstate(over="ignore", invalid="ignore"):
        big = max(float(np.max(np.abs(a))) for a in (ds.q, ds.qd, ds.qdd, ds.u))
    raise InputError(f"the features overflow (largest |value| in the data {big:.3g}): the data "
                     "is not in SI units of a Spinbot; rescale it")


def solve(Rs: Sequence[np.ndarray], w: np.ndarray, p: int) -> dict:
    """Weighted least squares from per-joint triangular factors: theta, P = (sum_j w_j
    Phi_j^T Phi_j)^+, the parameters the data does not determine, rank and condition number
    (of the column-scaled, weighted Phi)."""
    R = qr_update(np.zeros((0, p + 1)), np.vstack([math.sqrt(w[j]) * r for j, r in enumerate(Rs)]))
    if not np.all(np.isfinite(R)):
        raise InputError("the normal equations overflow: the data's values are too large "
                         "for a Spinbot in SI units; rescale it")
    R = np.vstack([R, np.zeros((max(p - R.shape[0], 0), p + 1))])
    Ra, rb = R[:p, :p], R[:p, p]
    scale = np.linalg.norm(Ra, axis=0)
    zero = scale == 0
    scale[zero] = 1.0
    A = Ra / scale
    u_, s, vt = np.linalg.svd(A)
    tol = (s.max() if s.size else 0.0) * max(R.shape[0], p) * np.finfo(float).eps
    big = s > tol
    coef = np.where(big, (u_.T @ rb) / np.where(big, s, 1.0), 0.0)
    theta = (vt.T @ coef) / scale
    inv = np.where(big, 1.0 / np.where(big, s, 1.0) ** 2, 0.0)
    P = ((vt.T * inv) @ vt) / np.outer(scale, scale)
    bad = np.any(np.abs(vt[~big]) > 1e-8, axis=0) | zero
    return {"theta": theta, "P": P, "bad": bad, "zero": zero, "rank": int(np.count_nonzero(big)),
            "cond": float(s.max() / s.min()) if s.min() > 0 else math.inf}


class Accumulator:
    """The least-squares problem of a stream of samples, in memory of O(p^2).

    Keeps, per joint, the triangular factor R_j of [Phi_j | y_j] (rows of joint j), updated by
    a QR of [R_j; new rows] per chunk; the residual of any theta follows from R_j exactly
    (no normal equations, no cancellation), and so does every per-joint statistic.
    """

    def __init__(self, terms: Sequence[str] = (), *, coulomb_deadband: float = 0.0):
        self.terms = parse_terms(terms)
        self.p = len(param_names(self.terms))
        self.deadband = float(coulomb_deadband) if "coulomb" in self.terms else 0.0
        self.fit_R = [np.zeros((0, self.p + 1)) for _ in range(3)]  # rows that are fitted
        self.all_R = [np.zeros((0, self.p + 1)) for _ in range(3)] if self.deadband else None
        self.n_rows = [0, 0, 0]
        self.n_samples = 0

    def add(self, ds: Dataset) -> Accumulator:
        if not isinstance(ds, Dataset):
            raise InputError(f"expected a spinbot Dataset, got {type(ds).__name__}")
        if len(ds) == 0:
            return self
        phi = features(ds.q, ds.qd, ds.qdd, self.terms)
        u = np.asarray(ds.u, dtype=float)
        _check_finite(ds, phi, u)
        keep = np.abs(ds.qd) >= self.deadband if self.deadband else None
        for j in range(3):
            block = np.column_stack([phi[:, j, :], u[:, j]])
            rows = block if keep is None else block[keep[:, j]]
            self.fit_R[j] = qr_update(self.fit_R[j], rows)
            self.n_rows[j] += len(rows)
            if self.all_R is not None:
                self.all_R[j] = qr_update(self.all_R[j], block)
        self.n_samples += len(ds)
        return self

    def merge(self, other: Accumulator) -> Accumulator:
        """Combine two accumulators of the same model (e.g. from parallel shards)."""
        if other.terms != self.terms or other.deadband != self.deadband:
            raise ValueError("accumulators of different models")
        for j in range(3):
            self.fit_R[j] = qr_update(self.fit_R[j], other.fit_R[j])
            if self.all_R is not None:
                self.all_R[j] = qr_update(self.all_R[j], other.all_R[j])
            self.n_rows[j] += other.n_rows[j]
        self.n_samples += other.n_samples
        return self

    def every_row(self) -> Accumulator:
        """The same data with every row fitted (no Coulomb dead-band): for the RMSE over every
        sample of a held-out set."""
        plain = Accumulator(self.terms)
        plain.fit_R = list(self.all_R if self.all_R is not None else self.fit_R)
        plain.n_rows = [self.n_samples] * 3
        plain.n_samples = self.n_samples
        return plain

    def rmse(self, theta: np.ndarray) -> np.ndarray:
        """Per-joint RMSE of theta over all samples seen (N, N m, N)."""
        rs = self.all_R if self.all_R is not None else self.fit_R
        z = np.append(theta, -1.0)
        return np.array([np.linalg.norm(r @ z) for r in rs]) / math.sqrt(max(self.n_samples, 1))

    def grams(self) -> list[np.ndarray]:
        """Phi_j^T Phi_j of the fitted rows of each joint."""
        return [r[:, :self.p].T @ r[:, :self.p] for r in self.fit_R]

    def joint_variance(self, theta: np.ndarray, P: np.ndarray, w: np.ndarray) -> np.ndarray:
        """sigma_j^2: joint j's residual sum of squares over its degrees of freedom n_j - h_j,
        where h_j = w_j tr(P Phi_j^T Phi_j) is the joint's share of the parameters (the h_j sum
        to the rank)."""
        z = np.append(theta, -1.0)
        rss = np.array([float(np.sum((r @ z) ** 2)) for r in self.fit_R])
        lev = np.array([w[j] * float(np.sum(P * g)) for j, g in enumerate(self.grams())])
        dof = np.maximum(np.array(self.n_rows, dtype=float) - lev, 1.0)
        return rss / dof

    def fit(self, weights: str = "ols") -> Fit:
        """The least-squares fit of everything added so far (``weights``: see the module)."""
        if weights not in WEIGHTS:
            raise InputError(f"weights must be one of {', '.join(WEIGHTS)}, got {weights!r}")
        if sum(self.n_rows) <= self.p:
            raise InputError(f"{sum(self.n_rows)} equations for {self.p} parameters: too few "
                             "samples")
        with np.errstate(all="ignore"):
            w = np.ones(3)
            sol = solve(self.fit_R, w, self.p)
            sigma2 = self.joint_variance(sol["theta"], sol["P"], w)
            if weights == "joint":
                sol, sigma2, w = self._gls(sol, sigma2)
            cov = covariance.sandwich(sol["P"], covariance.per_joint_meat(self.grams(), sigma2, w),
                                      sol["bad"])
        return self._result(sol, cov, sigma2, weights)

    def _gls(self, sol: dict, sigma2: np.ndarray):
        """Feasible GLS: weights 1 / sigma_j^2 from the previous estimate's residuals, iterated
        to a fixed point (sigma_j^2 floored at 1e-24 of the largest, for noise-free joints)."""
        w = np.ones(3)
        for _ in range(GLS_ITERATIONS):
            w = 1.0 / np.maximum(sigma2, max(float(sigma2.max()) * 1e-24, 1e-300))
            new = solve(self.fit_R, w, self.p)
            change = np.max(np.abs(new["theta"] - sol["theta"])
                            / np.maximum(np.abs(new["theta"]), 1e-300))
            sol, sigma2 = new, self.joint_variance(new["theta"], new["P"], w)
            if change < GLS_TOL:
                break
        return sol, sigma2, w

    def _result(self, sol: dict, cov: np.ndarray, sigma2: np.ndarray, weights: str) -> Fit:
        names = param_names(self.terms)
        unexcited = [names[i] for i in np.flatnonzero(sol["zero"])]
        theta = sol["theta"]
        return finish(Fit(
            terms=self.terms, names=tuple(names), theta=theta, stderr=covariance.stderr(cov),
            cov=cov, rmse=self.rmse(theta), n_samples=self.n_samples, cond=sol["cond"],
            rank=sol["rank"], info={"unexcited": unexcited} if unexcited else {},
            noise_std=np.sqrt(sigma2), weights=weights,
        ))


def _chunks(ds) -> Iterable[Dataset]:
    if isinstance(ds, Dataset):
        return [ds]
    if ds is None or isinstance(ds, (str, bytes, np.ndarray, dict)) or not hasattr(ds, "__iter__"):
        raise InputError(f"fit needs a spinbot Dataset or an iterable of Dataset chunks, got "
                         f"{type(ds).__name__}")
    return ds


def fit(ds: Dataset | Iterable[Dataset], model: str | Sequence[str] = "rigid", *,
        coulomb_deadband: float = 0.0, weights: str = "ols", se: str = "iid",
        hac_lags: int | None = None, warn: bool = True) -> Fit:
    """Least-squares fit of a model ('rigid', 'friction', 'full' or a term list) to a dataset
    or to an iterable of dataset chunks (streamed: memory does not grow with the data).

    Args:
      ds: the data, or chunks of it.
      model: the model or terms.
      coulomb_deadband: with Coulomb terms, drop joint rows whose |qd| is below this
        [m/s, rad/s]: near zero velocity friction is not sign(qd) (stiction, or MuJoCo's
        regularized friction cone), so those samples bias every parameter.
      weights: 'ols' (the homework's estimate) or 'joint' (feasible GLS).
      se: 'iid' or 'hac' (Newey-West; needs a Dataset in memory); hac_lags: its lags
        (default: Newey-West's rule, floor(4 (n/100)^(2/9)) for n samples per trajectory).
      warn: add the errors-in-variables warning when qd, qdd look derived from noisy positions.
    """
    from spinbot.identification.signals import noise_warnings

    if se not in covariance.SE_KINDS:
        raise InputError(f"se must be one of {', '.join(covariance.SE_KINDS)}, got {se!r}")
    acc = Accumulator(parse_terms(model), coulomb_deadband=coulomb_deadband)
    for chunk in _chunks(ds):
        acc.add(chunk)
    f = acc.fit(weights)
    if se == "hac":
        if not isinstance(ds, Dataset):
            raise InputError("--se hac needs the dataset in memory (a file, not chunks or shards)")
        f = hac(f, ds, acc, hac_lags)
    if warn and isinstance(ds, Dataset):
        extra = noise_warnings(ds, f)
        if extra:
            f = finish(f, extra)
    return f


def hac(f: Fit, ds: Dataset, acc: Accumulator, lags: int | None = None) -> Fit:
    """``f`` with Newey-West standard errors from the per-sample scores of ``ds``."""
    import dataclasses

    if lags is None:
        lags = covariance.bartlett_lags(int(np.median(np.bincount(
            np.unique(ds.traj, return_inverse=True)[1]))))
    phi = features(ds.q, ds.qd, ds.qdd, f.terms)
    r = ds.u - phi @ f.theta
    if acc.deadband:
        r = r * (np.abs(ds.qd) >= acc.deadband)
    sigma2 = np.asarray(f.noise_std) ** 2
    w = np.ones(3) if f.weights == "ols" else 1.0 / np.maximum(
        sigma2, max(float(sigma2.max()) * 1e-24, 1e-300))
    with np.errstate(all="ignore"):
        sol = solve(acc.fit_R, w, acc.p)
        m = sum(acc.n_rows)
        meat = covariance.hac_meat(phi, r, w, ds.traj, lags) * m / max(m - sol["rank"], 1)
        cov = covariance.sandwich(sol["P"], meat, sol["bad"])
    return finish(dataclasses.replace(f, cov=cov, stderr=covariance.stderr(cov), se="hac",
                                      hac_lags=int(lags)))


def evaluate(f: Fit, ds: Dataset) -> np.ndarray:
    """Per-joint RMSE of a fit on a dataset."""
    return np.sqrt(np.mean((ds.u - f.predict(ds)) ** 2, axis=0))


def split_holdout(ds: Dataset, fraction: float = 0.3) -> tuple[Dataset, Dataset]:
    """Train/test split that respects time: the last trajectory is held out, or, with a single
    trajectory, its last ``fraction`` of samples (never a random split: samples are not i.i.d.)."""
    trajs = ds.trajectories()
    if len(trajs) > 1:
        test = ds.traj == trajs[-1]
    else:
        n = len(ds)
        cut = int(round(n * (1 - fraction)))
        test = np.arange(n) >= cut
    return ds.select(~test), ds.select(test)
