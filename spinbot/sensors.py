"""The Spinbot's sensor model: Gaussian noise on the logged signals, and velocities and
accelerations derived from (noisy) positions by a Savitzky-Golay filter, as on a real robot."""

from __future__ import annotations

import argparse
import math

import numpy as np
from scipy.signal import savgol_filter

from robokit.errors import InputError

#: signal groups that can carry noise: q [m, rad], qd [m/s, rad/s], qdd [m/s^2, rad/s^2],
#: u [N, N m]
NOISE_KEYS = ("q", "qd", "qdd", "u")
DIFFERENTIATE = ("none", "savgol")


def parse_noise(text: str) -> dict[str, float]:
    """'0.01' -> the same std on every signal group; 'q=1e-4,u=0.1' -> per group."""
    text = text.strip()
    if "=" not in text:
        try:
            v = float(text)
        except ValueError:
            raise argparse.ArgumentTypeError(
                f"noise: expected a number or KEY=SIGMA list, got {text!r}") from None
        return {k: v for k in NOISE_KEYS}
    out = {}
    for part in text.split(","):
        key, _, val = part.partition("=")
        key = key.strip()
        if key not in NOISE_KEYS:
            raise argparse.ArgumentTypeError(
                f"noise: unknown signal {key!r}; use {', '.join(NOISE_KEYS)}")
        try:
            out[key] = float(val)
        except ValueError:
            raise argparse.ArgumentTypeError(f"noise: {key} needs a number, got {val!r}") from None
    return out


def check_noise(noise: dict) -> dict[str, float]:
    """Validate a noise mapping {group: std}; returns it with float values."""
    if not isinstance(noise, dict):
        raise InputError(f"noise must be a mapping {{group: std}}, got {type(noise).__name__}")
    bad = set(noise) - set(NOISE_KEYS)
    if bad:
        raise InputError(f"unknown noise keys {sorted(bad)}; valid: {', '.join(NOISE_KEYS)}")
    out = {}
    for k, v in noise.items():
        if isinstance(v, bool) or not isinstance(v, (int, float, np.integer, np.floating)) or not (
                math.isfinite(v) and v >= 0):
            raise InputError(f"noise {k} must be a finite std >= 0, got {v!r}")
        out[k] = float(v)
    return out


def check_savgol(window: int, order: int) -> None:
    if window % 2 == 0 or window < 3 or order >= window or order < 2:
        raise InputError(
            f"savgol window must be odd >= 3 and > order >= 2, got window {window}, order {order}")


def differentiate(q: np.ndarray, dt: float, window: int, order: int,
                  axis: int = 1) -> tuple[np.ndarray, np.ndarray]:
    """Velocities and accelerations of positions ``q`` sampled every ``dt`` [s] along ``axis``
    (Savitzky-Golay, polynomial ``order`` over ``window`` samples)."""
    qd = savgol_filter(q, window, order, deriv=1, delta=dt, axis=axis, mode="interp")
    qdd = savgol_filter(q, window, order, deriv=2, delta=dt, axis=axis, mode="interp")
    return qd, qdd


def apply(log: dict[str, np.ndarray], noise: dict[str, float], rng: np.random.Generator,
          dt: float, method: str = "none", window: int = 21, order: int = 3) -> None:
    """Sensor noise on the (B, n, 3) signals of ``log`` (in place), then, with
    ``method='savgol'``, qd and qdd re-derived from the noisy positions."""
    for key in NOISE_KEYS:
        sigma = float(noise.get(key, 0.0))
        if sigma > 0:
            log[key] = log[key] + rng.normal(0.0, sigma, log[key].shape)
    if method == "savgol":
        log["qd"], log["qdd"] = differentiate(log["q"], dt, window, order, axis=1)
