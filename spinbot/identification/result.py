"""The result of an identification: :class:`Fit` (immutable, strict-JSON-ready) and its
plain-language verdicts."""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from spinbot.dataset import Dataset
from spinbot.identification.terms import blocks, features, model_name, param_units

G_NOMINAL = 9.81
#: |g - 9.81| / s.e.(g) above which g is called inconsistent with 9.81 (a two-sided 95 % test)
#: and, above the second, far from it
G_Z = (1.96, 3.0)

@dataclass(frozen=True, eq=False)
class Fit:
    """An identified model (immutable).

    Attributes:
      terms: grey-box terms beyond the rigid body.
      names: parameter names, in the order of theta.
      theta: the estimate (p,); stderr its standard errors (inf: not identifiable).
      cov: covariance of theta (p, p).
      rmse: per-joint RMSE on the fitting data [N, N m, N].
      noise_std: per-joint residual standard deviation sigma_j [N, N m, N], each from that
        joint's residuals (degrees of freedom corrected by the joint's leverage): the noise
        model the standard errors come from.
      n_samples: samples fitted; cond: condition number of column-scaled Phi; rank: its rank.
      verdicts: plain-language plausibility checks.
      test_rmse: per-joint RMSE on held-out data, or None.
      method: 'ls' or 'iv'; info: method details (IV iterations, differentiation, ...).
      weights: 'ols' (the homework's unweighted estimate) or 'joint' (weighted by
        1 / sigma_j^2, iterated: feasible GLS).
      se: 'iid' (sandwich with one variance per joint, independent samples) or 'hac'
        (Newey-West, robust to autocorrelation along a trajectory); hac_lags its lags.
    """

    terms: tuple[str, ...]
    names: tuple[str, ...]
    theta: np.ndarray
    stderr: np.ndarray
    cov: np.ndarray
    rmse: np.ndarray
    n_samples: int
    cond: float
    rank: int
    verdicts: tuple[str, ...] = ()
    test_rmse: np.ndarray | None = None
    method: str = "ls"
    info: dict = dataclasses.field(default_factory=dict)
    noise_std: np.ndarray | None = None
    weights: str = "ols"
    se: str = "iid"
    hac_lags: int | None = None

    @property
    def model(self) -> str:
        return model_name(self.terms)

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
        grad = np.array([-self.theta[2] / s**2, -self.theta[2] / s**2, 1.0 / s])
        cov = self.cov[:3, :3]
        if not np.all(np.isfinite(cov)):
            return math.inf
        return float(np.sqrt(max(grad @ cov @ grad, 0.0)))

    def params(self) -> dict[str, float]:
        return dict(zip(self.names, (float(v) for v in self.theta), strict=True))

    def predict(self, ds: Dataset) -> np.ndarray:
        """Predicted u (N, 3) on a dataset."""
        return features(ds.q, ds.qd, ds.qdd, self.terms) @ self.theta

    def to_dict(self) -> dict:
        """Strict-JSON-ready: a value that is not finite is null, with the reason in
        ``undefined``."""
        undefined: dict[str, str] = {}

        def num(key: str, v: float, reason: str) -> float | None:
            v = float(v)
            if math.isfinite(v):
                return v
            undefined[key] = reason
            return None

        unexcited = "not identifiable: the data does not excite it"
        stderr = [num(f"stderr.{n}", e, unexcited) for n, e in zip(self.names, self.stderr,
                                                                     strict=True)]
        s = self.theta[0] + self.theta[1]
        g_reason = ("m1 + m2 = 0: g = (m1+m2)g / (m1 + m2) is undefined" if s == 0
                    else "not finite")
        out = {
            "model": self.model,
            "method": self.method,
            "terms": list(self.terms),
            "n_samples": self.n_samples,
            "theta": [float(v) for v in self.theta],
            "names": list(self.names),
            "stderr": stderr,
            "m1": self.m1,
            "m2": self.m2,
            "g": num("g", self.g, g_reason),
            "g_stderr": num("g_stderr", self.g_stderr,
                            g_reason if s == 0 else "a mass or (m1+m2)g is not identifiable"),
            "rmse": [float(v) for v in self.rmse],
            "noise_std": (None if self.noise_std is None
                          else [float(v) for v in self.noise_std]),
            "weights": self.weights,
            "se": self.se,
            "hac_lags": self.hac_lags,
            "cond": num("cond", self.cond, "the design matrix is rank deficient"),
            "rank": self.rank,
            "verdicts": list(self.verdicts),
            "parameters": {n: {"value": float(v), "stderr": e, "unit": u}
                           for n, v, e, u in zip(self.names, self.theta, stderr,
                                                 param_units(self.terms), strict=True)},
        }
        if self.test_rmse is not None:
            out["test_rmse"] = [num(f"test_rmse.{j + 1}", v, "not finite")
                                for j, v in enumerate(self.test_rmse)]
        if self.info:
            out["info"] = self.info
        out["undefined"] = undefined
        return out


def finish(f: Fit, extra: Sequence[str] = ()) -> Fit:
    zero_columns = f.info.get("unexcited", ())
    return dataclasses.replace(f, verdicts=tuple(verdicts(f, zero_columns, extra)))


def verdicts(f: Fit, zero_columns: Sequence[str] = (), extra: Sequence[str] = ()) -> list[str]:
    """Plain-language plausibility checks of an identified model; 'plausible' only when every
    check passes."""
    out = []
    for name in zero_columns:
        out.append(f"{name} is not identifiable: the data does not excite its feature")
    if f.rank < len(f.theta) and not zero_columns:
        out.append(f"design matrix has rank {f.rank} < {len(f.theta)}: some parameters are "
                   "not identifiable")
    if math.isfinite(f.cond) and f.cond > 1e8:
        out.append(f"ill-conditioned (condition number {f.cond:.2g}): estimates are unreliable")
    for name, v, e in ((f.names[0], f.m1, f.stderr[0]), (f.names[1], f.m2, f.stderr[1])):
        if v < 0:
            sig = "significantly " if math.isfinite(e) and v + 3 * e < 0 else ""
            out.append(f"{name} = {v:.4g} kg is {sig}negative: physically implausible")
        elif v == 0:
            out.append(f"{name} = 0 kg: not a physical mass (does the data carry torques?)")
    out.extend(_g_verdict(f.g, f.g_stderr))
    dissipative = {p for t in blocks(f.terms) if t.dissipative for p in t.params}
    for name, v, e in zip(f.names, f.theta, f.stderr, strict=True):
        if name in dissipative and v < 0 and math.isfinite(e) and v + 3 * e < 0:
            out.append(f"{name} = {v:.4g} is significantly negative: a dissipative term "
                       "should be >= 0")
    out.extend(extra)
    if not out:
        out.append("plausible: positive masses, g near 9.81, all parameters identified")
    return out


def g_z(f: Fit) -> float:
    """(g - 9.81) / s.e.(g): how many standard errors g is from Earth's gravity."""
    g, ge = f.g, f.g_stderr
    if not (math.isfinite(g) and math.isfinite(ge) and ge > 0):
        return math.nan
    return (g - G_NOMINAL) / ge


def _g_verdict(g: float, ge: float) -> list[str]:
    """g against 9.81 in units of its standard error. Within 2 % of 9.81 only more than three
    standard errors (and 0.1 %) counts; beyond 2 %, more than 1.96 standard errors is
    inconsistent (95 %), more than three far, fewer poorly determined."""
    if not math.isfinite(g):
        return ["g is undefined (m1 + m2 = 0): the data does not determine gravity"]
    off = abs(g - G_NOMINAL)
    known = math.isfinite(ge) and ge > 0
    z = off / ge if known else math.inf
    side = "below" if g < G_NOMINAL else "above"
    if off <= 0.02 * G_NOMINAL and not (known and z > G_Z[1] and off > 1e-3 * G_NOMINAL):
        return []
    if not known:
        return [f"g = {g:.4g} m/s^2 is far from {G_NOMINAL} (off by {off:.3g}, standard error "
                "unknown)"]
    if z > G_Z[1]:
        return [f"g = {g:.4g} +- {ge:.2g} m/s^2 is far from {G_NOMINAL} ({z:.1f} standard errors "
                f"{side})"]
    if z > G_Z[0]:
        return [f"g = {g:.4g} +- {ge:.2g} m/s^2 is {z:.1f} standard errors {side} {G_NOMINAL}: "
                "inconsistent with it at the 95 % level"]
    return [f"g = {g:.4g} +- {ge:.2g} m/s^2: {z:.1f} standard errors from {G_NOMINAL}, "
            "consistent with it but poorly determined by this data"]
