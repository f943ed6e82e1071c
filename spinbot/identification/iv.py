"""Instrumental variables for the Spinbot (IDIM-IV, Janot, Vandanjon and Gautier).

With noisy positions (and hence noisy derived qd, qdd) least squares is biased (errors in
variables). The instruments Z here are the regressors of a simulation of the *current
estimate* (MuJoCo, the Spinbot compiled with the estimate through MjSpec) driven by the
dataset's recorded reference (q_des, qd_des) under the digital controller with the recorded
gains; the estimate theta = (Z^T W Phi)^-1 Z^T W y is iterated to a fixed point, starting from
least squares. Only the data (the reference, the controller's recorded gains and rate, the
logged signals) and the current estimate enter the instruments: never the parameters a
synthetic dataset was generated with. Covariance: the sandwich with one noise variance per
joint (or Newey-West's), :mod:`spinbot.identification.covariance`.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Sequence

import numpy as np

from robokit.config import check_value
from robokit.errors import InputError
from spinbot.dataset import Dataset
from spinbot.identification import covariance
from spinbot.identification.config import check_iv_terms
from spinbot.identification.lsq import WEIGHTS, fit
from spinbot.identification.result import Fit, finish
from spinbot.identification.signals import log_dt
from spinbot.identification.terms import features, parse_terms


def controller_gains(ds: Dataset) -> tuple[tuple, str]:
    """((kp, kd), source): the PD gains of the controller that drove the robot: the dataset's recorded
    controller (its metadata), else the shipped model's. The controller is the experimenter's
    own setting, not a parameter of the plant."""
    from spinbot.model import build_model, read_params

    meta = ds.meta if isinstance(ds.meta, dict) else {}
    ctrl = meta.get("controller")
    if isinstance(ctrl, dict):
        kp, kd = ctrl.get("kp"), ctrl.get("kd")
        try:
            kp, kd = tuple(float(v) for v in kp), tuple(float(v) for v in kd)
            if len(kp) == len(kd) == 3:
                return (kp, kd), "the dataset's recorded controller"
        except (TypeError, ValueError):
            pass
    p = read_params(build_model(scene=False))
    return (tuple(p.kp), tuple(p.kd)), "the shipped model (the dataset records no controller)"


def estimate_overrides(f: Fit, gains: tuple, ds: Dataset):
    """ModelOverrides of the plant with the estimated parameters (masses below 1 g, a negative
    g and negative dissipative terms are raised to those bounds: an instrument only needs to
    follow the true motion closely, not to be the estimate itself) and the controller's gains."""
    from spinbot.model import ModelOverrides

    p = f.params()
    s = p["m1"] + p["m2"]
    g = max(p["(m1+m2)g"] / s, 0.0) if s > 0 else 0.0
    kw = {"m1": max(p["m1"], 1e-3), "m2": max(p["m2"], 1e-3), "g": g, "kp": gains[0],
          "kd": gains[1], "rate": 1.0 / log_dt(ds)}
    if "viscous" in f.terms:
        kw["damping"] = tuple(max(p[f"b{j}"], 0.0) for j in (1, 2, 3))
    if "rotor" in f.terms:
        kw["rotor_inertia"] = max(p["I2"], 0.0)
    return ModelOverrides(**kw)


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


def _iv_step(Z: np.ndarray, phi: np.ndarray, u: np.ndarray, w: np.ndarray):
    """theta = (Z^T W Phi)^-1 Z^T W y and P = (Z^T W Phi)^-1 (column-scaled)."""
    p = phi.shape[-1]
    scale = np.sqrt(np.einsum("njp,njp->p", phi, phi))
    scale[scale == 0] = 1.0
    M = np.einsum("njp,j,njq->pq", Z, w, phi) / np.outer(scale, scale)
    b = np.einsum("njp,j,nj->p", Z, w, u) / scale
    try:
        Ms_inv = np.linalg.inv(M)
    except np.linalg.LinAlgError:
        raise InputError("--method iv: the instruments do not excite every parameter "
                         "(singular Z^T Phi); use least squares") from None
    theta = (Ms_inv @ b) / scale
    P = Ms_inv / np.outer(scale, scale)
    return theta, P, np.zeros(p, dtype=bool)


def _joint_variance(r: np.ndarray, Z: np.ndarray, phi: np.ndarray, P: np.ndarray,
                    w: np.ndarray) -> np.ndarray:
    """Per-joint residual variance, degrees of freedom corrected by the joint's leverage."""
    lev = np.array([w[j] * float(np.trace(P @ (Z[:, j].T @ phi[:, j]))) for j in range(3)])
    return np.sum(r**2, axis=0) / np.maximum(len(r) - lev, 1.0)


def fit_iv(ds: Dataset, model: str | Sequence[str] = "rigid", *, iterations: int = 30,
           tol: float = 1e-6, weights: str = "ols", se: str = "iid",
           hac_lags: int | None = None) -> Fit:
    """IDIM-IV: least squares where the instruments are the regressors of a simulation of the
    current estimate driven by the recorded reference, iterated to a fixed point from least
    squares. ``weights='joint'`` weights each joint's rows by 1 / its residual variance."""
    if not isinstance(ds, Dataset):
        raise InputError(f"fit_iv needs a spinbot Dataset, got {type(ds).__name__}")
    terms = parse_terms(model)
    check_value("IV iterations", iterations, integer=True, low=1)
    if weights not in WEIGHTS or se not in covariance.SE_KINDS:
        raise InputError(f"weights must be one of {WEIGHTS}, se one of {covariance.SE_KINDS}")
    check_iv_terms(terms)
    ls = fit(ds, terms, weights=weights)
    gains, gain_src = controller_gains(ds)
    phi = features(ds.q, ds.qd, ds.qdd, terms)
    u = np.asarray(ds.u, dtype=float)
    f, history, converged, change = ls, [ls.theta.tolist()], False, math.inf
    sigma2 = np.asarray(ls.noise_std) ** 2
    for _ in range(iterations):
        sim = simulate_reference(ds, estimate_overrides(f, gains, ds))
        Z = features(sim.q, sim.qd, sim.qdd, terms)
        w = np.ones(3) if weights == "ols" else 1.0 / np.maximum(
            sigma2, max(float(sigma2.max()) * 1e-24, 1e-300))
        theta, P, bad = _iv_step(Z, phi, u, w)
        change = float(np.max(np.abs(theta - f.theta) / np.maximum(np.abs(theta), 1e-12)))
        r = u - phi @ theta
        sigma2 = _joint_variance(r, Z, phi, P, w)
        grams = [Z[:, j].T @ Z[:, j] for j in range(3)]
        if se == "hac":
            lags = hac_lags if hac_lags is not None else covariance.bartlett_lags(
                int(np.median(np.bincount(np.unique(ds.traj, return_inverse=True)[1]))))
            meat = covariance.hac_meat(Z, r, w, ds.traj, lags)
        else:
            lags, meat = None, covariance.per_joint_meat(grams, sigma2, w)
        cov = covariance.sandwich(P, meat, bad)
        f = dataclasses.replace(ls, theta=theta, stderr=covariance.stderr(cov), cov=cov,
                                rmse=np.sqrt(np.mean(r**2, axis=0)), method="iv",
                                noise_std=np.sqrt(sigma2), se=se, hac_lags=lags)
        history.append(theta.tolist())
        if change < tol:
            converged = True
            break
    info = {"iterations": len(history) - 1, "converged": converged, "tol": tol,
            "last_change": change, "controller": gain_src, "start": "least squares",
            "ls_theta": ls.theta.tolist(),
            "instrument_rmse": [float(v) for v in np.sqrt(np.mean((sim.q - ds.q) ** 2, axis=0))]}
    extra = [] if converged else [
        f"IV did not reach its fixed point in {iterations} iterations (last relative change "
        f"{change:.2g} > {tol:g}): estimates may be unreliable"]
    return finish(dataclasses.replace(f, info=info), extra)
