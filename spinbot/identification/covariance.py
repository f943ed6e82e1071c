"""Covariance of an identified theta from a noise model that respects the joints.

The torques of the three joints are in different units (N, N m, N) and carry noise of different
size, so the noise model has one variance per joint, sigma_j^2, each estimated from that joint's
own residuals. Every estimator here is linear in y, theta = P sum_j w_j X_j^T y_j, so its
covariance is the sandwich

    cov = P (sum_j w_j^2 sigma_j^2 X_j^T X_j) P^T

with X = Phi (least squares, P = (sum_j w_j Phi_j^T Phi_j)^-1) or X = Z, the instruments (IV,
P = (Z^T W Phi)^-1). ``hac``: samples along a trajectory are not independent (5.1b); the meat is
then the Newey-West (Bartlett kernel) estimate from the per-sample scores s_n = sum_j w_j X_nj r_nj,
summed over lags within each trajectory, so it is robust to autocorrelated and heteroscedastic
residuals.
"""

from __future__ import annotations

import math

import numpy as np

SE_KINDS = ("iid", "hac")


def bartlett_lags(n: int) -> int:
    """Newey-West's rule of thumb for the number of lags of n samples: floor(4 (n/100)^(2/9))."""
    return int(math.floor(4.0 * (max(n, 1) / 100.0) ** (2.0 / 9.0)))


def per_joint_meat(grams: list[np.ndarray], sigma2: np.ndarray, w: np.ndarray) -> np.ndarray:
    """sum_j w_j^2 sigma_j^2 G_j, with G_j = X_j^T X_j of joint j."""
    return sum(w[j] ** 2 * sigma2[j] * grams[j] for j in range(len(grams)))


def hac_meat(X: np.ndarray, r: np.ndarray, w: np.ndarray, traj: np.ndarray, lags: int) -> np.ndarray:
    """Newey-West meat from scores s_n = sum_j w_j X[n, j] r[n, j] (X: (N, 3, p), r: (N, 3)),
    Bartlett weights 1 - l / (lags + 1), lags within a trajectory only."""
    s = np.einsum("njp,nj->np", X, r * w)
    meat = s.T @ s
    for lag in range(1, lags + 1):
        if lag >= len(s):
            break
        keep = traj[lag:] == traj[:-lag]  # trajectories are contiguous blocks of rows
        a, b = s[lag:][keep], s[:-lag][keep]
        gamma = a.T @ b
        meat += (1.0 - lag / (lags + 1.0)) * (gamma + gamma.T)
    return meat


def sandwich(P: np.ndarray, meat: np.ndarray, bad: np.ndarray) -> np.ndarray:
    """P meat P^T; parameters the data does not determine get an infinite variance."""
    cov = P @ meat @ P.T
    cov = (cov + cov.T) / 2
    idx = np.flatnonzero(bad)
    cov[idx, :] = np.nan
    cov[:, idx] = np.nan
    cov[idx, idx] = np.inf
    return cov


def stderr(cov: np.ndarray) -> np.ndarray:
    d = np.diag(cov).copy()
    return np.sqrt(np.where(np.isnan(d), np.inf, np.clip(d, 0, None)))
