"""The signals of a log: its sampling period, velocities and accelerations derived from its
positions (the sensor model's Savitzky-Golay filter, :func:`spinbot.sensors.differentiate`), the
noise on its positions, and the errors-in-variables warning of least squares."""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from robokit.errors import InputError
from spinbot import sensors
from spinbot.dataset import Dataset
from spinbot.identification.result import Fit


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




def differentiate(ds: Dataset, window: int = 21, order: int = 3) -> Dataset:
    """A copy of ``ds`` whose qd, qdd are derived from its q, trajectory by trajectory
    (Savitzky-Golay: a polynomial of ``order`` over ``window`` samples), as on a robot that
    logs positions and torques only."""
    sensors.check_savgol(window, order)
    dt = log_dt(ds)
    qd, qdd = np.empty_like(ds.q), np.empty_like(ds.q)
    for k in ds.trajectories():
        idx = np.flatnonzero(ds.traj == k)
        if len(idx) < window:
            raise InputError(f"trajectory {k} has {len(idx)} samples: Savitzky-Golay "
                             f"differentiation needs at least the window, {window}")
        qd[idx], qdd[idx] = sensors.differentiate(ds.q[idx], dt, window, order, axis=0)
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


def derived_from_positions(ds: Dataset) -> dict | None:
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
    return float(np.linalg.norm(sensors.differentiate(impulse, dt, window, order, axis=0)[1]))


def looks_derived(ds: Dataset, dt: float, sq: np.ndarray) -> bool:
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
    how = derived_from_positions(ds)
    sq = position_noise(ds)
    if not np.any(sq > 0):
        return []
    dt = log_dt(ds)
    if how is None and not looks_derived(ds, dt, sq):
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

