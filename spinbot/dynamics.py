"""Analytic inverse dynamics of the Spinbot (homework 5.1), vectorized over batches.

    u1 = (m1 + m2) (qdd1 + g)                         + b1 qd1 + F1 sign(qd1)
    u2 = m2 (2 qd3 qd2 q3 + q3^2 qdd2) + I2 qdd2      + b2 qd2 + F2 sign(qd2)
    u3 = m2 (qdd3 - q3 qd2^2)                         + b3 qd3 + F3 sign(qd3)

The first column is the homework's model; I2 (rotor inertia of joint 2), b (viscous damping)
and F (Coulomb friction) are zero by default and read from the model's parameters.
"""

from __future__ import annotations

import numpy as np

from spinbot.model import SpinbotParams


def inverse_dynamics(
    q: np.ndarray, qd: np.ndarray, qdd: np.ndarray, params: SpinbotParams
) -> np.ndarray:
    """Joint forces u (..., 3) for positions, velocities and accelerations of shape (..., 3).

    Units: q [m, rad, m], qd [m/s, rad/s, m/s], qdd [m/s^2, rad/s^2, m/s^2],
    u [N, N m, N].
    """
    q, qd, qdd = (np.asarray(a, dtype=float) for a in (q, qd, qdd))
    m1, m2, g = params.m1, params.m2, params.g
    q3 = q[..., 2]
    qd2, qd3 = qd[..., 1], qd[..., 2]
    u = np.empty(np.broadcast_shapes(q.shape, qd.shape, qdd.shape))
    u[..., 0] = (m1 + m2) * (qdd[..., 0] + g)
    u[..., 1] = m2 * (2.0 * qd3 * qd2 * q3 + q3**2 * qdd[..., 1]) + params.rotor_inertia * qdd[
        ..., 1
    ]
    u[..., 2] = m2 * (qdd[..., 2] - q3 * qd2**2)
    u += np.asarray(params.damping) * qd + np.asarray(params.friction) * np.sign(qd)
    return u


def gravity_compensation(params: SpinbotParams) -> np.ndarray:
    """Generalized gravity force (3,) the controller feeds forward: [(m1+m2) g, 0, 0]."""
    return np.array([(params.m1 + params.m2) * params.g, 0.0, 0.0])
