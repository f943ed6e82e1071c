"""The Spinbot's tracking controller: a 500 Hz digital PD with gravity compensation.

Once per control period T (the model's timestep) the controller samples the joint state and
the desired trajectory at t_k = k T and computes

    u_k = kp (q_des(t_k) - q(t_k)) + kd (qd_des(t_k) - qd(t_k)) + g_comp,   g_comp = [(m1 + m2) g, 0, 0]

which the motors hold (zero-order hold) over [t_k, t_k + T). The gains are the model's custom
numerics ``kp`` and ``kd`` (``models/spinbot/spinbot.xml``).

A sampled loop has a stability limit a continuous one does not: for a joint of inertia I the
closed loop of the held PD is stable only while kd T / I < 2 (and kp T^2 / (2 I) < kd T / I),
and well damped well below that. :func:`loop_margins` evaluates the exact discrete closed loop
(double integrator with zero-order hold) at each joint's smallest and largest inertia over its
range, and :meth:`PDController.check_stable` refuses a configuration that cannot work before
anything is simulated.
"""

from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numpy as np

from robokit.errors import InputError
from spinbot.dynamics import gravity_compensation
from spinbot.model import JOINTS, SpinbotParams, joint_ranges

KIND = "digital PD + gravity compensation, zero-order hold"
LAW = ("u_k = kp (q_des(t_k) - q(t_k)) + kd (qd_des(t_k) - qd(t_k)) + [(m1 + m2) g, 0, 0], "
       "computed once per control period T from the sampled state and held over [t_k, t_k + T)")
#: the stability limit of explicit RK4 on the real axis: |h lambda| < 2.785
RK4_LIMIT = 2.785


class PDController:
    """Digital PD + gravity compensation with the gains of a compiled model."""

    def __init__(self, params: SpinbotParams):
        self.kp = np.asarray(params.kp)
        self.kd = np.asarray(params.kd)
        self.g_comp = gravity_compensation(params)
        self.period = params.timestep

    def torque(self, q: np.ndarray, qd: np.ndarray, q_des: np.ndarray,
               qd_des: np.ndarray) -> np.ndarray:
        """The joint forces u (..., 3) for sampled states and desired states (..., 3)."""
        u = q_des - q
        u *= self.kp
        e = qd_des - qd
        e *= self.kd
        u += e
        u += self.g_comp
        return u

    def feedforward(self, q_des: np.ndarray, qd_des: np.ndarray) -> np.ndarray:
        """The part of the law known in advance: kp q_des + kd qd_des + g_comp (..., 3)."""
        ff = self.kp * q_des
        ff += self.kd * qd_des
        ff += self.g_comp
        return ff

    def describe(self) -> dict:
        """What a dataset's metadata says about its controller."""
        return {"kind": KIND, "law": LAW, "rate_hz": 1.0 / self.period,
                "period_s": self.period, "kp": self.kp.tolist(), "kd": self.kd.tolist()}


@dataclass(frozen=True)
class JointMargin:
    """The digital loop of one joint at its smallest and largest inertia.

    Attributes:
      joint: joint name.
      inertia: (smallest, largest) inertia over the joint ranges [kg, kg m^2].
      kd_t_over_i: kd T / I at the smallest inertia (stability needs < 2; < 1 is well damped).
      radius: largest |pole| of the discrete closed loop at the smallest inertia (< 1: stable).
      radius_slow: largest |pole| at the largest inertia (1 to round-off: the loop cannot
        move the joint).
      zeta: smallest damping ratio of the equivalent continuous poles (ln z / T).
      damping_t_over_i: b T / I at the smallest inertia, the viscous damping's stiffness for
        the integrator (RK4 needs < 2.785).
    """

    joint: str
    inertia: tuple[float, float]
    kd_t_over_i: float
    radius: float
    radius_slow: float
    zeta: float
    damping_t_over_i: float


def _poles(kp: float, kd: float, inertia: float, t: float) -> np.ndarray:
    a = np.array([[1 - kp * t * t / (2 * inertia), t - kd * t * t / (2 * inertia)],
                  [-kp * t / inertia, 1 - kd * t / inertia]])
    return np.linalg.eigvals(a)


def _zeta(z: np.ndarray, t: float) -> float:
    s = np.log(z.astype(complex)) / t
    mag = np.abs(s)
    return float(np.min(np.where(mag > 0, -s.real / np.where(mag > 0, mag, 1), 1.0)))


def joint_inertias(model: mujoco.MjModel) -> np.ndarray:
    """(3, 2) smallest and largest diagonal joint-space inertia of each joint over the ranges
    (the Spinbot's inertia matrix depends on q3 only; end effectors and armature included)."""
    rng = joint_ranges(model)
    d = mujoco.MjData(model)
    out = np.empty((3, 2))
    diag = []
    for q3 in rng[2]:
        d.qpos[:] = [np.mean(rng[0]), np.mean(rng[1]), q3]
        mujoco.mj_forward(model, d)
        full = np.zeros((model.nv, model.nv))
        mujoco.mj_fullM(model, d, full)
        diag.append(np.diag(full)[:3] + 0.0)
    diag = np.array(diag)
    out[:, 0], out[:, 1] = diag.min(axis=0), diag.max(axis=0)
    return out


def loop_margins(model: mujoco.MjModel, params: SpinbotParams) -> list[JointMargin]:
    """The digital loop's margins per joint (see :class:`JointMargin`)."""
    t = params.timestep
    inertia = joint_inertias(model)
    out = []
    for j, name in enumerate(JOINTS):
        kp, kd, b = params.kp[j], params.kd[j], params.damping[j]
        lo, hi = inertia[j]
        poles = [_poles(kp, kd, i, t) for i in (lo, hi)]
        out.append(JointMargin(
            joint=name, inertia=(float(lo), float(hi)), kd_t_over_i=float(kd * t / lo),
            radius=float(np.abs(poles[0]).max()), radius_slow=float(np.abs(poles[1]).max()),
            zeta=float(min(_zeta(p, t) for p in poles)), damping_t_over_i=float(b * t / lo)))
    return out


def check_stable(model: mujoco.MjModel, params: SpinbotParams) -> list[JointMargin]:
    """The margins, or InputError naming the joint and the option to change if the digital
    loop or the integrator cannot be stable."""
    margins = loop_margins(model, params)
    for m in margins:
        j = JOINTS.index(m.joint)
        if m.damping_t_over_i >= RK4_LIMIT:
            raise InputError(
                f"joint {m.joint}: damping {params.damping[j]:g} is too stiff for the "
                f"{1 / params.timestep:g} Hz step (b T / I = {m.damping_t_over_i:.3g}, RK4 needs "
                f"< {RK4_LIMIT}); lower --damping or raise --rate")
        if not m.radius < 1.0:
            t, lo = params.timestep, m.inertia[0]
            a, b = params.kp[j] * t * t / lo, params.kd[j] * t / lo
            extra = ", or raise --m2 or the --q3-range lower end" if m.joint == "q2" else ""
            if b >= 2:
                why, fix = f"kd T / I = {b:.3g}, it must stay below 2", f"lower --kd{extra}"
            else:
                why = f"kp T^2 / (2 I) = {a / 2:.3g} must stay below kd T / I = {b:.3g}"
                fix = "lower --kp or raise --kd"
            raise InputError(
                f"joint {m.joint}: the {1 / t:g} Hz digital PD is unstable at inertia {lo:.3g} "
                f"({why}); {fix}, or raise --rate")
        if not m.radius_slow < 1.0 - 1e-9:
            which = {"q1": "--m1 or --m2", "q2": "--m2 or the --q3-range upper end",
                     "q3": "--m2"}[m.joint]
            raise InputError(
                f"joint {m.joint}: at inertia {m.inertia[1]:.3g} the PD cannot move it (the "
                f"closed loop's slowest pole is at |z| = {m.radius_slow:.12g}); lower {which}, "
                "or raise --kp")
    return margins
