"""The thrower's dm_env tasks (dm_control suite style): Physics with named accessors, Tasks,
and the domain's task registry ``SUITE``. ``robolearn.suite`` collects the domains.

Both environments run on models compiled from ``models/thrower/scene.xml`` by
:func:`thrower.model.build_model`: the episodic environment shares its :class:`ThrowTask`'s
compiled model, and the torque environment swaps the PD actuators for torque motors.

Both end in a true terminal state (discount 0): the throw is over. An action is checked
(shape, real numbers, finite: :class:`robokit.errors.InputError` otherwise) and clipped to the
action spec. A simulation that diverges (MuJoCo's warnings, non-finite or runaway states) ends
the episode as terminal with the reward ``DIVERGED_PENALTY`` and the last finite observation;
MuJoCo's warning text stays off the terminal.
"""

from __future__ import annotations

import contextlib
import inspect
import math

from robokit import gl

gl.quiet_import_dm_control()  # dm_control's automatic GL choice warns without a display

import numpy as np  # noqa: E402
from dm_control import mujoco as dm_mujoco  # noqa: E402
from dm_control.rl import control  # noqa: E402
from dm_control.suite import base  # noqa: E402
from dm_control.utils import containers  # noqa: E402
from dm_env import specs  # noqa: E402

from robokit.env import check_action, observation  # noqa: E402
from robokit.errors import InputError  # noqa: E402

SUITE = containers.TaggedTasks()

TORQUE_LIMIT = 150.0
"""|u| limit of the torque environment's motors [N m] (its action bounds). The best PD throws
of the episodic task peak at about 122 N m (shoulder) and 59 N m (elbow); at 500 N m a
bang-bang torque spun the elbow past 1e3 rad/s and 9 of 40 such episodes diverged, at 150 N m
none of 40 bang-bang and 40 uniformly random episodes did (tests/test_thrower_env.py)."""
WEIGHT_LIMIT = 3000.0
"""|theta_i| bound of the episodic environment's action spec."""
DIVERGED_PENALTY = -1e12
"""The reward of the step at which the simulation diverged (it ends the episode), the score
the episodic task gives an unstable throw."""
RUNAWAY_SPEED = 1e4
"""A generalized velocity above this [rad/s, m/s] counts as a diverged simulation."""


@contextlib.contextmanager
def _quiet_mujoco():
    """MuJoCo's warnings off the terminal for the block (dm_control routes them to absl's log);
    the divergence is read from the warning counters."""
    import mujoco

    from robokit.mujoco_warnings import quiet_mujoco

    previous = mujoco.get_mju_user_warning()
    quiet_mujoco()
    try:
        yield
    finally:
        mujoco.set_mju_user_warning(previous)


class ThrowerPhysics(dm_mujoco.Physics):
    """Thrower physics with named accessors (arm-plane coordinates x, z from the shoulder).

    ``step`` never raises on a diverged simulation: it sets ``diverged`` (cleared by
    ``reset_diverged``) and the tasks end the episode. Rendering chooses the headless GL
    backend when it starts (:func:`robokit.gl.activate`)."""

    diverged = False

    def step(self, nstep: int = 1) -> None:
        with _quiet_mujoco():
            try:
                super().step(nstep)
            except control.PhysicsError:
                self.diverged = True
        d = self.data
        if not (np.all(np.isfinite(d.qpos)) and np.all(np.isfinite(d.qvel))
                and np.all(np.abs(d.qvel) < RUNAWAY_SPEED)):
            self.diverged = True

    def _make_rendering_contexts(self):
        gl.activate()
        super()._make_rendering_contexts()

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
    physics.diverged = False


def _time_limit(environment_kwargs: dict | None) -> float | None:
    """The user's ``time_limit`` [s] (checked), or None."""
    if "time_limit" not in (environment_kwargs or {}):
        return None
    t = environment_kwargs["time_limit"]
    if isinstance(t, bool) or not isinstance(t, (int, float)) or not t > 0 or math.isnan(t):
        raise InputError(f"time_limit must be > 0 s (or inf), got {t!r}")
    return float(t)


def _environment(physics, task, defaults: dict, environment_kwargs: dict | None):
    """control.Environment with ``defaults`` overridden by the user's ``environment_kwargs``.
    The tasks end their episodes themselves (discount 0): the Environment's own time limit,
    which would end them with discount 1, is off (``time_limit`` sets the task's duration)."""
    kwargs = dict(defaults)
    user = dict(environment_kwargs or {})
    valid = [p for p in inspect.signature(control.Environment.__init__).parameters
             if p not in ("self", "physics", "task")]
    unknown = sorted(set(user) - set(valid))
    if unknown:
        raise InputError(f"unknown environment_kwargs {', '.join(map(repr, unknown))}; valid: "
                         f"{', '.join(valid)}")
    user.pop("time_limit", None)
    kwargs.update(user)
    return control.Environment(physics, task, time_limit=float("inf"), **kwargs)


class _ThrowerTask(base.Task):
    """What both thrower tasks share: a terminal end (discount 0) and the divergence rule."""

    def __init__(self, random=None):
        super().__init__(random=random)
        self._last_obs = None
        self._done = False

    def _observe(self, physics) -> dict:
        raise NotImplementedError

    def get_observation(self, physics):
        obs = self._observe(physics)
        if all(np.all(np.isfinite(v)) for v in obs.values()) and not physics.diverged:
            self._last_obs = obs
            return obs
        physics.diverged = True
        if self._last_obs is not None:  # diverged: the last finite observation
            return observation(**self._last_obs)
        return observation(**{k: np.nan_to_num(v, nan=0.0, posinf=0.0, neginf=0.0)
                              for k, v in obs.items()})

    def get_termination(self, physics):
        return 0.0 if (self._done or physics.diverged) else None


class ThrowerTorque(_ThrowerTask):
    """Step-level throwing: torques at 100 Hz for 99 steps (0.99 s), release at t = 0.5 s.

    Reward per step: -1e-4 |u|^2 (u the applied torques, the action clipped to +-TORQUE_LIMIT);
    at the episode's last step also -1e4 |b_T - target|^2, so the episode's return is the
    course's R for the torques applied. The last step is terminal (discount 0). A diverged
    simulation ends the episode there with the reward DIVERGED_PENALTY.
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
        self._last_obs = None
        self._done = False

    def before_step(self, action, physics):
        self._last_action = check_action(action, (2,), -TORQUE_LIMIT, TORQUE_LIMIT,
                                         name="joint torques [N m]")
        physics.set_control(self._last_action)
        hold = physics.model.name2id("hold", "equality")
        physics.data.eq_active[hold] = physics.time() < self.release_time - 1e-9

    def _observe(self, physics):
        return observation(joint_angles=physics.joint_angles(),
                           joint_velocities=physics.joint_velocities(),
                           ball_position=physics.ball_position(),
                           ball_velocity=physics.ball_velocity(),
                           time=np.array([physics.time()]),
                           holding=np.array([float(physics.holding())]))

    def get_reward(self, physics):
        if physics.diverged:
            return DIVERGED_PENALTY
        r = -1e-4 * float(np.sum(self._last_action**2))
        # the episode's last step (the step that reaches the duration)
        if physics.time() >= self.duration - 0.5 * self.control_timestep:
            self._done = True
            r -= 1e4 * float(np.sum((physics.ball_position() - physics.target_position()) ** 2))
        if not np.isfinite(r):
            physics.diverged = True
            return DIVERGED_PENALTY
        return r


@SUITE.add()
def torque(random=None, environment_kwargs=None):
    """``environment_kwargs={"time_limit": T}`` sets the task's duration T [s] (the reward is
    paid at its end, which is terminal)."""
    physics = thrower_physics(motors=True)
    t_limit = _time_limit(environment_kwargs)
    task = ThrowerTorque(random=random, duration=t_limit if t_limit is not None
                         and t_limit < np.inf else None)
    if t_limit == np.inf:
        task.duration = np.inf
    return _environment(physics, task, {"control_timestep": task.control_timestep},
                        environment_kwargs)


class ThrowerEpisodic(_ThrowerTask):
    """One step: the action is the DMP weights, the reward R(theta) of the :class:`ThrowTask`;
    that step is terminal (discount 0).

    The throw itself runs in the task's batched rollout; the physics (on the task's compiled
    model) is then set to the throw's final state, so ``physics.render()`` shows where the ball
    ended, and ``last_throw`` keeps the :class:`thrower.task.ThrowResult` (its ``state_qpos``
    are the throw's frames). The environment steps the physics one timestep after that
    (dm_control's step). The observation's ``ball_position`` is the landing point b_T that the
    reward scores (``ThrowResult.ball_final``: with ``physics='accurate'`` extrapolated, so
    that -1e4 |ball_position - target|^2 - 1e-4 effort is the reward). An unstable throw
    scores DIVERGED_PENALTY.
    """

    WEIGHT_LIMIT = WEIGHT_LIMIT

    def __init__(self, random=None, task=None):
        from thrower.task import ThrowTask

        super().__init__(random=random)
        self._task = task if task is not None else ThrowTask(threads=1)
        self._reward = 0.0
        self._ball = None
        self.last_throw = None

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
        self._last_obs = None
        self._done = False
        self.last_throw = None

    def before_step(self, action, physics):
        n = self._task.dmp.n_weights
        theta = check_action(action, (n,), -self.WEIGHT_LIMIT, self.WEIGHT_LIMIT,
                             name="DMP weights").reshape(1, -1)
        r = self._task.rollout(theta)
        self.last_throw = r
        reward = float(r.returns[0])
        self._reward = reward if np.isfinite(reward) else DIVERGED_PENALTY
        # b_T, the landing point the reward scores (ThrowResult.ball_final; with the accurate
        # physics extrapolated, about 2.5 cm from the 4-substep run's last sample shown)
        ball = r.ball_final[0]
        self._ball = np.where(np.isfinite(ball), ball, 0.0)  # (0, 0) where a blow-up left none
        self._done = True
        with contextlib.suppress(Exception):  # an unstable throw's state may not be finite
            if np.all(np.isfinite(r.state_qpos[0, -1])) and np.all(np.isfinite(r.state_qvel[0, -1])):
                physics.data.qpos[:] = r.state_qpos[0, -1]
                physics.data.qvel[:] = r.state_qvel[0, -1]
        physics.data.eq_active[physics.model.name2id("hold", "equality")] = 0
        physics.data.ctrl[:] = 0.0

    def _observe(self, physics):
        ball = physics.ball_position() if self._ball is None else self._ball
        return observation(ball_position=ball, target=self._task.target)

    def get_observation(self, physics):
        return self._observe(physics)  # b_T, finite by construction

    def get_reward(self, physics):
        return self._reward

    def get_termination(self, physics):
        return 0.0 if self._done else None


@SUITE.add()
def episodic(random=None, environment_kwargs=None, task=None):
    """``task``: the :class:`ThrowTask` whose throws (physics setting, gains...) to use. One
    throw is one episode (terminal): ``environment_kwargs`` may not set a time_limit."""
    if _time_limit(environment_kwargs) is not None:
        raise InputError("time_limit does not apply to thrower/episodic: each episode is one "
                         "throw, and it ends with it")
    ep = ThrowerEpisodic(random=random, task=task)
    physics = thrower_physics(task=ep.throw_task)
    dt = physics.model.opt.timestep
    return _environment(physics, ep, {"control_timestep": dt}, environment_kwargs)
