"""The course's discrete Dynamic Movement Primitive (homework 5.3), batched over weights.

    c_i   = exp(-alpha_z * i / (n - 1) * T_s),            i = 0..n-1
    h_i   = 0.5 / (0.65 * (c_{i+1} - c_i)^2),              h_{n-1} = h_{n-2}
    psi_i = exp(-h_i (x - c_i)^2)
    f(x)  = x * sum_i psi_i w_i / sum_i psi_i
    qdd   = tau^2 * (alpha * (beta * (g - q) - qd / tau) + f(x))
    x_0 = 1, q_0 = g, qd_0 = 0;  for k = 0..steps-2:
      qd_{k+1} = qd_k + qdd_k dt;  q_{k+1} = q_k + qd_{k+1} dt;  x_{k+1} = x_k - alpha_z x_k tau dt

Weights are laid out per joint: theta[0:n] joint 1, theta[n:2n] joint 2.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from robokit.errors import InputError


@dataclass(frozen=True)
class DMP:
    """DMP settings (the course's by default).

    Attributes:
      n_basis: basis functions per joint.
      goal: goal = start posture per joint [rad].
      start: initial position per joint [rad] (None: the goal, as in the course).
      alpha, beta, alpha_z: gains (beta = alpha / 4 by default).
      tau: temporal scaling.
      dt: sample period [s].
      steps: number of samples (index 0 is the initial state).
      T_s: the canonical system's time span in the centres.
    """

    n_basis: int = 5
    goal: tuple[float, ...] = (-np.pi, 0.0)
    start: tuple[float, ...] | None = None
    alpha: float = 25.0
    beta: float = 25.0 / 4.0
    alpha_z: float = 8.0 / 3.0
    tau: float = 1.0
    dt: float = 0.01
    steps: int = 100
    T_s: float = 1.0

    def __post_init__(self):
        if self.n_basis < 2:
            raise InputError(f"n_basis must be >= 2, got {self.n_basis}")
        if self.steps < 2 or self.dt <= 0 or self.tau <= 0:
            raise InputError("steps must be >= 2 and dt, tau > 0")

    @property
    def n_dims(self) -> int:
        return len(self.goal)

    @property
    def n_weights(self) -> int:
        return self.n_basis * self.n_dims

    def centres(self) -> tuple[np.ndarray, np.ndarray]:
        n = self.n_basis
        c = np.exp(-self.alpha_z * np.arange(n) / (n - 1) * self.T_s)
        h = np.empty(n)
        h[:-1] = 0.5 / (0.65 * np.diff(c) ** 2)
        h[-1] = h[-2]
        return c, h

    def phase(self) -> np.ndarray:
        """x_k for k = 0..steps-1."""
        x = np.empty(self.steps)
        x[0] = 1.0
        for k in range(self.steps - 1):
            x[k + 1] = x[k] - self.alpha_z * x[k] * self.tau * self.dt
        return x

    def features(self) -> np.ndarray:
        """(steps, n_basis): f(x_k) = features[k] @ w."""
        c, h = self.centres()
        x = self.phase()[:, None]
        psi = np.exp(-h * (x - c) ** 2)
        return x * psi / psi.sum(axis=1, keepdims=True)

    def rollout(self, weights: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Desired (q, qd), each (B, steps, n_dims), for weights (B, n_weights)."""
        try:
            w = np.asarray(weights, dtype=float)
        except (TypeError, ValueError):
            raise InputError(f"weights must be numbers of shape (B, {self.n_weights})") from None
        if w.ndim != 2 or w.shape[1] != self.n_weights:
            raise InputError(f"weights must have shape (B, {self.n_weights}), got {w.shape}")
        if not np.all(np.isfinite(w)):
            raise InputError("weights have non-finite values (NaN or inf)")
        b = w.shape[0]
        w = w.reshape(b, self.n_dims, self.n_basis)
        # step-major (steps, B, dims): each step's rows are contiguous, and every operation
        # writes into a buffer; the same operations in the same order as the equations above,
        # so the same bits as a plain per-step loop, 2.5x faster for a batch of 250
        f = np.einsum("kn,bjn->kbj", self.features(), w)
        g = np.asarray(self.goal, dtype=float)
        q = np.empty((self.steps, b, self.n_dims))
        qd = np.empty_like(q)
        q[0] = g if self.start is None else np.asarray(self.start, dtype=float)
        qd[0] = 0.0
        t2, a, be, dt, tau = self.tau**2, self.alpha, self.beta, self.dt, self.tau
        step = np.empty((b, self.n_dims))  # qdd_k dt, then qd_{k+1} dt
        tmp = np.empty_like(step)
        for k in range(self.steps - 1):
            # qdd = tau^2 (alpha (beta (g - q) - qd / tau) + f)
            np.subtract(g, q[k], out=step)
            step *= be
            np.divide(qd[k], tau, out=tmp)
            step -= tmp
            step *= a
            step += f[k]
            step *= t2
            step *= dt
            np.add(qd[k], step, out=qd[k + 1])
            np.multiply(qd[k + 1], dt, out=step)
            np.add(q[k], step, out=q[k + 1])
        return q.transpose(1, 0, 2).copy(), qd.transpose(1, 0, 2).copy()

    def linear_map(self) -> tuple[np.ndarray, np.ndarray]:
        """q_des = q_free + A @ theta: (steps*dims,) and (steps*dims, n_weights)."""
        q0, _ = self.rollout(np.zeros((1, self.n_weights)))
        eye = np.eye(self.n_weights)
        q1, _ = self.rollout(eye)
        a = (q1 - q0).reshape(self.n_weights, -1).T
        return q0.reshape(-1), a

    def imitate(self, q_demo: np.ndarray, reg: float = 0.0) -> np.ndarray:
        """Least-squares weights whose trajectory best matches a demonstration (steps, dims);
        ``reg`` > 0 adds ridge regularization."""
        q_demo = np.asarray(q_demo, dtype=float)
        if q_demo.shape != (self.steps, self.n_dims):
            raise InputError(f"demonstration must be ({self.steps}, {self.n_dims}), got {q_demo.shape}")
        q0, a = self.linear_map()
        lhs = np.vstack([a, np.sqrt(reg) * np.eye(a.shape[1])])
        rhs = np.concatenate([q_demo.reshape(-1) - q0, np.zeros(a.shape[1])])
        return np.linalg.lstsq(lhs, rhs, rcond=None)[0]


COURSE = DMP()


def desired_trajectory(weights: np.ndarray, dmp: DMP = COURSE) -> tuple[np.ndarray, np.ndarray]:
    """(q_des, qd_des) for weights (10,) -> (100, 2) each, or (B, 10) -> (B, 100, 2) each."""
    try:
        w = np.asarray(weights, dtype=float)
    except (TypeError, ValueError):
        raise InputError(f"weights must be numbers of shape ({dmp.n_weights},) or "
                         f"(B, {dmp.n_weights})") from None
    if w.ndim not in (1, 2) or w.shape[-1] != dmp.n_weights:
        raise InputError(f"weights must have shape ({dmp.n_weights},) or (B, {dmp.n_weights}), "
                         f"got {w.shape}")
    q, qd = dmp.rollout(np.atleast_2d(w))
    return (q[0], qd[0]) if w.ndim == 1 else (q, qd)
