"""The thrower's dm_env tasks (dm_control suite style): Physics with named accessors, Tasks,
and the domain's task registry ``SUITE``. ``robolearn.suite`` collects the domains.

Both environments run on models compiled from ``models/thrower/scene.xml`` by
:func:`thrower.task.build_model`: the episodic environment shares its :class:`ThrowTask`'s
compiled model, and the torque environment swaps the PD actuators for torque motors.
"""

from __future__ import annotations

import inspect
import math

import numpy as np
from dm_control import mujoco as dm_mujoco
from dm_control.rl import control
from dm_control.suite import base
from dm_control.utils import containers
from dm_env import specs

from robokit.env import observation
from robokit.errors import InputError

SUITE = containers.TaggedTasks()

TORQUE_LIMIT = 500.0
"""|u| limit of the torque environment's motors [N m] (its action bounds)."""
WEIGHT_LIMIT = 3000.0
"""|theta_i| bound of the episodic environment's action spec."""


class ThrowerPhysics(dm_mujoco.Physics):
    """Thrower physics with named accessors (arm-plane coordinates x, z from the shoulder)."""

    def joint_angles(self) -> np.ndarray:
        return self.named.data.qpos[["shoulder", "elbow"]].copy()

    def joint_velocities(self) -> np.ndarray:
        return self.named.data.qvel[["shoulder", "elbow"]].copy()

    def ball_position(self) -> np.ndarray:
        return self.named.data.xpos["ball"][[0, 2]].copy()

    def ball_velocity(self) -> np.ndarray:
        adr = self.model.jnt_dofadr[self.model.name2id("ball", "joint")]
        return self.data.qvel[adr : adr + 3][[0, 2]].copy()

    def hand_position(self) -> np.ndarray:
        return self.named.data.site_xpos["hand"][[0, 2]].copy()

    def target_position(self) -> np.ndarray:
        return self.named.model.site_pos["target"][[0, 2]].copy()

    def holding(self) -> bool:
        return bool(self.data.eq_active[self.model.name2id("hold", "equality")])


def thrower_physics(motors: bool = True, task=None) -> ThrowerPhysics:
    """The torque environment's physics (``motors``: the actuators are torque motors limited to
    ``TORQUE_LIMIT``) or, with ``task``, a physics on that task's compiled model."""
    import mujoco
    from dm_control.mujoco import wrapper

    if task is not None:  # shares the task's compiled mujoco.MjModel (no second compile)
        return ThrowerPhysics.from_model(wrapper.MjModel(task.model))
    from robokit.paths import model_path

    spec = mujoco.MjSpec.from_file(str(model_path("thrower", "scene.xml")))
    if motors:
        for name in ("shoulder", "elbow"):
            act = spec.actuator(name)
            act.biasprm = [0.0] * 10
            act.ctrllimited = mujoco.mjtLimited.mjLIMITED_TRUE
            act.ctrlrange = [-TORQUE_LIMIT, TORQUE_LIMIT]
        spec.key("home").ctrl = [0.0, 0.0]  # motors: gravcomp holds the arm without torque
    return ThrowerPhysics.from_model(wrapper.MjModel(spec.compile()))


def _thrower_reset(physics):
    key = physics.model.name2id("home", "key")
    physics.data.qpos[:] = physics.model.key_qpos[key]
    physics.data.qvel[:] = 0.0
    physics.data.ctrl[:] = physics.model.key_ctrl[key]
    physics.data.eq_active[physics.model.name2id("hold", "equality")] = 1


def _environment(physics, task, defaults: dict, environment_kwargs: dict | None):
    """control.Environment with ``defaults`` overridden by the user's ``environment_kwargs``."""
    kwargs = dict(defaults)
    user = dict(environment_kwargs or {})
    valid = [p for p in inspect.signature(control.Environment.__init__).parameters
             if p not in ("self", "physics", "task")]
    unknown = sorted(set(user) - set(valid))
    if unknown:
        raise InputError(f"unknown environment_kwargs {', '.join(map(repr, unknown))}; valid: "
                         f"{', '.join(valid)}")
    if "time_limit" in user:
        t = user["time_limit"]
        if isinstance(t, bool) or not isinstance(t, (int, float)) or not t > 0 or math.isnan(t):
            raise InputError(f"time_limit must be > 0 s (or inf), got {t!r}")
    kwargs.update(user)
    return control.Environment(physics, task, **kwargs)


class ThrowerTorque(base.Task):
    """Step-level throwing: torques at 100 Hz for 99 steps (0.99 s), release at t = 0.5 s.

    Reward per step: -1e-4 |u|^2 (u the applied torques); at the episode's last step also
    -1e4 |b_T - target|^2, so the episode's return is the course's R for the torques applied.
    """

    def __init__(self, random=None, duration: float | None = None):
        from thrower.dmp import COURSE
        from thrower.task import RELEASE_TIME

        super().__init__(random=random)
        self.release_time = RELEASE_TIME
        self.control_timestep = COURSE.dt
        self.duration = (COURSE.steps - 1) * COURSE.dt if duration is None else float(duration)
        self._last_action = np.zeros(2)

    def initialize_episode(self, physics):
        _thrower_reset(physics)
        self._last_action = np.zeros(2)

    def before_step(self, action, physics):
        self._last_action = np.asarray(action, dtype=float).copy()
        physics.set_control(self._last_action)
        hold = physics.model.name2id("hold", "equality")
        physics.data.eq_active[hold] = physics.time() < self.release_time - 1e-9

    def get_observation(self, physics):
        return observation(joint_angles=physics.joint_angles(),
                           joint_velocities=physics.joint_velocities(),
                           ball_position=physics.ball_position(),
                           ball_velocity=physics.ball_velocity(),
                           time=np.array([physics.time()]),
                           holding=np.array([float(physics.holding())]))

    def get_reward(self, physics):
        r = -1e-4 * float(np.sum(self._last_action**2))
        # the episode's last step (the step that reaches the time limit)
        if physics.time() >= self.duration - 0.5 * self.control_timestep:
            r -= 1e4 * float(np.sum((physics.ball_position() - physics.target_position()) ** 2))
        return r


@SUITE.add()
def torque(random=None, environment_kwargs=None):
    physics = thrower_physics(motors=True)
    t_limit = (environment_kwargs or {}).get("time_limit")
    task = ThrowerTorque(random=random, duration=t_limit if isinstance(t_limit, (int, float))
                         and not isinstance(t_limit, bool) and 0 < t_limit < np.inf else None)
    return _environment(physics, task, {"time_limit": task.duration,
                                        "control_timestep": task.control_timestep},
                        environment_kwargs)


class ThrowerEpisodic(base.Task):
    """One step: the action is the DMP weights, the reward R(theta) of the :class:`ThrowTask`.

    The throw itself runs in the task's batched rollout; the physics (on the task's compiled
    model) is then set to the throw's final state, so ``physics.render()`` shows where the ball
    ended. The environment steps the physics one timestep after that (dm_control's step). The
    observation's ``ball_position`` is the landing point b_T that the reward scores
    (``ThrowResult.ball_final``: with ``physics='accurate'`` extrapolated, so that
    -1e4 |ball_position - target|^2 - 1e-4 effort is the reward).
    """

    WEIGHT_LIMIT = WEIGHT_LIMIT

    def __init__(self, random=None, task=None):
        from thrower.task import ThrowTask

        super().__init__(random=random)
        self._task = task if task is not None else ThrowTask(threads=1)
        self._reward = 0.0
        self._ball = None

    @property
    def throw_task(self):
        return self._task

    def action_spec(self, physics):
        n = self._task.dmp.n_weights
        return specs.BoundedArray((n,), np.float64, -self.WEIGHT_LIMIT, self.WEIGHT_LIMIT,
                                  name="dmp_weights")

    def initialize_episode(self, physics):
        _thrower_reset(physics)
        self._reward = 0.0
        self._ball = None

    def before_step(self, action, physics):
        theta = np.asarray(action, dtype=float).reshape(1, -1)
        r = self._task.rollout(theta)
        reward = float(r.returns[0])
        self._reward = reward if np.isfinite(reward) else -1e12
        # b_T, the landing point the reward scores (with the accurate physics: extrapolated,
        # about 2.5 cm from the 4-substep run's last sample that the physics shows)
        self._ball = r.ball_final[0].copy()
        physics.data.qpos[:] = r.state_qpos[0, -1]
        physics.data.qvel[:] = r.state_qvel[0, -1]
        physics.data.eq_active[physics.model.name2id("hold", "equality")] = 0
        physics.data.ctrl[:] = 0.0

    def get_observation(self, physics):
        ball = physics.ball_position() if self._ball is None else self._ball
        return observation(ball_position=ball, target=self._task.target)

    def get_reward(self, physics):
        return self._reward


@SUITE.add()
def episodic(random=None, environment_kwargs=None, task=None):
    """``task``: the :class:`ThrowTask` whose throws (physics setting, gains...) to use."""
    ep = ThrowerEpisodic(random=random, task=task)
    physics = thrower_physics(task=ep.throw_task)
    dt = physics.model.opt.timestep
    return _environment(physics, ep, {"time_limit": dt, "control_timestep": dt},
                        environment_kwargs)
