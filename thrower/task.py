"""The throwing task: batched MuJoCo rollouts of DMP-driven PD tracking and the course's reward.

Evaluation runs through ``mujoco.batch.Batch.rollout`` on all threads: the PD law lives in the
model's actuators and the release is the weld ``hold`` switched off through ``eq_active`` as a
rollout input, so no Python runs per physics step. Every simulation is independent, so results
are bit-identical for any thread count and batch split.
"""

from __future__ import annotations

import contextlib
import math
import os
from dataclasses import dataclass, field

import mujoco
import numpy as np
from mujoco import batch as mjbatch

from robokit.errors import InputError
from robokit.paths import model_path
from thrower.dmp import COURSE, DMP

TARGET_MEASURES = ("final", "closest", "height")


@dataclass(frozen=True)
class ThrowConfig:
    """Task settings (the homework's by default).

    Attributes:
      kp: PD position gain [N m/rad]; kd defaults to 2 sqrt(kp) [N m s/rad].
      gravity_compensation: cancel gravity on the arm (the links' gravcomp). On by default:
        the course's toy arm feels no gravity, so this keeps the task's PD behaviour (and the
        reward's effort term, which counts only the PD torque) comparable to it.
      torque_limit: |u| limit per joint [N m], None for none.
      release_step: sample index at which the ball is released.
      target: (x, z) [m] relative to the shoulder.
      measure: 'final' (course: ball at the last sample), 'closest' (closest approach after
        release) or 'height' (where the ball comes down through the target's height).
      substeps: physics steps per 0.01 s control step (timestep = dt / substeps).
      threads: rollout threads (0: all CPUs).
    """

    kp: float = 1400.0
    kd: float | None = None
    gravity_compensation: bool = True
    torque_limit: float | None = None
    release_step: int = 50
    target: tuple[float, float] = (2.0, 1.0)
    measure: str = "final"
    substeps: int = 3
    dmp: DMP = field(default_factory=lambda: COURSE)
    threads: int = 0

    def __post_init__(self):
        if not (math.isfinite(self.kp) and self.kp > 0):
            raise InputError(f"kp must be > 0, got {self.kp}")
        if self.kd is not None and not (math.isfinite(self.kd) and self.kd >= 0):
            raise InputError(f"kd must be >= 0, got {self.kd}")
        if self.torque_limit is not None and not self.torque_limit > 0:
            raise InputError(f"torque limit must be > 0 N m, got {self.torque_limit}")
        if not 0 < self.release_step < self.dmp.steps:
            raise InputError(f"release step must be in 1..{self.dmp.steps - 1}")
        if self.measure not in TARGET_MEASURES:
            raise InputError(f"unknown measure {self.measure!r}; use {', '.join(TARGET_MEASURES)}")
        if self.substeps < 1:
            raise InputError(f"substeps must be >= 1, got {self.substeps}")

    @property
    def kd_value(self) -> float:
        return 2.0 * math.sqrt(self.kp) if self.kd is None else float(self.kd)


def build_model(config: ThrowConfig) -> mujoco.MjModel:
    """Compile the thrower scene with the config's gains, limits, gravity compensation, dt."""
    spec = mujoco.MjSpec.from_file(str(model_path("thrower", "scene.xml")))
    spec.option.timestep = config.dmp.dt / config.substeps
    for name in ("tau1", "tau2"):
        act = spec.actuator(name)
        act.biasprm = [0.0, -config.kp, -config.kd_value] + [0.0] * 7
        if config.torque_limit is not None:
            act.forcelimited = mujoco.mjtLimited.mjLIMITED_TRUE
            act.forcerange = [-config.torque_limit, config.torque_limit]
    for body in ("upper_arm", "forearm"):
        spec.body(body).gravcomp = 1.0 if config.gravity_compensation else 0.0
    return spec.compile()


@contextlib.contextmanager
def _quiet_stderr():
    """Silence MuJoCo's C-level warnings (an unstable rollout prints thousands of lines);
    instability is detected from the batch's warning counters instead."""
    try:
        fd = os.dup(2)
    except OSError:  # pragma: no cover
        yield
        return
    try:
        with open(os.devnull, "w") as null:
            os.dup2(null.fileno(), 2)
            yield
    finally:
        os.dup2(fd, 2)
        os.close(fd)


class ThrowTask:
    """The ball-throwing task. ``rewards(thetas)`` maps (B, 10) DMP weights to (B,) returns."""

    def __init__(self, config: ThrowConfig | None = None, **kwargs):
        self.config = config or ThrowConfig(**kwargs)
        cfg = self.config
        self.model = build_model(cfg)
        self.dmp = cfg.dmp
        self.target = np.asarray(cfg.target, dtype=float)
        m = self.model
        self._ball_q = m.jnt_qposadr[m.joint("ball").id]
        self._ball_v = m.jnt_dofadr[m.joint("ball").id]
        self._arm_q = [m.jnt_qposadr[m.joint(j).id] for j in ("shoulder", "elbow")]
        self._arm_v = [m.jnt_dofadr[m.joint(j).id] for j in ("shoulder", "elbow")]
        self._spec = mujoco.mjtState.mjSTATE_CTRL | mujoco.mjtState.mjSTATE_EQ_ACTIVE
        self._batch: mjbatch.Batch | None = None

    # ------------------------------------------------------------------ simulation
    def _get_batch(self, n: int) -> mjbatch.Batch:
        if self._batch is None or self._batch.nsim < n:
            self._batch = mjbatch.Batch(self.model, nsim=max(n, 1), nthread=self.config.threads)
        return self._batch

    def simulate(self, q_des: np.ndarray, qd_des: np.ndarray) -> dict[str, np.ndarray]:
        """Roll out desired trajectories (B, steps, 2); states at every sample (B, steps, ...)."""
        cfg = self.config
        b, steps, _ = q_des.shape
        sub = cfg.substeps
        kd = cfg.kd_value
        ctrl = cfg.kp * q_des[:, :-1] + kd * qd_des[:, :-1]  # held over each control step
        eq = (np.arange(steps - 1) < cfg.release_step).astype(float)
        control = np.empty((b, steps - 1, 3))
        control[..., :2] = ctrl
        control[..., 2] = eq
        control = np.repeat(control, sub, axis=1)
        batch = self._get_batch(b)
        ids = np.arange(b)
        batch.reset(ids=ids, keyframe=0, stage=mujoco.mjtStage.mjSTAGE_NONE)
        q0 = np.asarray(batch.qpos[0]).copy()
        v0 = np.zeros(self.model.nv)
        w0 = np.asarray(batch.warning[:b]).sum(axis=(1, 2)).copy()
        with _quiet_stderr():
            out = batch.rollout((steps - 1) * sub, control=control, control_spec=int(self._spec),
                                record=("qpos", "qvel"), ids=ids)
        warn = np.asarray(batch.warning[:b]).sum(axis=(1, 2)) - w0
        qpos = np.concatenate([np.broadcast_to(q0, (b, 1, q0.size)),
                               out["qpos"][:, sub - 1 :: sub]], axis=1)
        qvel = np.concatenate([np.broadcast_to(v0, (b, 1, v0.size)),
                               out["qvel"][:, sub - 1 :: sub]], axis=1)
        finite = np.all(np.isfinite(qpos), axis=(1, 2)) & np.all(np.isfinite(qvel), axis=(1, 2))
        huge = np.any(np.abs(qvel) > 1e6, axis=(1, 2))
        return {"qpos": qpos, "qvel": qvel, "unstable": (warn > 0) | ~finite | huge}

    def rollout(self, thetas: np.ndarray) -> dict[str, np.ndarray]:
        """Everything about a batch of throws; arrays have a leading batch axis.

        Returns time (B, steps), q, qd, u, q_des, qd_des (B, steps, 2), ball_pos, ball_vel
        (B, steps, 2) in the arm plane (x, z) relative to the shoulder [m, m/s], reward (B,),
        distance (B,) to the target by the configured measure [m], unstable (B,) bool, and
        MuJoCo's full state_qpos (B, steps, nq) and state_qvel (B, steps, nv) per sample.
        """
        thetas = self._check(thetas)
        q_des, qd_des = self.dmp.rollout(thetas)
        return self.rollout_desired(q_des, qd_des)

    def rollout_desired(self, q_des: np.ndarray, qd_des: np.ndarray) -> dict[str, np.ndarray]:
        """As :meth:`rollout`, for arbitrary desired trajectories (B, steps, 2) (no DMP)."""
        q_des, qd_des = np.asarray(q_des, dtype=float), np.asarray(qd_des, dtype=float)
        if q_des.shape != qd_des.shape or q_des.shape[1:] != (self.dmp.steps, 2):
            raise InputError(f"desired trajectories must be (B, {self.dmp.steps}, 2)")
        sim = self.simulate(q_des, qd_des)
        qpos, qvel = sim["qpos"], sim["qvel"]
        q = qpos[..., self._arm_q]
        qd = qvel[..., self._arm_v]
        u = self.config.kp * (q_des - q) + self.config.kd_value * (qd_des - qd)
        if self.config.torque_limit is not None:
            u = np.clip(u, -self.config.torque_limit, self.config.torque_limit)
        ball_pos = qpos[..., self._ball_q + np.array([0, 2])]
        ball_vel = qvel[..., self._ball_v + np.array([0, 2])]
        dist = self._distance(ball_pos)
        with np.errstate(over="ignore", invalid="ignore"):
            reward = -1e4 * dist**2 - 1e-4 * np.sum(u**2, axis=(1, 2))
        unstable = sim["unstable"] | ~np.isfinite(reward)
        b = q_des.shape[0]
        return {
            "time": np.broadcast_to(np.arange(self.dmp.steps) * self.dmp.dt, (b, self.dmp.steps)),
            "q": q, "qd": qd, "u": u, "q_des": q_des, "qd_des": qd_des,
            "ball_pos": ball_pos, "ball_vel": ball_vel,
            "reward": reward, "distance": dist, "unstable": unstable,
            "state_qpos": qpos, "state_qvel": qvel,
        }

    def rewards(self, thetas: np.ndarray) -> np.ndarray:
        """R(theta) for (B, 10) weights -> (B,). Unstable simulations get -inf."""
        r = self.rollout(thetas)
        return np.where(r["unstable"], -np.inf, r["reward"])

    def _distance(self, ball_pos: np.ndarray) -> np.ndarray:
        m = self.config.measure
        d = ball_pos - self.target
        if m == "final":
            return np.linalg.norm(d[:, -1], axis=-1)
        after = d[:, self.config.release_step :]
        if m == "closest":
            return np.linalg.norm(after, axis=-1).min(axis=1)
        # height: x where the ball comes down through the target's height (last crossing)
        z = ball_pos[:, self.config.release_step :, 1] - self.target[1]
        out = np.linalg.norm(d[:, -1], axis=-1)
        for i in range(ball_pos.shape[0]):
            cross = np.flatnonzero((z[i, :-1] > 0) & (z[i, 1:] <= 0))
            if cross.size:
                k = cross[-1]
                s = z[i, k] / (z[i, k] - z[i, k + 1])
                x = after[i, k, 0] + s * (after[i, k + 1, 0] - after[i, k, 0])
                out[i] = abs(x)
        return out

    def _check(self, thetas) -> np.ndarray:
        t = np.asarray(thetas, dtype=float)
        if t.ndim == 1:
            t = t[None]
        if t.ndim != 2 or t.shape[1] != self.dmp.n_weights:
            raise InputError(f"theta must have {self.dmp.n_weights} values per row, got shape "
                             f"{np.shape(thetas)}")
        if not np.all(np.isfinite(t)):
            raise InputError("theta has non-finite values")
        return t
