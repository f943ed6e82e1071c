"""The throwing task: batched MuJoCo rollouts of DMP-driven PD tracking and the course's reward.

Evaluation runs through ``mujoco.batch.Batch.rollout`` on all threads (or MuJoCo Warp with
``backend='warp'``, :mod:`thrower.warp_backend`): the PD law lives in the model's actuators and
the release is the weld ``hold`` switched off through ``eq_active`` as a rollout input, so no
Python runs per physics step. Every simulation is independent, so results are bit-identical for
any thread count and batch split. How runs become converged numbers: :mod:`thrower.physics`.

The settings and the model (``ThrowConfig``, ``build_model``, the constants of the course):
:mod:`thrower.model`, whose names this module also gives.
"""

from __future__ import annotations

import os
from dataclasses import dataclass

import mujoco
import numpy as np

from robokit.errors import InputError
from thrower import physics as ph
from thrower.model import (  # noqa: F401 - the settings' names, importable from here as before
    ARM_BODIES,
    ARM_JOINTS,
    BACKENDS,
    DEFAULT_SUBSTEPS,
    FAST_SUBSTEPS,
    PHYSICS,
    RELEASE_STEP,
    RELEASE_TIME,
    REWARD_DISTANCE_WEIGHT,
    REWARD_EFFORT_WEIGHT,
    TARGET_MEASURES,
    ModelParameters,
    ThrowConfig,
    _accurate_substeps_message,
    build_model,
)


@dataclass(frozen=True)
class ThrowResult:
    """A batch of B throws sampled at the DMP's rate (``steps`` samples, index 0 = the start).

    Every array has the leading batch axis B; the arm plane is (x, z) relative to the shoulder.

    Attributes:
      time: (B, steps) sample times [s].
      q, qd: (B, steps, 2) joint angles [rad] and velocities [rad/s] (shoulder, elbow).
      u: (B, steps, 2) PD torques at the samples [N m] (clipped to the torque limit).
      q_des, qd_des: (B, steps, 2) desired trajectory [rad, rad/s].
      ball_pos, ball_vel: (B, steps, 2) ball position [m] and velocity [m/s].
      reward: (B,) the course's R = -1e4 |b_T - target|^2 - 1e-4 sum |u|^2.
      distance: (B,) distance to the target by the configured measure [m].
      unstable: (B,) bool, the simulation blew up (warnings, non-finite or runaway states).
      state_qpos, state_qvel: (B, steps, nq) and (B, steps, nv): MuJoCo's full state per sample.
      ball_final: (B, 2) the landing point b_T that the reward scores [m] (what an episodic
        environment observes).
      effort: (B,) sum over the samples of |u|^2 [N^2 m^2], the reward's effort term.
      physics: the task's physics setting.

    With ``physics='fast'`` or ``'reference'`` everything comes from one simulation. With
    ``'accurate'`` every trajectory array (q ... ball_vel, state_*) is one real simulation at
    the task's timestep, while ``ball_final``, ``effort``, ``distance`` and ``reward`` come from
    the converged scheme of :mod:`thrower.physics` (so ``ball_final`` differs from
    ``ball_pos[:, -1]`` by that run's discretization error, about 2.5 cm for a fast throw).
    """

    time: np.ndarray
    q: np.ndarray
    qd: np.ndarray
    u: np.ndarray
    q_des: np.ndarray
    qd_des: np.ndarray
    ball_pos: np.ndarray
    ball_vel: np.ndarray
    reward: np.ndarray
    distance: np.ndarray
    unstable: np.ndarray
    state_qpos: np.ndarray
    state_qvel: np.ndarray
    ball_final: np.ndarray
    effort: np.ndarray
    physics: str = "fast"

    @property
    def returns(self) -> np.ndarray:
        """(B,) the reward, -inf where the simulation is unstable (what the search maximizes)."""
        return np.where(self.unstable, -np.inf, self.reward)


class ThrowTask:
    """The ball-throwing task. ``rewards(thetas)`` maps (B, n_weights) DMP weights to (B,) returns.

    ``ThrowTask(config)`` or ``ThrowTask(**fields)`` with the fields of :class:`ThrowConfig`.
    """

    def __init__(self, config: ThrowConfig | None = None, **kwargs):
        if config is not None and kwargs:
            raise InputError("give either a ThrowConfig or keyword fields, not both")
        if config is not None and not isinstance(config, ThrowConfig):
            raise InputError(f"config must be a ThrowConfig, got {type(config).__name__}")
        if config is None:
            valid = set(ThrowConfig.__dataclass_fields__)
            unknown = sorted(set(kwargs) - valid)
            if unknown:
                raise InputError(f"unknown ThrowTask setting {', '.join(map(repr, unknown))}; "
                                 f"valid: {', '.join(sorted(valid))}")
            config = ThrowConfig(**kwargs)
        self.config = cfg = config
        self.dmp = cfg.dmp
        self.model = m = build_model(cfg)
        self.params = ModelParameters.read(m, self.dmp.dt)
        tgt = cfg.target if cfg.target is not None else self.params.target
        self.target = np.asarray(tgt, dtype=float)
        self._ball_q = m.jnt_qposadr[m.joint("ball").id]
        self._ball_v = m.jnt_dofadr[m.joint("ball").id]
        self._arm_q = [m.jnt_qposadr[m.joint(j).id] for j in ARM_JOINTS]
        self._arm_v = [m.jnt_dofadr[m.joint(j).id] for j in ARM_JOINTS]
        self._act = [m.actuator(j).id for j in ARM_JOINTS]
        self._eq = m.equality("hold").id
        self._key = m.keyframe("home").id
        self._spec = int(mujoco.mjtState.mjSTATE_CTRL | mujoco.mjtState.mjSTATE_EQ_ACTIVE)
        self._floor = float(m.geom("floor").pos[2] + m.geom_size[m.geom("ball_geom").id][0])
        n, sub, rel = self.dmp.steps - 1, self.params.substeps, cfg.release_step
        self.trajectory = ph.Leg(ph.Run(m, sub), 0, n)
        """The one real simulation at the task's timestep whose arrays :meth:`rollout` reports."""
        legs = [self.trajectory]
        if cfg.physics == "accurate":
            if sub < 3:  # the model's own timestep (substeps None) is too coarse
                raise InputError(_accurate_substeps_message(sub))
            legs = ph.accurate_legs(m, sub, n, rel, self.dmp.dt)
        self.legs = tuple(legs)
        """The runs :meth:`rewards` makes, in order (``accurate``: :mod:`thrower.physics`)."""
        self._backend = None
        self._part_backends: list[ph.CpuBackend] = []  # rewards()'s threads' (see _parts)

    @property
    def backend(self):
        """The backend that runs the simulations (made on first use: Warp only when asked)."""
        if self._backend is None:
            if self.config.backend == "warp":
                from thrower import warp_backend

                self._backend = warp_backend.WarpBackend(self.config.warp_device)
            else:
                self._backend = ph.CpuBackend(self.config.threads)
        return self._backend

    @property
    def bytes_per_rollout(self) -> float:
        """Memory one throw of a batch needs while it is simulated [bytes]: the recorded states
        and controls at every physics step, for each run the physics makes (an estimate)."""
        m = self.model
        per_step = (m.nq + m.nv + m.nu + 1) * 8.0 * 2  # recorded state, controls and their copy
        return per_step * sum((g.stop - g.start) * g.run.substeps for g in self.legs)

    def check_batch(self, batch: int) -> None:
        """Refuse, before allocating, a batch of throws that does not fit in memory."""
        from robokit import memory

        memory.check(batch * self.bytes_per_rollout, f"{batch} throws simulated at once",
                     "fewer trials or episodes per iteration")

    @property
    def n_weights(self) -> int:
        return self.dmp.n_weights

    @property
    def release_time(self) -> float:
        """[s]"""
        return self.config.release_step * self.dmp.dt

    # ------------------------------------------------------------------ simulation
    def simulate(self, q_des: np.ndarray, qd_des: np.ndarray, *, leg: int | None = None,
                 qpos0: np.ndarray | None = None, qvel0: np.ndarray | None = None
                 ) -> ph.Simulation:
        """Roll out desired trajectories (B, steps, 2) in one real simulation: by default the
        :attr:`trajectory` run at the task's timestep over the whole motion, else run ``leg`` of
        :attr:`legs` over its control steps (from ``qpos0``, ``qvel0`` at its first sample;
        default: the keyframe)."""
        if leg is not None and not (isinstance(leg, int) and 0 <= leg < len(self.legs)):
            raise InputError(f"physics {self.config.physics!r} runs {len(self.legs)} leg(s), "
                             f"no leg {leg!r}")
        return self._simulate(self.backend, q_des, qd_des, leg, qpos0, qvel0)

    def _simulate(self, backend, q_des: np.ndarray, qd_des: np.ndarray, leg: int | None,
                  qpos0: np.ndarray | None = None, qvel0: np.ndarray | None = None
                  ) -> ph.Simulation:
        """:meth:`simulate` on ``backend``."""
        par, m = self.params, self.model
        g = self.trajectory if leg is None else self.legs[leg]
        b = q_des.shape[0]
        if qpos0 is None:
            qpos0 = np.broadcast_to(m.key_qpos[self._key], (b, m.nq))
            qvel0 = np.broadcast_to(m.key_qvel[self._key], (b, m.nv))
        qpos0, qvel0 = np.ascontiguousarray(qpos0, float), np.ascontiguousarray(qvel0, float)
        if g.stop <= g.start:  # an empty leg (a release inside the window, or at the end)
            return ph.Simulation(qpos=qpos0[:, None].copy(), qvel=qvel0[:, None].copy(),
                                 unstable=np.zeros(b, bool))
        k = slice(g.start, g.stop)
        control = np.zeros((b, g.stop - g.start, m.nu + m.neq))
        control[..., self._act] = par.kp * q_des[:, k] + par.kd * qd_des[:, k]  # held per step
        control[..., m.nu + self._eq] = np.arange(g.start, g.stop) < self.config.release_step
        return backend.run(g.run, self._key, control, qpos0, qvel0, self._spec)

    def _terms(self, qpos: np.ndarray, qvel: np.ndarray, q_des: np.ndarray,
               qd_des: np.ndarray) -> ph.Terms:
        par = self.params
        q = qpos[..., self._arm_q]
        qd = qvel[..., self._arm_v]
        with np.errstate(over="ignore", invalid="ignore"):
            u = par.kp * (q_des - q) + par.kd * (qd_des - qd)
            if par.torque_limit is not None:
                u = np.clip(u, -par.torque_limit, par.torque_limit)
            effort = np.sum(u**2, axis=(1, 2))
        return ph.Terms(q=q, qd=qd, u=u, effort=effort,
                        ball_pos=qpos[..., self._ball_q + np.array([0, 2])],
                        ball_vel=qvel[..., self._ball_v + np.array([0, 2])])

    def _converged(self, q_des: np.ndarray, qd_des: np.ndarray,
                   trajectory: ph.Simulation | None = None, backend=None
                   ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """``accurate``: the ball's trajectory (B, steps, 2), the effort (B,) and the unstable
        flags from the five legs (see :mod:`thrower.physics`). ``trajectory``: the whole-motion
        run at the task's timestep, whose first samples are leg 0's (bit for bit), if made."""
        legs = self.legs
        backend = self.backend if backend is None else backend
        start, rel = legs[2].start, legs[2].stop
        if trajectory is not None:
            fine = ph.Simulation(trajectory.qpos[:, : start + 1], trajectory.qvel[:, : start + 1],
                                 trajectory.unstable)
        else:
            fine = self._simulate(backend, q_des, qd_des, 0)
        coarse = self._simulate(backend, q_des, qd_des, 1)
        quat = slice(self._ball_q + 3, self._ball_q + 7)
        qpos, qvel = ph.extrapolated(fine, coarse, legs[0].run.substeps, legs[1].run.substeps,
                                     quat)
        w = self._simulate(backend, q_des, qd_des, 2, qpos[:, -1], qvel[:, -1])
        after = [self._simulate(backend, q_des, qd_des, i, w.qpos[:, -1], w.qvel[:, -1])
                 for i in (3, 4)]
        qpos2, qvel2 = ph.extrapolated(*after, legs[3].run.substeps, legs[4].run.substeps, quat)
        ext = self._terms(np.concatenate([qpos, w.qpos[:, 1:], qpos2[:, 1:]], axis=1),
                          np.concatenate([qvel, w.qvel[:, 1:], qvel2[:, 1:]], axis=1),
                          q_des, qd_des)
        tail = np.arange(self.dmp.steps - rel) * self.dmp.dt
        fly = ph.flight(w.qpos[:, -1, self._ball_q + np.array([0, 2])],
                        w.qvel[:, -1, self._ball_v + np.array([0, 2])],
                        self.model.opt.gravity[[0, 2]], tail)
        ball = ext.ball_pos.copy()
        # the closed form holds until the ball meets the floor (z = -8 m); a throw that
        # reaches it keeps the extrapolated trajectory
        free = ~np.any(fly[..., 1] < self._floor, axis=1)
        ball[free, rel:] = fly[free]
        unstable = fine.unstable | coarse.unstable | w.unstable | after[0].unstable
        return ball, ext.effort, unstable | after[1].unstable

    def rollout(self, thetas: np.ndarray) -> ThrowResult:
        """Everything about a batch of throws (B, n_weights) or one (n_weights,): see
        :class:`ThrowResult`."""
        thetas = self._check(thetas)
        q_des, qd_des = self.dmp.rollout(thetas)
        return self.rollout_desired(q_des, qd_des)

    def rollout_desired(self, q_des: np.ndarray, qd_des: np.ndarray) -> ThrowResult:
        """As :meth:`rollout`, for arbitrary desired trajectories (B, steps, 2) (no DMP)."""
        q_des, qd_des = np.asarray(q_des, dtype=float), np.asarray(qd_des, dtype=float)
        want = (self.dmp.steps, self.dmp.n_dims)
        if q_des.ndim != 3 or q_des.shape != qd_des.shape or q_des.shape[1:] != want:
            raise InputError(f"desired trajectories q_des, qd_des must both be (B, {want[0]}, "
                             f"{want[1]}), got {q_des.shape} and {qd_des.shape}")
        if not (np.all(np.isfinite(q_des)) and np.all(np.isfinite(qd_des))):
            raise InputError("desired trajectories have non-finite values")
        sim = self.simulate(q_des, qd_des)
        t = self._terms(sim.qpos, sim.qvel, q_des, qd_des)
        ball, effort, unstable = t.ball_pos, t.effort, sim.unstable
        if len(self.legs) > 1:
            ball, effort, unstable = self._converged(q_des, qd_des, sim)
            unstable = unstable | sim.unstable
        dist, reward, unstable = self._score(ball, effort, unstable)
        b = q_des.shape[0]
        return ThrowResult(
            time=np.broadcast_to(np.arange(self.dmp.steps) * self.dmp.dt, (b, self.dmp.steps)),
            q=t.q, qd=t.qd, u=t.u, q_des=q_des, qd_des=qd_des, ball_pos=t.ball_pos,
            ball_vel=t.ball_vel, reward=reward, distance=dist, unstable=unstable,
            state_qpos=sim.qpos, state_qvel=sim.qvel, ball_final=ball[:, -1].copy(),
            effort=effort, physics=self.config.physics)

    def _score(self, ball: np.ndarray, effort: np.ndarray, unstable: np.ndarray
               ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        dist = self._distance(ball)
        with np.errstate(over="ignore", invalid="ignore"):
            reward = -REWARD_DISTANCE_WEIGHT * dist**2 - REWARD_EFFORT_WEIGHT * effort
        return dist, reward, unstable | ~np.isfinite(reward)

    def rewards(self, thetas: np.ndarray) -> np.ndarray:
        """R(theta) for (B, n_weights) weights -> (B,). Unstable simulations get -inf.

        The same numbers as ``rollout(thetas).returns`` (bit for bit), without the
        whole-motion run that only the trajectory arrays need (``accurate``: only the legs).
        With ``accurate`` physics on the CPU backend a batch of at least 2 x :data:`thrower.physics.PART_ROWS`
        throws is split into one part per thread (``threads``; 0: every CPU this process may
        use), each part's runs made by its own single-threaded batch in its own thread, so
        that one part's Python and numpy work overlaps the others' physics (4 to 6 % faster
        on 2 cores, measured); every throw's numbers are the same bits whatever the split
        (each throw is its own simulation)."""
        thetas = self._check(thetas)
        q_des, qd_des = self.dmp.rollout(thetas)
        parts = self._parts(thetas.shape[0])
        if len(parts) == 1:
            ball, effort, unstable = self._scored(q_des, qd_des, self.backend)
        else:
            ball, effort, unstable = self._in_parts(q_des, qd_des, parts)
        _, reward, unstable = self._score(ball, effort, unstable)
        return np.where(unstable, -np.inf, reward)

    def _scored(self, q_des: np.ndarray, qd_des: np.ndarray, backend
                ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """The ball's trajectory, the effort and the unstable flags of the physics' runs."""
        if len(self.legs) > 1:
            return self._converged(q_des, qd_des, backend=backend)
        sim = self._simulate(backend, q_des, qd_des, None)
        t = self._terms(sim.qpos, sim.qvel, q_des, qd_des)
        return t.ball_pos, t.effort, sim.unstable

    def _parts(self, b: int) -> list[slice]:
        """The rows of a batch of ``b`` throws, split for :meth:`rewards`'s threads."""
        if self.config.backend != "cpu" or len(self.legs) == 1:
            # one run (fast, reference): too little Python between runs to overlap (measured:
            # no gain at 250 throws)
            return [slice(0, b)]
        return ph.split_rows(b, self.config.threads or len(os.sched_getaffinity(0)))

    def _in_parts(self, q_des: np.ndarray, qd_des: np.ndarray, parts: list[slice]
                  ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """:meth:`_scored` of every part in its own thread (:func:`thrower.physics.in_parts`)."""
        return ph.in_parts(self._scored, parts, q_des, qd_des, self._part_backends)

    def _distance(self, ball_pos: np.ndarray) -> np.ndarray:
        return ph.distance(ball_pos, self.target, self.config.measure, self.config.release_step)

    def _check(self, thetas) -> np.ndarray:
        n = self.dmp.n_weights
        try:
            t = np.asarray(thetas, dtype=float)
        except (TypeError, ValueError):
            raise InputError(f"theta must be numbers, shape ({n},) or (B, {n})") from None
        if t.ndim == 1:
            t = t[None]
        if t.ndim != 2 or t.shape[1] != n or t.shape[0] < 1:
            raise InputError(f"theta must have shape ({n},) or (B, {n}) with B >= 1, got shape "
                             f"{tuple(np.shape(thetas))}")
        if not np.all(np.isfinite(t)):
            raise InputError("theta has non-finite values (NaN or inf)")
        self.check_batch(t.shape[0])
        return t
