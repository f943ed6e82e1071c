"""Least-squares and grey-box identification of the Spinbot's inverse dynamics (5.1c-f).

The homework's (rigid) model is linear in theta = [m1, m2, (m1 + m2) g]:

    u = phi(q, qd, qdd) theta,   phi = [[qdd1, qdd1, 1],
                                        [0, 2 qd3 qd2 q3 + q3^2 qdd2, 0],
                                        [0, qdd3 - q3 qd2^2, 0]]

Stacking N samples gives Phi (3N x 3) and y (3N). Grey-box terms add columns:

* ``viscous``: b_j qd_j on joint j (3 parameters),
* ``coulomb``: F_j sign(qd_j) on joint j (3 parameters),
* ``rotor``:   I2 qdd2 on joint 2 (1 parameter),
* ``offset``:  a constant c_j on joints 2 and 3 (joint 1's constant is (m1+m2) g already).

Solved by ``numpy.linalg.lstsq`` (SVD) on column-scaled Phi, never an explicit inverse.
Standard errors are the classical OLS ones, sigma^2 (Phi^T Phi)^-1 from the SVD, which assume
independent residuals of one variance; parameters the data does not excite get an infinite
standard error and a verdict.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np

from robokit.errors import InputError
from spinbot.dataset import Dataset

TERMS = ("viscous", "coulomb", "rotor", "offset")
MODELS = {
    "rigid": (),
    "friction": ("viscous", "coulomb"),
    "full": ("viscous", "coulomb", "rotor", "offset"),
}
G_NOMINAL = 9.81


def parse_terms(model: str | Sequence[str]) -> tuple[str, ...]:
    """A model name (rigid, friction, full) or a comma list of TERMS -> the term tuple."""
    if isinstance(model, str):
        if model in MODELS:
            return MODELS[model]
        parts = [p.strip() for p in model.split(",") if p.strip()]
    else:
        parts = list(model)
    bad = [p for p in parts if p not in TERMS]
    if bad:
        raise InputError(
            f"unknown model {model!r}; use one of {', '.join(MODELS)} or a comma list of "
            f"{', '.join(TERMS)}"
        )
    return tuple(t for t in TERMS if t in parts)


def param_names(terms: Sequence[str]) -> list[str]:
    names = ["m1", "m2", "(m1+m2)g"]
    for t in terms:
        if t == "viscous":
            names += ["b1", "b2", "b3"]
        elif t == "coulomb":
            names += ["F1", "F2", "F3"]
        elif t == "rotor":
            names += ["I2"]
        elif t == "offset":
            names += ["c2", "c3"]
    return names


def features(q: np.ndarray, qd: np.ndarray, qdd: np.ndarray, terms: Sequence[str] = ()) -> np.ndarray:
    """Feature blocks phi, shape (N, 3, p): u[n] = phi[n] @ theta."""
    q, qd, qdd = (np.atleast_2d(np.asarray(a, dtype=float)) for a in (q, qd, qdd))
    n = q.shape[0]
    cols = []

    def col(j1=0.0, j2=0.0, j3=0.0):
        c = np.zeros((n, 3))
        c[:, 0], c[:, 1], c[:, 2] = j1, j2, j3
        cols.append(c)

    q3, qd2, qd3 = q[:, 2], qd[:, 1], qd[:, 2]
    col(j1=qdd[:, 0])
    col(j1=qdd[:, 0], j2=2 * qd3 * qd2 * q3 + q3**2 * qdd[:, 1], j3=qdd[:, 2] - q3 * qd2**2)
    col(j1=1.0)
    for t in terms:
        if t == "viscous":
            col(j1=qd[:, 0]), col(j2=qd[:, 1]), col(j3=qd[:, 2])
        elif t == "coulomb":
            s = np.sign(qd)
            col(j1=s[:, 0]), col(j2=s[:, 1]), col(j3=s[:, 2])
        elif t == "rotor":
            col(j2=qdd[:, 1])
        elif t == "offset":
            col(j2=1.0), col(j3=1.0)
    return np.stack(cols, axis=-1)


def design_matrix(ds: Dataset, terms: Sequence[str] = ()) -> tuple[np.ndarray, np.ndarray]:
    """Phi (3N, p) and y (3N,), rows ordered sample by sample (u1, u2, u3 of sample 0, ...)."""
    phi = features(ds.q, ds.qd, ds.qdd, terms)
    return phi.reshape(-1, phi.shape[-1]), ds.u.reshape(-1)


@dataclass
class Fit:
    """An identified model."""

    terms: tuple[str, ...]
    names: list[str]
    theta: np.ndarray
    stderr: np.ndarray
    rmse: np.ndarray  # per joint, on the fitting data
    n_samples: int
    cond: float
    rank: int
    verdicts: list[str] = field(default_factory=list)
    test_rmse: np.ndarray | None = None

    @property
    def model(self) -> str:
        for name, t in MODELS.items():
            if t == self.terms:
                return name
        return ",".join(self.terms)

    @property
    def m1(self) -> float:
        return float(self.theta[0])

    @property
    def m2(self) -> float:
        return float(self.theta[1])

    @property
    def g(self) -> float:
        s = self.theta[0] + self.theta[1]
        return float(self.theta[2] / s) if s != 0 else math.nan

    @property
    def g_stderr(self) -> float:
        """Delta-method standard error of g = theta3 / (theta1 + theta2)."""
        s = self.theta[0] + self.theta[1]
        if s == 0:
            return math.nan
        grad = np.zeros(len(self.theta))
        grad[0] = grad[1] = -self.theta[2] / s**2
        grad[2] = 1.0 / s
        cov = self._cov[:3, :3]
        if not np.all(np.isfinite(cov)):
            return math.inf
        return float(np.sqrt(grad[:3] @ cov @ grad[:3]))

    _cov: np.ndarray = field(default=None, repr=False)

    def predict(self, ds: Dataset) -> np.ndarray:
        """Predicted u (N, 3) on a dataset."""
        return features(ds.q, ds.qd, ds.qdd, self.terms) @ self.theta

    def to_dict(self) -> dict:
        out = {
            "model": self.model,
            "terms": list(self.terms),
            "n_samples": self.n_samples,
            "theta": self.theta.tolist(),
            "names": self.names,
            "stderr": self.stderr.tolist(),
            "m1": self.m1,
            "m2": self.m2,
            "g": self.g,
            "g_stderr": self.g_stderr,
            "rmse": self.rmse.tolist(),
            "cond": self.cond,
            "rank": self.rank,
            "verdicts": self.verdicts,
            "parameters": {n: {"value": float(v), "stderr": float(e)}
                           for n, v, e in zip(self.names, self.theta, self.stderr, strict=True)},
        }
        if self.test_rmse is not None:
            out["test_rmse"] = self.test_rmse.tolist()
        return out


def fit(ds: Dataset, model: str | Sequence[str] = "rigid", *, coulomb_deadband: float = 0.0) -> Fit:
    """Least-squares fit of a model ('rigid', 'friction', 'full' or a term list) to a dataset.

    Args:
      ds: the data.
      model: the model or terms.
      coulomb_deadband: with Coulomb terms, drop joint rows whose |qd| is below this
        [m/s, rad/s]: near zero velocity friction is not sign(qd) (stiction, or MuJoCo's
        regularized friction cone), so those samples bias every parameter.
    """
    terms = parse_terms(model)
    Phi, y = design_matrix(ds, terms)
    keep = np.ones(len(y), bool)
    if "coulomb" in terms and coulomb_deadband > 0:
        keep = np.abs(ds.qd.reshape(-1)) >= coulomb_deadband
    Phi_k, y_k = Phi[keep], y[keep]
    p = Phi.shape[1]
    if len(y_k) <= p:
        raise InputError(f"{len(y_k)} equations for {p} parameters: too few samples")
    # scale columns for a well-posed SVD and an honest condition number
    scale = np.linalg.norm(Phi_k, axis=0)
    zero = scale == 0
    scale[zero] = 1.0
    A = Phi_k / scale
    theta_s, _, rank, sv = np.linalg.lstsq(A, y_k, rcond=None)
    theta = theta_s / scale
    resid = y_k - Phi_k @ theta
    dof = max(len(y_k) - rank, 1)
    sigma2 = float(resid @ resid) / dof
    # covariance from the SVD: (A^T A)^+ = V diag(1/s^2) V^T, back in theta units
    _, s, vt = np.linalg.svd(A, full_matrices=False)
    tol = s.max() * max(A.shape) * np.finfo(float).eps
    cov = sigma2 * _pinv_cov(vt, s, tol) / np.outer(scale, scale)
    stderr = np.sqrt(np.clip(np.diag(cov), 0, None))
    cond = float(s.max() / s.min()) if s.min() > 0 else math.inf
    u_hat = (Phi @ theta).reshape(-1, 3)
    rmse = np.sqrt(np.mean((ds.u - u_hat) ** 2, axis=0))
    f = Fit(terms, param_names(terms), theta, stderr, rmse, len(ds), cond, int(rank), _cov=cov)
    f.verdicts = verdicts(f, zero_columns=[f.names[i] for i in np.flatnonzero(zero)])
    return f


def _pinv_cov(vt: np.ndarray, s: np.ndarray, tol: float) -> np.ndarray:
    """(A^T A)^+ = V diag(1/s^2) V^T; parameters in unexcited directions get infinite variance."""
    inv = np.where(s > tol, 1.0 / np.maximum(s, tol) ** 2, 0.0)
    cov = (vt.T * inv) @ vt
    null = vt[s <= tol]
    bad = np.flatnonzero(np.any(np.abs(null) > 1e-8, axis=0))
    cov[bad, bad] = np.inf
    return cov


def verdicts(f: Fit, zero_columns: Sequence[str] = ()) -> list[str]:
    """Plain-language plausibility checks of an identified model."""
    out = []
    for name in zero_columns:
        out.append(f"{name} is not identifiable: the data does not excite its feature")
    if f.rank < len(f.theta) and not zero_columns:
        out.append(f"design matrix has rank {f.rank} < {len(f.theta)}: some parameters are not identifiable")
    if math.isfinite(f.cond) and f.cond > 1e8:
        out.append(f"ill-conditioned (condition number {f.cond:.2g}): estimates are unreliable")
    for name, v, e in ((f.names[0], f.m1, f.stderr[0]), (f.names[1], f.m2, f.stderr[1])):
        if v < 0:
            sig = "significantly " if math.isfinite(e) and v + 3 * e < 0 else ""
            out.append(f"{name} = {v:.4g} kg is {sig}negative: physically implausible")
    g, ge = f.g, f.g_stderr
    if math.isfinite(g):
        off = abs(g - G_NOMINAL)
        if off > 0.02 * G_NOMINAL:
            sig = (f"{off / ge:.1f} standard errors" if math.isfinite(ge) and ge > 0
                   else "standard error unknown")
            out.append(f"g = {g:.4g} m/s^2 is far from {G_NOMINAL} (off by {off:.3g}, {sig})")
    for name, v, e in zip(f.names[3:], f.theta[3:], f.stderr[3:], strict=True):
        if name[0] in "bFI" and v < 0 and math.isfinite(e) and v + 3 * e < 0:
            out.append(f"{name} = {v:.4g} is significantly negative: a dissipative term should be >= 0")
    if not out:
        out.append("plausible: positive masses, g near 9.81, all parameters identified")
    return out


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


def evaluate(f: Fit, ds: Dataset) -> np.ndarray:
    """Per-joint RMSE of a fit on a dataset."""
    return np.sqrt(np.mean((ds.u - f.predict(ds)) ** 2, axis=0))


def term_support(train: Dataset, test: Dataset, *, coulomb_deadband: float = 0.0) -> list[dict]:
    """Which grey-box terms the data supports.

    For each term: fit rigid + that term, and the full model without it; report the largest
    |t| statistic of its parameters and the held-out RMSE change when it is added. A term is
    supported when some parameter has |t| > 3 and adding it lowers the held-out error.
    """
    base = fit(train, "rigid")
    base_rmse = evaluate(base, test)
    rows = []
    for term in TERMS:
        f = fit(train, (term,), coulomb_deadband=coulomb_deadband)
        idx = [i for i, n in enumerate(f.names) if i >= 3]
        tstat = np.abs(f.theta[idx]) / np.where(f.stderr[idx] > 0, f.stderr[idx], np.inf)
        rm = evaluate(f, test)
        gain = float(np.sum(base_rmse**2) - np.sum(rm**2))
        rows.append({
            "term": term,
            "parameters": {f.names[i]: float(f.theta[i]) for i in idx},
            "max_abs_t": float(np.max(tstat)),
            "test_rmse": rm.tolist(),
            "test_rmse_rigid": base_rmse.tolist(),
            "supported": bool(np.max(tstat) > 3 and gain > 0),
        })
    return rows
