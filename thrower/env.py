"""The thrower's dm_env tasks (dm_control suite style): Physics with named accessors, Tasks,
and the domain's task registry ``SUITE``. ``robolearn.suite`` collects the domains."""

from __future__ import annotations

import numpy as np
from dm_control import mujoco as dm_mujoco
from dm_control.rl import control
from dm_control.suite import base
from dm_control.utils import containers
from dm_env import specs

from robokit.env import observation

SUITE = containers.TaggedTasks()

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

    def holding(self) -> bool:
        return bool(self.data.eq_active[0])


THROWER_TORQUE_LIMIT = 500.0  # N m


def thrower_physics(motors: bool = True) -> ThrowerPhysics:
    import mujoco

    from robokit.paths import model_path

    spec = mujoco.MjSpec.from_file(str(model_path("thrower", "scene.xml")))
    if motors:
        for name in ("tau1", "tau2"):
            act = spec.actuator(name)
            act.biasprm = [0.0] * 10
            act.ctrllimited = 1
            act.ctrlrange = [-THROWER_TORQUE_LIMIT, THROWER_TORQUE_LIMIT]
    timestep = spec.compile().opt.timestep
    physics = ThrowerPhysics.from_xml_string(spec.to_xml())
    physics.model.opt.timestep = timestep  # exact (the XML round trip rounds 0.01/3)
    return physics


def _thrower_reset(physics):
    key = physics.model.name2id("home", "key")
    physics.data.qpos[:] = physics.model.key_qpos[key]
    physics.data.qvel[:] = 0.0
    physics.data.eq_active[0] = 1


class ThrowerTorque(base.Task):
    """Step-level throwing: torques at 100 Hz for 99 steps (0.99 s), release at t = 0.5 s.

    Reward per step: -1e-4 |u|^2 (u the applied torques); at the last step also
    -1e4 |b_T - target|^2, so the episode's return is the course's R for the torques applied.
    """

    TARGET = np.array([2.0, 1.0])
    RELEASE_TIME = 0.5
    DURATION = 0.99

    def __init__(self, random=None):
        super().__init__(random=random)
        self._last_action = np.zeros(2)

    def initialize_episode(self, physics):
        _thrower_reset(physics)
        self._last_action = np.zeros(2)

    def before_step(self, action, physics):
        self._last_action = np.asarray(action, dtype=float).copy()
        physics.set_control(self._last_action)
        physics.data.eq_active[0] = physics.time() < self.RELEASE_TIME - 1e-9

    def get_observation(self, physics):
        return observation(joint_angles=physics.joint_angles(),
                           joint_velocities=physics.joint_velocities(),
                           ball_position=physics.ball_position(),
                           ball_velocity=physics.ball_velocity(),
                           time=np.array([physics.time()]),
                           holding=np.array([float(physics.holding())]))

    def get_reward(self, physics):
        r = -1e-4 * float(np.sum(self._last_action**2))
        if physics.time() >= self.DURATION - 1e-9:
            r -= 1e4 * float(np.sum((physics.ball_position() - self.TARGET) ** 2))
        return r


@SUITE.add()
def torque(random=None, environment_kwargs=None):
    physics = thrower_physics(motors=True)
    return control.Environment(physics, ThrowerTorque(random=random),
                               time_limit=ThrowerTorque.DURATION, control_timestep=0.01,
                               **(environment_kwargs or {}))


class ThrowerEpisodic(base.Task):
    """One step: the action is the 10 DMP weights, the reward R(theta) of ThrowTask.

    The throw itself runs in ThrowTask's batched rollout; the physics is then set to the
    throw's final state, so ``physics.render()`` shows where the ball ended.
    """

    WEIGHT_LIMIT = 3000.0

    def __init__(self, random=None):
        super().__init__(random=random)
        from thrower.task import ThrowTask

        self._task = ThrowTask(threads=1)
        self._reward = 0.0
        self._ball = None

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
        reward = float(r["reward"][0])
        self._reward = reward if np.isfinite(reward) and not r["unstable"][0] else -1e12
        self._ball = r["ball_pos"][0, -1].copy()  # b_T, the ball at the throw's last sample
        physics.data.qpos[:] = r["state_qpos"][0, -1]
        physics.data.qvel[:] = r["state_qvel"][0, -1]
        physics.data.eq_active[0] = 0
        physics.data.ctrl[:] = 0.0

    def get_observation(self, physics):
        ball = physics.ball_position() if self._ball is None else self._ball
        return observation(ball_position=ball, target=ThrowerTorque.TARGET)

    def get_reward(self, physics):
        return self._reward


@SUITE.add()
def episodic(random=None, environment_kwargs=None):
    physics = thrower_physics(motors=False)
    dt = physics.model.opt.timestep
    return control.Environment(physics, ThrowerEpisodic(random=random), time_limit=dt,
                               control_timestep=dt, **(environment_kwargs or {}))
