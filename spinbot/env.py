"""The Spinbot's dm_env tasks (dm_control suite style): Physics with named accessors, Tasks,
and the domain's task registry ``SUITE``. ``robolearn.suite`` collects the domains.

An action is checked (shape, real numbers, finite: :class:`robokit.errors.InputError`
otherwise) and clipped to the force limits."""

from __future__ import annotations

from robokit import gl

gl.quiet_import_dm_control()  # dm_control's automatic GL choice warns without a display

import numpy as np  # noqa: E402
from dm_control import mujoco as dm_mujoco  # noqa: E402
from dm_control.rl import control  # noqa: E402
from dm_control.suite import base  # noqa: E402
from dm_control.utils import containers  # noqa: E402

from robokit.env import check_action, observation  # noqa: E402

SUITE = containers.TaggedTasks()


class SpinbotPhysics(dm_mujoco.Physics):
    """Spinbot physics with named accessors; rendering chooses the headless GL backend when
    it starts (:func:`robokit.gl.activate`)."""

    def _make_rendering_contexts(self):
        gl.activate()
        super()._make_rendering_contexts()

    def joint_positions(self) -> np.ndarray:
        return self.named.data.qpos[["q1", "q2", "q3"]].copy()

    def joint_velocities(self) -> np.ndarray:
        return self.named.data.qvel[["q1", "q2", "q3"]].copy()

    def effector_position(self) -> np.ndarray:
        return self.named.data.site_xpos["E"].copy()


#: actuator limits of the tracking task [N, N m, N]
SPINBOT_FORCE_LIMITS = (100.0, 50.0, 200.0)


def spinbot_physics() -> SpinbotPhysics:
    from spinbot.model import ACTUATORS, load_spec

    spec = load_spec()  # the actuators are joint-force motors; the agent is the controller
    for name, lim in zip(ACTUATORS, SPINBOT_FORCE_LIMITS, strict=True):
        act = spec.actuator(name)
        act.ctrllimited = 1
        act.ctrlrange = [-lim, lim]
    spec.compile()
    return SpinbotPhysics.from_xml_string(spec.to_xml())


class SpinbotTracking(base.Task):
    """Track a smooth random reference (the 'random' excitation of ``spinbot generate``).

    Observations: position, velocity [m, rad, m], reference and reference_velocity at the
    current time. Reward in [0, 1]: exp(-sum_j ((q_j - r_j) / s_j)^2) with
    s = (0.05 m, 0.1 rad, 0.05 m).
    """

    SCALE = np.array([0.05, 0.1, 0.05])

    def __init__(self, random=None):
        super().__init__(random=random)
        self._exc = None

    def initialize_episode(self, physics):
        from spinbot.generation import trajectory_limits
        from spinbot.trajectories import make_excitation

        rng = np.random.default_rng(self.random.randint(2**31))
        lim = trajectory_limits(physics.model.ptr, 0.15)
        self._exc = make_excitation("random", 1, 2.0, lim, rng, fmax=0.5)
        q, qd = self._exc.evaluate(np.array([0.0]))
        physics.named.data.qpos[["q1", "q2", "q3"]] = q[0, 0]
        physics.named.data.qvel[["q1", "q2", "q3"]] = qd[0, 0]

    def before_step(self, action, physics):
        lim = np.asarray(SPINBOT_FORCE_LIMITS)
        physics.set_control(check_action(action, (3,), -lim, lim, name="joint forces [N, N m, N]"))

    def _reference(self, physics):
        if self._exc is None:  # before the first episode (specs are read from an observation)
            return physics.joint_positions(), np.zeros(3)
        q, qd = self._exc.evaluate(np.array([physics.time()]))
        return q[0, 0], qd[0, 0]

    def get_observation(self, physics):
        r, rd = self._reference(physics)
        return observation(position=physics.joint_positions(), velocity=physics.joint_velocities(),
                           reference=r, reference_velocity=rd)

    def get_reward(self, physics):
        r, _ = self._reference(physics)
        err = (physics.joint_positions() - r) / self.SCALE
        return float(np.exp(-np.sum(err**2)))


@SUITE.add()
def tracking(random=None, time_limit: float = 2.0, environment_kwargs=None):
    physics = spinbot_physics()
    return control.Environment(physics, SpinbotTracking(random=random), time_limit=time_limit,
                               control_timestep=0.002, **(environment_kwargs or {}))


