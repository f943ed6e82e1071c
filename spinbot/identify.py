"""Least-squares, instrumental-variable and grey-box identification of the Spinbot's inverse
dynamics (5.1c-f).

The homework's (rigid) model is linear in theta = [m1, m2, (m1 + m2) g]:

    u = phi(q, qd, qdd) theta,   phi = [[qdd1, qdd1, 1],
                                        [0, 2 qd3 qd2 q3 + q3^2 qdd2, 0],
                                        [0, qdd3 - q3 qd2^2, 0]]

Stacking N samples gives Phi (3N x 3) and y (3N). Grey-box terms add columns; one table,
:data:`TERM_TABLE`, gives each term's parameter names, units and feature columns:

* ``viscous``: b_j qd_j on joint j (3 parameters),
* ``coulomb``: F_j sign(qd_j) on joint j (3 parameters),
* ``rotor``:   I2 qdd2 on joint 2 (1 parameter),
* ``offset``:  a constant c_j on joints 2 and 3 (joint 1's constant is (m1+m2) g already).

Least squares (``method='ls'``) never forms Phi^T Phi: the data is reduced chunk by chunk to
the triangular factor R of [Phi | y] (a streaming QR, :class:`Accumulator`), so a dataset of any
size, in memory or in shards, is one pass with memory independent of its length; the
estimate is the SVD solution of the column-scaled R, identical to ``numpy.linalg.lstsq`` on
the stacked data up to rounding. Standard errors are the classical OLS ones,
sigma^2 (Phi^T Phi)^-1, which assume independent residuals of one variance and error-free
regressors; parameters the data does not excite get an infinite standard error and a verdict.

With noisy positions (and hence noisy derived qd, qdd) least squares is biased (errors in
variables). ``method='iv'`` is the instrumental-variable method of robot identification
(IDIM-IV, Janot, Vandanjon and Gautier): the instruments are the regressors built from a
simulation of the identified model (MuJoCo, compiled with the current estimate through MjSpec)
driven by the dataset's recorded reference (q_des, qd_des), iterated to a fixed point.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass

import numpy as np

from robokit.config import option
from robokit.errors import InputError
from spinbot.dataset import Dataset

G_NOMINAL = 9.81
#: features or torques beyond this cannot be squared and summed in float64 (a Spinbot in SI
#: units is nowhere near it)
_MAX_VALUE = 1e150
METHODS = ("ls", "iv")
DIFFERENTIATE = ("none", "savgol")


# ---------------------------------------------------------------- the terms


def _joint_cols(n: int, j1=0.0, j2=0.0, j3=0.0) -> np.ndarray:
    c = np.zeros((n, 3))
    c[:, 0], c[:, 1], c[:, 2] = j1, j2, j3
    return c


def _rigid(q, qd, qdd):
    n = len(q)
    q3, qd2, qd3 = q[:, 2], qd[:, 1], qd[:, 2]
    return np.stack([
        _joint_cols(n, j1=qdd[:, 0]),
        _joint_cols(n, j1=qdd[:, 0], j2=2 * qd3 * qd2 * q3 + q3**2 * qdd[:, 1],
                    j3=qdd[:, 2] - q3 * qd2**2),
        _joint_cols(n, j1=1.0),
    ], axis=-1)


def _per_joint(values: np.ndarray) -> np.ndarray:
    """Column k acts on joint k only: (N, 3) values -> (N, 3 joints, 3 columns)."""
    return values[:, :, None] * np.eye(3)


@dataclass(frozen=True)
class Term:
    """One block of the linear model: its parameters and their feature columns.

    ``columns(q, qd, qdd)`` returns (N, 3 joints, len(params)): u[n] += columns[n] @ params.
    """

    name: str
    params: tuple[str, ...]
    units: tuple[str, ...]
    help: str
    columns: Callable[[np.ndarray, np.ndarray, np.ndarray], np.ndarray]
    dissipative: bool = False  # parameters that should be >= 0


#: every term of the model, in the order of theta; the rigid body always comes first
TERM_TABLE: dict[str, Term] = {t.name: t for t in (
    Term("rigid", ("m1", "m2", "(m1+m2)g"), ("kg", "kg", "N"),
         "the homework's point-mass model", _rigid),
    Term("viscous", ("b1", "b2", "b3"), ("N s/m", "N m s/rad", "N s/m"),
         "viscous friction b_j qd_j", lambda q, qd, qdd: _per_joint(qd), dissipative=True),
    Term("coulomb", ("F1", "F2", "F3"), ("N", "N m", "N"),
         "Coulomb friction F_j sign(qd_j)", lambda q, qd, qdd: _per_joint(np.sign(qd)),
         dissipative=True),
    Term("rotor", ("I2",), ("kg m^2",), "rotor inertia I2 qdd2 on joint 2",
         lambda q, qd, qdd: _joint_cols(len(q), j2=qdd[:, 1])[:, :, None], dissipative=True),
    Term("offset", ("c2", "c3"), ("N m", "N"), "constant offsets on joints 2 and 3",
         lambda q, qd, qdd: _per_joint(np.ones_like(q))[:, :, 1:]),
)}
#: the grey-box terms (everything but the rigid body)
TERMS = tuple(n for n in TERM_TABLE if n != "rigid")
MODELS = {
    "rigid": (),
    "friction": ("viscous", "coulomb"),
    "full": ("viscous", "coulomb", "rotor", "offset"),
}


def parse_terms(model: str | Sequence[str]) -> tuple[str, ...]:
    """A model name (rigid, friction, full) or a comma list of TERMS -> the term tuple."""
    if isinstance(model, str):
        if model in MODELS:
            return MODELS[model]
        parts = [p.strip() for p in model.split(",") if p.strip()]
    else:
        parts = list(model)
    bad = [p for p in parts if p not in TERMS]
    if bad or (isinstance(model, str) and not parts):
        raise InputError(
            f"unknown model {model!r}; use one of {', '.join(MODELS)} or a comma list of "
            f"{', '.join(TERMS)}"
        )
    twice = sorted({p for p in parts if parts.count(p) > 1})
    if twice:
        raise InputError(f"model {model!r} names {', '.join(twice)} twice; name each term once")
    return tuple(t for t in TERMS if t in parts)


def model_name(terms: Sequence[str]) -> str:
    for name, t in MODELS.items():
        if t == tuple(terms):
            return name
    return ",".join(terms)


def _blocks(terms: Sequence[str]) -> list[Term]:
    return [TERM_TABLE["rigid"], *(TERM_TABLE[t] for t in terms)]


def param_names(terms: Sequence[str]) -> list[str]:
    return [p for term in _blocks(terms) for p in term.params]


def param_units(terms: Sequence[str]) -> list[str]:
    return [u for term in _blocks(terms) for u in term.units]


def features(q: np.ndarray, qd: np.ndarray, qdd: np.ndarray, terms: Sequence[str] = ()) -> np.ndarray:
    """Feature blocks phi, shape (N, 3, p): u[n] = phi[n] @ theta."""
    q, qd, qdd = (np.atleast_2d(np.asarray(a, dtype=float)) for a in (q, qd, qdd))
    with np.errstate(over="ignore", invalid="ignore"):
        return np.concatenate([term.columns(q, qd, qdd) for term in _blocks(terms)], axis=-1)


def design_matrix(ds: Dataset, terms: Sequence[str] = ()) -> tuple[np.ndarray, np.ndarray]:
    """Phi (3N, p) and y (3N,), rows ordered sample by sample (u1, u2, u3 of sample 0, ...)."""
    phi = features(ds.q, ds.qd, ds.qdd, terms)
    return phi.reshape(-1, phi.shape[-1]), ds.u.reshape(-1)


# ---------------------------------------------------------------- configuration


@dataclass(frozen=True)
class IdentifyConfig:
    """How to identify a dataset (every field is a ``spinbot identify`` option)."""

    model: str = option("rigid", help="rigid | friction | full, or a comma list of "
                        + ",".join(TERMS), metavar="MODEL")
    method: str = option("ls", choices=METHODS,
                         help="ls: least squares; iv: instrumental variables (IDIM-IV: "
                              "instruments from a MuJoCo simulation of the estimate driven by "
                              "the recorded reference q_des, qd_des)")
    deadband: float = option(0.0, unit="m/s, rad/s",
                             help="with Coulomb terms, ignore joint rows with |qd| below this")
    differentiate: str = option("none", choices=DIFFERENTIATE,
                                help="savgol: derive qd, qdd from the logged q (Savitzky-Golay) "
                                     "before fitting, for logs of positions and torques only")
    savgol_window: int = option(21, unit="samples", help="Savitzky-Golay window, odd")
    savgol_order: int = option(3, help="Savitzky-Golay polynomial order")
    iv_iterations: int = option(30, help="IV: at most this many fixed-point iterations")
    iv_tol: float = option(1e-6, unit="1",
                           help="IV: stop when theta changes by less than this (relative)")

    def __post_init__(self):
        terms = parse_terms(self.model)
        if self.method not in METHODS:
            raise InputError(f"method must be one of {', '.join(METHODS)}, got {self.method!r}")
        if self.differentiate not in DIFFERENTIATE:
            raise InputError(f"differentiate must be one of {', '.join(DIFFERENTIATE)}, "
                             f"got {self.differentiate!r}")
        if not (math.isfinite(self.deadband) and self.deadband >= 0):
            raise InputError(f"deadband must be a finite speed >= 0, got {self.deadband}")
        w, o = self.savgol_window, self.savgol_order
        if w % 2 == 0 or w < 3 or o >= w or o < 2:
            raise InputError(
                f"savgol window must be odd >= 3 and > order >= 2, got window {w}, order {o}")
        if self.iv_iterations < 1:
            raise InputError(f"iv_iterations must be >= 1, got {self.iv_iterations}")
        if not (math.isfinite(self.iv_tol) and self.iv_tol > 0):
            raise InputError(f"iv_tol must be a finite value > 0, got {self.iv_tol}")
        if self.method == "iv" and ("coulomb" in terms or "offset" in terms):
            raise InputError("--method iv supports the terms rigid, viscous, rotor: Coulomb "
                             "friction and offsets are not simulated from the estimate")

    @property
    def terms(self) -> tuple[str, ...]:
        return parse_terms(self.model)


# ---------------------------------------------------------------- streaming least squares


class Accumulator:
    """The least-squares problem of a stream of samples, in memory of O(p^2).

    Keeps, per joint, the triangular factor R_j of [Phi_j | y_j] (rows of joint j), updated by
    a QR of [R_j; new rows] per chunk; the residual of any theta follows from R_j exactly
    (no normal equations, no cancellation).
    """

    def __init__(self, terms: Sequence[str] = (), *, coulomb_deadband: float = 0.0):
        self.terms = parse_terms(terms)
        self.p = len(param_names(self.terms))
        self.deadband = float(coulomb_deadband) if "coulomb" in self.terms else 0.0
        self.fit_R = [np.zeros((0, self.p + 1)) for _ in range(3)]  # rows that are fitted
        self.all_R = [np.zeros((0, self.p + 1)) for _ in range(3)] if self.deadband else None
        self.n_rows = [0, 0, 0]
        self.n_samples = 0
        self.max_abs = 0.0

    def add(self, ds: Dataset) -> Accumulator:
        if len(ds) == 0:
            return self
        phi = features(ds.q, ds.qd, ds.qdd, self.terms)
        u = np.asarray(ds.u, dtype=float)
        if not (np.all(np.isfinite(phi)) and np.all(np.isfinite(u))
                and np.max(np.abs(phi), initial=0.0) < _MAX_VALUE
                and np.max(np.abs(u), initial=0.0) < _MAX_VALUE):
            with np.errstate(over="ignore", invalid="ignore"):
                big = max(float(np.max(np.abs(a))) for a in (ds.q, ds.qd, ds.qdd, ds.u))
            raise InputError(
                f"the features overflow (largest |value| in the data {big:.3g}): the data is "
                "not in SI units of a Spinbot; rescale it")
        keep = np.abs(ds.qd) >= self.deadband if self.deadband else None
        for j in range(3):
            block = np.column_stack([phi[:, j, :], u[:, j]])
            rows = block if keep is None else block[keep[:, j]]
            self.fit_R[j] = _qr_update(self.fit_R[j], rows)
            self.n_rows[j] += len(rows)
            if self.all_R is not None:
                self.all_R[j] = _qr_update(self.all_R[j], block)
        self.n_samples += len(ds)
        return self

    def merge(self, other: Accumulator) -> Accumulator:
        """Combine two accumulators of the same model (e.g. from parallel shards)."""
        if other.terms != self.terms or other.deadband != self.deadband:
            raise ValueError("accumulators of different models")
        for j in range(3):
            self.fit_R[j] = _qr_update(self.fit_R[j], other.fit_R[j])
            if self.all_R is not None:
                self.all_R[j] = _qr_update(self.all_R[j], other.all_R[j])
            self.n_rows[j] += other.n_rows[j]
        self.n_samples += other.n_samples
        return self

    def rmse(self, theta: np.ndarray) -> np.ndarray:
        """Per-joint RMSE of theta over all samples seen (N, N m, N)."""
        rs = self.all_R if self.all_R is not None else self.fit_R
        z = np.append(theta, -1.0)
        return np.array([np.linalg.norm(r @ z) for r in rs]) / math.sqrt(max(self.n_samples, 1))

    def fit(self) -> Fit:
        """The least-squares fit of everything added so far."""
        with np.errstate(all="ignore"):
            return self._fit()

    def _fit(self) -> Fit:
        p = self.p
        m = sum(self.n_rows)
        if m <= p:
            raise InputError(f"{m} equations for {p} parameters: too few samples")
        R = _qr_update(np.zeros((0, p + 1)), np.vstack(self.fit_R))
        if not np.all(np.isfinite(R)):
            raise InputError("the normal equations overflow: the data's values are too large "
                             "for a Spinbot in SI units; rescale it")
        Ra, rb = R[:p, :p], R[:p, p]
        rr = float(abs(R[p, p])) if R.shape[0] > p else 0.0
        scale = np.linalg.norm(Ra, axis=0)
        zero = scale == 0
        scale[zero] = 1.0
        A = Ra / scale
        try:
            u_, s, vt = np.linalg.svd(A)
        except np.linalg.LinAlgError as exc:  # pragma: no cover - non-finite input is refused
            raise InputError(f"identification failed: {exc}") from None
        tol = (s.max() if s.size else 0.0) * max(m, p) * np.finfo(float).eps
        big = s > tol
        rank = int(np.count_nonzero(big))
        coef = np.where(big, (u_.T @ rb) / np.where(big, s, 1.0), 0.0)
        theta = (vt.T @ coef) / scale
        resid2 = rr**2 + float(np.sum((rb - A @ (theta * scale)) ** 2))
        dof = max(m - rank, 1)
        sigma2 = resid2 / dof
        cov = sigma2 * _pinv_cov(vt, s, tol) / np.outer(scale, scale)
        stderr = np.sqrt(np.clip(np.diag(cov), 0, None))
        cond = float(s.max() / s.min()) if s.min() > 0 else math.inf
        names = param_names(self.terms)
        unexcited = [names[i] for i in np.flatnonzero(zero)]
        return _finish(Fit(
            terms=self.terms, names=tuple(names), theta=theta, stderr=stderr, cov=cov,
            rmse=self.rmse(theta), n_samples=self.n_samples, cond=cond, rank=rank,
            info={"unexcited": unexcited} if unexcited else {},
        ))


def _qr_update(R: np.ndarray, rows: np.ndarray) -> np.ndarray:
    if len(rows) == 0:
        return R
    stacked = np.vstack([R, rows]) if len(R) else np.asarray(rows, dtype=float)
    return np.linalg.qr(stacked, mode="r")


def _pinv_cov(vt: np.ndarray, s: np.ndarray, tol: float) -> np.ndarray:
    """(A^T A)^+ = V diag(1/s^2) V^T; parameters in unexcited directions get infinite variance."""
    inv = np.where(s > tol, 1.0 / np.maximum(s, tol if tol > 0 else 1.0) ** 2, 0.0)
    cov = (vt.T * inv) @ vt
    null = vt[s <= tol]
    bad = np.flatnonzero(np.any(np.abs(null) > 1e-8, axis=0))
    cov[bad, bad] = np.inf
    return cov


# ---------------------------------------------------------------- the result


@dataclass(frozen=True, eq=False)
class Fit:
    """An identified model (immutable).

    Attributes:
      terms: grey-box terms beyond the rigid body.
      names: parameter names, in the order of theta.
      theta: the estimate (p,); stderr its standard errors (inf: not identifiable).
      cov: covariance of theta (p, p).
      rmse: per-joint RMSE on the fitting data [N, N m, N].
      n_samples: samples fitted; cond: condition number of column-scaled Phi; rank: its rank.
      verdicts: plain-language plausibility checks.
      test_rmse: per-joint RMSE on held-out data, or None.
      method: 'ls' or 'iv'; info: method details (IV iterations, differentiation, ...).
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


def _finish(f: Fit, extra: Sequence[str] = ()) -> Fit:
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
    g, ge = f.g, f.g_stderr
    if not math.isfinite(g):
        out.append("g is undefined (m1 + m2 = 0): the data does not determine gravity")
    else:
        off = abs(g - G_NOMINAL)
        known = math.isfinite(ge) and ge > 0
        if off > 0.02 * G_NOMINAL and (not known or off > 3 * ge):
            sig = f"{off / ge:.1f} standard errors" if known else "standard error unknown"
            out.append(f"g = {g:.4g} m/s^2 is far from {G_NOMINAL} (off by {off:.3g}, {sig})")
        elif off > 0.02 * G_NOMINAL:
            out.append(f"g = {g:.4g} +- {ge:.2g} m/s^2: {off / ge:.1f} standard errors from "
                       f"{G_NOMINAL}, consistent with it but poorly determined by this data")
    dissipative = {p for t in _blocks(f.terms) if t.dissipative for p in t.params}
    for name, v, e in zip(f.names, f.theta, f.stderr, strict=True):
        if name in dissipative and v < 0 and math.isfinite(e) and v + 3 * e < 0:
            out.append(f"{name} = {v:.4g} is significantly negative: a dissipative term "
                       "should be >= 0")
    out.extend(extra)
    if not out:
        out.append("plausible: positive masses, g near 9.81, all parameters identified")
    return out


# ---------------------------------------------------------------- fitting


def fit(ds: Dataset | Iterable[Dataset], model: str | Sequence[str] = "rigid", *,
        coulomb_deadband: float = 0.0) -> Fit:
    """Least-squares fit of a model ('rigid', 'friction', 'full' or a term list) to a dataset
    or to an iterable of dataset chunks (streamed: memory does not grow with the data).

    Args:
      ds: the data, or chunks of it.
      model: the model or terms.
      coulomb_deadband: with Coulomb terms, drop joint rows whose |qd| is below this
        [m/s, rad/s]: near zero velocity friction is not sign(qd) (stiction, or MuJoCo's
        regularized friction cone), so those samples bias every parameter.
    """
    acc = Accumulator(parse_terms(model), coulomb_deadband=coulomb_deadband)
    for chunk in ([ds] if isinstance(ds, Dataset) else ds):
        acc.add(chunk)
    f = acc.fit()
    if isinstance(ds, Dataset):
        extra = noise_warnings(ds, f)
        if extra:
            f = _finish(f, extra)
    return f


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


def term_support(train: Dataset, test: Dataset, *, coulomb_deadband: float = 0.0) -> list[dict]:
    """Which grey-box terms the data supports.

    For each term: fit rigid + that term; report the largest |t| statistic of its parameters
    and the held-out RMSE change when it is added. A term is supported when some parameter has
    |t| > 3 and adding it lowers the held-out error.
    """
    base = fit(train, "rigid")
    base_rmse = evaluate(base, test)
    rows = []
    for term in TERMS:
        f = fit(train, (term,), coulomb_deadband=coulomb_deadband)
        idx = [f.names.index(p) for p in TERM_TABLE[term].params]
        with np.errstate(divide="ignore", invalid="ignore"):
            tstat = np.abs(f.theta[idx]) / np.where(f.stderr[idx] > 0, f.stderr[idx], np.inf)
        tstat = np.nan_to_num(tstat, nan=0.0, posinf=0.0)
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


# ---------------------------------------------------------------- differentiation and noise


def log_dt(ds: Dataset) -> float:
    """The sampling period [s]: the metadata's, else the median time step of trajectory 0."""
    dt = ds.meta.get("log_dt") if isinstance(ds.meta, dict) else None
    if isinstance(dt, (int, float)) and math.isfinite(dt) and dt > 0:
        return float(dt)
    sel = ds.t[ds.traj == ds.traj[0]]
    if len(sel) > 1:
        step = float(np.median(np.diff(sel)))
        if math.isfinite(step) and step > 0:
            return step
    raise InputError("cannot tell the sampling period: the data has no time column or "
                     "log_dt in its metadata")


def _savgol(q: np.ndarray, dt: float, window: int, order: int) -> tuple[np.ndarray, np.ndarray]:
    from scipy.signal import savgol_filter

    qd = savgol_filter(q, window, order, deriv=1, delta=dt, axis=0, mode="interp")
    qdd = savgol_filter(q, window, order, deriv=2, delta=dt, axis=0, mode="interp")
    return qd, qdd


def differentiate(ds: Dataset, window: int = 21, order: int = 3) -> Dataset:
    """A copy of ``ds`` whose qd, qdd are derived from its q, trajectory by trajectory
    (Savitzky-Golay: a polynomial of ``order`` over ``window`` samples), as on a robot that
    logs positions and torques only."""
    IdentifyConfig(savgol_window=window, savgol_order=order)  # validates
    dt = log_dt(ds)
    qd, qdd = np.empty_like(ds.q), np.empty_like(ds.q)
    for k in ds.trajectories():
        idx = np.flatnonzero(ds.traj == k)
        if len(idx) < window:
            raise InputError(f"trajectory {k} has {len(idx)} samples: Savitzky-Golay "
                             f"differentiation needs at least the window, {window}")
        qd[idx], qdd[idx] = _savgol(ds.q[idx], dt, window, order)
    meta = dict(ds.meta)
    meta["differentiated"] = {"method": "savgol", "window": window, "order": order, "dt": dt}
    return dataclasses.replace(ds, qd=qd, qdd=qdd, meta=meta)


def position_noise(ds: Dataset) -> np.ndarray:
    """Per-joint estimate of white noise on q [m, rad, m] from 4th differences (a smooth
    500 Hz motion has almost none; white noise of std s gives 4th differences of std
    sqrt(70) s)."""
    est = []
    for j in range(3):
        parts = [np.diff(ds.q[ds.traj == k, j], 4) for k in ds.trajectories()]
        d4 = np.concatenate([p for p in parts if len(p)]) if any(len(p) for p in parts) else []
        est.append(float(np.std(d4) / math.sqrt(70.0)) if len(d4) else 0.0)
    return np.array(est)


def _derived_from_positions(ds: Dataset) -> dict | None:
    """The differentiation that produced ds.qd, qdd, when known from its metadata."""
    meta = ds.meta if isinstance(ds.meta, dict) else {}
    if isinstance(meta.get("differentiated"), dict):
        return meta["differentiated"]
    cfg = meta.get("config") if isinstance(meta.get("config"), dict) else {}
    if cfg.get("differentiate") == "savgol":
        return {"method": "savgol", "window": cfg.get("savgol_window", 21),
                "order": cfg.get("savgol_order", 3)}
    return None


def _savgol_gain(dt: float, window: int, order: int) -> float:
    """How much white noise on q the filter passes into qdd (the norm of its kernel)."""
    impulse = np.zeros((window, 1))
    impulse[window // 2] = 1.0
    return float(np.linalg.norm(_savgol(impulse, dt, window, order)[1]))


def _looks_derived(ds: Dataset, dt: float, sq: np.ndarray) -> bool:
    """qdd follows q's noise: it agrees with a Savitzky-Golay second derivative of the logged q
    much better than an independent measurement could (whose difference would carry the
    filtered noise of q in full)."""
    window = 21
    if min(np.count_nonzero(ds.traj == k) for k in ds.trajectories()) < window:
        return False
    derived = differentiate(ds, window, 3).qdd
    diff = np.sqrt(np.mean((ds.qdd - derived) ** 2, axis=0))
    return bool(np.all(diff < 0.5 * sq * _savgol_gain(dt, window, 3)))


def noise_warnings(ds: Dataset, f: Fit) -> list[str]:
    """Least squares is biased when the regressors carry noise (errors in variables): warn
    when qd, qdd look differentiated from noisy positions, with the expected size of the bias
    on the accelerations."""
    if len(ds) < 8:
        return []
    how = _derived_from_positions(ds)
    sq = position_noise(ds)
    if not np.any(sq > 0):
        return []
    dt = log_dt(ds)
    if how is None and not _looks_derived(ds, dt, sq):
        return []
    window = int((how or {}).get("window", 21))
    order = int((how or {}).get("order", 3))
    if not (window % 2 and 2 <= order < window):
        window, order = 21, 3
    gain2 = _savgol_gain(dt, window, order)
    # noise variance on qdd from q's noise, against the variance of the signal itself
    noise_var = (sq * gain2) ** 2
    sig_var = np.var(ds.qdd, axis=0)
    with np.errstate(divide="ignore", invalid="ignore"):
        ratio = np.where(sig_var > 0, noise_var / sig_var, 0.0)
    worst = float(np.max(ratio))
    rel_se = max(abs(f.stderr[0] / f.m1) if f.m1 else 0.0, abs(f.stderr[1] / f.m2) if f.m2
                 else 0.0)
    if worst < 1e-3 and worst < rel_se:
        return []
    src = ("derived by Savitzky-Golay" if how else "look differentiated")
    return [f"qd, qdd {src} from noisy positions (estimated noise on q "
            f"{', '.join(f'{s:.2g}' for s in sq)} m, rad, m): least squares is biased "
            f"(errors in variables, up to about {100 * worst:.2g}% of the acceleration "
            "variance is noise) and its standard errors ignore that; use --method iv"]


# ---------------------------------------------------------------- instrumental variables


def _controller_params(ds: Dataset):
    """The controller that drove the robot: gains and gravity compensation from the dataset's
    metadata (a generated dataset records them), else the shipped model's."""
    from spinbot.model import SpinbotParams, build_model, read_params

    meta = ds.meta if isinstance(ds.meta, dict) else {}
    params = meta.get("params")
    if isinstance(params, dict):
        try:
            return SpinbotParams(**params), "dataset metadata"
        except (TypeError, InputError):
            pass
    return read_params(build_model(scene=False)), "the shipped model (no metadata)"


def _estimate_overrides(f: Fit, ctrl, ds: Dataset, *, clamp: bool = False):
    """ModelOverrides of the plant with the estimated parameters, the controller's gains.

    ``clamp``: masses below 1 g and a negative g or dissipative terms are raised to those
    bounds for the simulation (an instrument only needs to follow the true motion closely,
    not to be the estimate itself)."""
    from spinbot.model import ModelOverrides

    p = f.params()
    m1, m2 = p["m1"], p["m2"]
    g = p["(m1+m2)g"] / (m1 + m2) if m1 + m2 > 0 else math.nan
    if clamp:
        m1, m2 = max(m1, 1e-3), max(m2, 1e-3)
        g = max(p["(m1+m2)g"] / (m1 + m2), 0.0)
    if not (m1 > 0 and m2 > 0):
        raise InputError(f"--method iv simulates the estimate, which needs positive masses; "
                         f"the estimate has m1 = {m1:.4g} kg, m2 = {m2:.4g} kg (try another "
                         "model, or least squares)")
    if not (math.isfinite(g) and g >= 0):
        raise InputError(f"--method iv needs g >= 0 to simulate the estimate, got {g:.4g}")
    kw = {"m1": m1, "m2": m2, "g": g, "kp": ctrl.kp, "kd": ctrl.kd,
          "rate": 1.0 / log_dt(ds)}
    if "viscous" in f.terms:
        kw["damping"] = tuple(max(p[f"b{j}"], 0.0) for j in (1, 2, 3))
    if "rotor" in f.terms:
        kw["rotor_inertia"] = max(p["I2"], 0.0)
    return ModelOverrides(**kw)


def _nominal_theta(f: Fit, params) -> np.ndarray:
    """theta of the model a controller was designed for (the metadata's or shipped model)."""
    value = {"m1": params.m1, "m2": params.m2, "(m1+m2)g": (params.m1 + params.m2) * params.g,
             "I2": params.rotor_inertia}
    value.update({f"b{j + 1}": params.damping[j] for j in range(3)})
    return np.array([value.get(n, 0.0) for n in f.names], dtype=float)


def simulate_reference(ds: Dataset, overrides) -> Dataset:
    """The dataset's recorded reference (q_des, qd_des) replayed on the model ``overrides``
    (``spinbot.generation.replay``: MuJoCo, every trajectory in one batch, under the digital
    controller), each trajectory starting at its reference's first state; the simulated,
    noise-free q, qd, qdd, u at the dataset's samples."""
    from spinbot.generation import replay

    if getattr(ds, "q_des", None) is None:
        raise InputError("--method iv needs the recorded reference q_des, qd_des (a dataset "
                         "from spinbot generate has it; this one does not)")
    # start every trajectory from its reference, not from its (noisy) logged state: the
    # instruments must not depend on the sensor noise
    start = dataclasses.replace(ds, q=ds.q_des, qd=ds.qd_des)
    try:
        return replay(start, overrides)
    except InputError as exc:
        raise InputError(f"--method iv: simulating the estimate failed: {exc}") from None


def fit_iv(ds: Dataset, model: str | Sequence[str] = "rigid", *, iterations: int = 30,
           tol: float = 1e-6) -> Fit:
    """IDIM-IV (Janot, Vandanjon, Gautier): least squares where the instruments Z are the
    regressors of a simulation of the current estimate driven by the recorded reference; the
    estimate theta = (Z^T Phi)^-1 Z^T y is iterated to a fixed point, starting from least
    squares. Standard errors: sigma^2 (Z^T Phi)^-1 Z^T Z (Phi^T Z)^-1."""
    terms = parse_terms(model)
    if isinstance(iterations, bool) or not isinstance(iterations, int) or iterations < 1:
        raise InputError(f"IV iterations must be an integer >= 1, got {iterations!r}")
    if "coulomb" in terms or "offset" in terms:
        raise InputError("--method iv supports the terms rigid, viscous, rotor: Coulomb "
                         "friction and offsets are not simulated from the estimate")
    ls = fit(ds, terms)
    ctrl, ctrl_src = _controller_params(ds)
    Phi, y = design_matrix(ds, terms)
    scale = np.linalg.norm(Phi, axis=0)
    scale[scale == 0] = 1.0
    A = Phi / scale
    f, start = ls, "least squares"
    try:
        _estimate_overrides(ls, ctrl, ds)
    except InputError:  # least squares is not a physical model: start from the nominal one
        f, start = dataclasses.replace(ls, theta=_nominal_theta(ls, ctrl)), \
            f"the nominal model ({ctrl_src}; least squares has m1 = {ls.m1:.3g}, " \
            f"m2 = {ls.m2:.3g} kg)"
    history, converged = [f.theta.tolist()], False
    for _ in range(iterations):
        sim = simulate_reference(ds, _estimate_overrides(f, ctrl, ds, clamp=True))
        Z = features(sim.q, sim.qd, sim.qdd, terms).reshape(-1, len(ls.theta)) / scale
        M = Z.T @ A
        try:
            theta = np.linalg.solve(M, Z.T @ y) / scale
        except np.linalg.LinAlgError:
            raise InputError("--method iv: the instruments do not excite every parameter "
                             "(singular Z^T Phi); use least squares") from None
        change = float(np.max(np.abs(theta - f.theta) / np.maximum(np.abs(theta), 1e-12)))
        resid = y - Phi @ theta
        dof = max(len(y) - len(theta), 1)
        sigma2 = float(resid @ resid) / dof
        Minv = np.linalg.inv(M)
        cov = sigma2 * (Minv @ (Z.T @ Z) @ Minv.T) / np.outer(scale, scale)
        s = np.linalg.svd(A, compute_uv=False)
        f = Fit(terms=terms, names=ls.names, theta=theta,
                stderr=np.sqrt(np.clip(np.diag(cov), 0, None)), cov=cov,
                rmse=np.sqrt(np.mean(resid.reshape(-1, 3) ** 2, axis=0)), n_samples=len(ds),
                cond=float(s.max() / s.min()) if s.min() > 0 else math.inf,
                rank=int(np.linalg.matrix_rank(A)), method="iv")
        history.append(theta.tolist())
        if change < tol:
            converged = True
            break
    info = {"iterations": len(history) - 1, "converged": converged, "tol": tol,
            "controller": ctrl_src, "start": start, "ls_theta": ls.theta.tolist(),
            "instrument_rmse": [float(v) for v in np.sqrt(np.mean((sim.q - ds.q) ** 2,
                                                                   axis=0))]}
    extra = [] if converged else [
        f"IV did not reach its fixed point in {iterations} iterations (last relative change "
        f"{change:.2g} > {tol:g}): estimates may be unreliable"]
    return _finish(dataclasses.replace(f, info=info), extra)


# ---------------------------------------------------------------- one identification


def identify(ds: Dataset, cfg: IdentifyConfig, *, test: Dataset | None = None,
             test_label: str | None = None) -> tuple[Fit, dict]:
    """Identify ``ds`` as ``cfg`` says: (fit, result record). The record holds the fit, the
    held-out RMSE (``test``, default the last trajectory or the last 30% of one) and, for
    least squares, which grey-box terms the data supports."""
    if cfg.differentiate == "savgol":
        ds = differentiate(ds, cfg.savgol_window, cfg.savgol_order)
        if test is not None:
            test = differentiate(test, cfg.savgol_window, cfg.savgol_order)

    def one(data: Dataset) -> Fit:
        if cfg.method == "iv":
            return fit_iv(data, cfg.terms, iterations=cfg.iv_iterations, tol=cfg.iv_tol)
        return fit(data, cfg.terms, coulomb_deadband=cfg.deadband)

    if test is not None:
        train, label = ds, test_label or "test file"
    else:
        train, test = split_holdout(ds)
        label = "held-out: " + ("last trajectory" if len(ds.trajectories()) > 1
                                else "last 30% of samples")
    f = one(ds)
    fit_train = f if train is ds else one(train)
    f = dataclasses.replace(f, test_rmse=evaluate(fit_train, test))
    result = f.to_dict()
    result["test"] = label
    if cfg.method == "ls":
        result["term_support"] = term_support(train, test, coulomb_deadband=cfg.deadband)
    return f, result


# ---------------------------------------------------------------- LS against IV


def _floats_list(text: str) -> tuple[float, ...]:
    from robokit.config import floats

    return tuple(floats(text, None, "noise"))


@dataclass(frozen=True)
class CompareConfig:
    """``spinbot compare``: least squares against IV on synthetic data whose qd, qdd are
    derived (Savitzky-Golay) from noisy positions."""

    noise: tuple[float, ...] = option((1e-4, 5e-4, 1e-3), parse=_floats_list, unit="m, rad",
                                      metavar="S1,S2,...", help="position noise levels (std)")
    seeds: int = option(5, help="datasets (seeds 0..N-1) per noise level")
    samples: int = option(5000, unit="samples", help="samples per trajectory")
    trajectories: int = option(4, help="trajectories per dataset")
    savgol_window: int = option(21, unit="samples", help="Savitzky-Golay window, odd")
    savgol_order: int = option(3, help="Savitzky-Golay polynomial order")

    def __post_init__(self):
        if not self.noise or not all(math.isfinite(s) and s >= 0 for s in self.noise):
            raise InputError(f"noise levels must be finite stds >= 0, got {list(self.noise)}")
        for name in ("seeds", "samples", "trajectories"):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, int) or v < 1:
                raise InputError(f"{name} must be an integer >= 1, got {v!r}")
        IdentifyConfig(savgol_window=self.savgol_window, savgol_order=self.savgol_order)


def compare_methods(cfg: CompareConfig, progress: bool = False) -> dict:
    """For each noise level and seed: generate, identify by LS and IV, and express the errors
    of m1, m2 and g in units of each method's own standard errors (|z| = |error| / s.e.; an
    honest method has |z| mostly below 2 or 3)."""
    from spinbot.generation import GenerateConfig, generate_dataset

    rows = []
    total = len(cfg.noise) * cfg.seeds
    bar = None
    if progress:
        from tqdm import tqdm

        bar = tqdm(total=total, unit="dataset", desc="compare")
    for sigma in cfg.noise:
        for seed in range(cfg.seeds):
            ds = generate_dataset(GenerateConfig(
                samples=cfg.samples, trajectories=cfg.trajectories, seed=seed,
                noise={"q": sigma}, differentiate="savgol", savgol_window=cfg.savgol_window,
                savgol_order=cfg.savgol_order))
            p = ds.meta["params"]
            truth = np.array([p["m1"], p["m2"], p["g"]])
            row = {"noise": sigma, "seed": seed}
            for name, f in (("ls", fit(ds)), ("iv", fit_iv(ds))):
                est = np.array([f.m1, f.m2, f.g])
                se = np.array([f.stderr[0], f.stderr[1], f.g_stderr])
                err = est - truth
                row[name] = {"estimate": est.tolist(), "stderr": se.tolist(),
                             "rel_error": (err / truth).tolist(),
                             "z": (err / se).tolist(),
                             "iterations": f.info.get("iterations")}
            rows.append(row)
            if bar is not None:
                bar.update()
    if bar is not None:
        bar.close()
    summary = []
    for sigma in cfg.noise:
        sel = [r for r in rows if r["noise"] == sigma]
        entry = {"noise": sigma}
        for name in ("ls", "iv"):
            z = np.abs(np.array([r[name]["z"] for r in sel]))
            rel = np.abs(np.array([r[name]["rel_error"] for r in sel]))
            entry[name] = {"mean_abs_z": z.mean(axis=0).tolist(),
                           "max_abs_z": z.max(axis=0).tolist(),
                           "mean_abs_rel_error": rel.mean(axis=0).tolist()}
        summary.append(entry)
    return {"config": {"noise": list(cfg.noise), "seeds": cfg.seeds, "samples": cfg.samples,
                       "trajectories": cfg.trajectories, "savgol_window": cfg.savgol_window,
                       "savgol_order": cfg.savgol_order},
            "parameters": ["m1", "m2", "g"], "summary": summary, "runs": rows}
