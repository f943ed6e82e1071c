"""Gymnasium environments: a thin adapter over the dm_env suite (``robolearn.suite.load``).

    import gymnasium as gym
    import robolearn  # registers the robolearn/ namespace (or use "robolearn:robolearn/...")

    env = gym.make("robolearn/ThrowerTorque-v0", render_mode="rgb_array")
    obs, info = env.reset(seed=0)
    obs, reward, terminated, truncated, info = env.step(env.action_space.sample())
    frame = env.render()  # (480, 640, 3) uint8, headless

The physics, the observations and the rewards are the suite's (``spinbot.env``,
``thrower.env``); this module only translates between the two APIs:

* actions: a Box in [-1, 1], a fraction of each actuator's limit (``env.unwrapped.action_scale``,
  in SI units: N, N m; the DMP weights for the episodic task). ``si_actions=True`` makes the
  action Box the SI one (Gymnasium's checker then recommends normalizing it).
* observations: one float64 Box, the suite's observation entries concatenated in order, in SI
  units (``env.unwrapped.observation_slices`` names them; ``unflatten(obs)`` splits them). Time
  and the hold flag have their physical bounds; quantities without one (the free ball, the
  unlimited hinges, velocities) are bounded by float32's range, +-3.4e38, instead of +-inf.
* episode ends: the thrower's tasks have a fixed horizon that is part of the task (the time is
  observed; the course's reward is paid at the end): ``terminated``. The Spinbot's tracking
  task stops at its 2 s time limit: ``truncated``.
* seeding: ``reset(seed=...)`` seeds ``np_random``; each reset draws the dm_env task's seed from
  it, so the same seed gives the same episode; ``info["task_seed"]`` is that seed
  (``suite.load(domain, task, task_kwargs={"random": task_seed})`` replays the episode).

Extension (outside the Gymnasium API, which it leaves intact): ``ThrowerEpisodic``'s ``step``
also takes a batch of weight vectors (N, 10) and returns observations (N, 4), rewards (N,) and
one ``terminated``: the whole population of an evolution strategy in one batched MuJoCo rollout,
the same numbers as N single steps. Call it on ``env.unwrapped`` (the checking wrapper that
``gymnasium.make`` adds expects single steps).
"""

from __future__ import annotations

from typing import Any, ClassVar

from robokit import gl

# this module is loaded by gymnasium.make: choose the headless GL backend (EGL / OSMesa) when
# there is no display and the user set no MUJOCO_GL, before dm_control imports mujoco, so that
# render() works in a plain script (a user's MUJOCO_GL is always honoured)
gl.setup()

import gymnasium  # noqa: E402
import numpy as np  # noqa: E402
from gymnasium import spaces  # noqa: E402

from robokit.errors import InputError  # noqa: E402
from robolearn import suite  # noqa: E402

#: the bound used for quantities that have no physical one (float32's largest value)
UNBOUNDED = float(np.finfo(np.float32).max)


class SuiteEnv(gymnasium.Env):
    """A Gymnasium view of one dm_env suite task (subclasses name the task)."""

    DOMAIN: ClassVar[str]
    TASK: ClassVar[str]
    CAMERA: ClassVar[str] = "side"
    #: the task's horizon is part of the task: its last step is ``terminated``, not truncated
    TERMINAL_AT_END: ClassVar[bool] = True
    #: physical bounds of observation entries (low, high); the others are +-UNBOUNDED
    BOUNDS: ClassVar[dict[str, tuple[float, float]]] = {}

    metadata: ClassVar[dict[str, Any]] = {"render_modes": ["rgb_array"], "render_fps": 100}

    def __init__(self, render_mode: str | None = None, *, width: int = 640, height: int = 480,
                 camera: str | None = None, si_actions: bool = False):
        if render_mode not in (None, *self.metadata["render_modes"]):
            raise InputError(f"render_mode {render_mode!r} is not supported; choose one of "
                             f"{', '.join(self.metadata['render_modes'])} or None")
        if width < 1 or height < 1:
            raise InputError(f"render size must be positive pixels, got {width}x{height}")
        self.render_mode = render_mode
        self.width, self.height = int(width), int(height)
        self.camera = camera or self.CAMERA
        self._env = suite.load(self.DOMAIN, self.TASK)
        spec = self._env.action_spec()
        self.si_actions = bool(si_actions)
        #: SI value of action 1.0 per component (N, N m; DMP weights)
        self.action_scale = np.broadcast_to(np.asarray(spec.maximum, np.float64), spec.shape).copy()
        if self.si_actions:
            low = np.broadcast_to(np.asarray(spec.minimum, np.float64), spec.shape).copy()
            self.action_space = spaces.Box(low, self.action_scale.copy(), dtype=np.float64)
        else:
            self.action_space = spaces.Box(-1.0, 1.0, shape=spec.shape, dtype=np.float64)
        self.observation_slices: dict[str, slice] = {}
        low, high, i = [], [], 0
        for name, s in self._env.observation_spec().items():
            n = int(np.prod(s.shape))
            self.observation_slices[name] = slice(i, i + n)
            lo, hi = self.BOUNDS.get(name, (-UNBOUNDED, UNBOUNDED))
            low += [lo] * n
            high += [hi] * n
            i += n
        self.observation_space = spaces.Box(np.array(low), np.array(high), dtype=np.float64)
        self._needs_reset = True
        self._closed = False

    # ------------------------------------------------------------------ translation
    def _flat(self, observation) -> np.ndarray:
        return np.concatenate([np.asarray(v, dtype=np.float64).ravel()
                               for v in observation.values()])

    def unflatten(self, obs: np.ndarray) -> dict[str, np.ndarray]:
        """The suite's named observation entries of a flat observation (or a batch of them)."""
        obs = np.asarray(obs)
        return {k: obs[..., s].copy() for k, s in self.observation_slices.items()}

    def to_si(self, action) -> np.ndarray:
        """The SI action the suite receives for a Gymnasium action."""
        a = np.asarray(action, dtype=np.float64)
        return a.copy() if self.si_actions else a * self.action_scale

    # ------------------------------------------------------------------ Gymnasium API
    def reset(self, *, seed: int | None = None, options: dict | None = None):
        super().reset(seed=seed)
        # the dm_control task draws its episode (e.g. the Spinbot's reference) from its own
        # RandomState: reseed it from np_random, so reset(seed=s) fixes the episode
        task_seed = int(self.np_random.integers(2**32))
        self._env.task.random.seed(task_seed)
        ts = self._env.reset()
        self._needs_reset = False
        return self._flat(ts.observation), {"task_seed": task_seed}

    def step(self, action):
        if self._needs_reset:
            raise gymnasium.error.ResetNeeded("call reset() before step() (the episode ended or "
                                              "never started)")
        ts = self._env.step(self.to_si(action))
        obs = self._flat(ts.observation)
        reward = float(ts.reward)
        terminated = truncated = False
        if ts.last():
            self._needs_reset = True
            if ts.discount == 0.0 or self.TERMINAL_AT_END:
                terminated = True
            else:
                truncated = True
        return obs, reward, terminated, truncated, {}

    def render(self):
        if self.render_mode is None:
            gymnasium.logger.warn("render() without a render_mode; make the environment with "
                                  "render_mode='rgb_array'")
            return None
        return self._env.physics.render(height=self.height, width=self.width,
                                        camera_id=self.camera)

    def close(self):
        if not self._closed:
            self._closed = True
            self._env.close()

    # ------------------------------------------------------------------ access
    @property
    def dm_env(self):
        """The underlying dm_env environment (``robolearn.suite.load``)."""
        return self._env


class ThrowerTorque(SuiteEnv):
    """``thrower/torque``: joint torques at 100 Hz for 99 steps, release at t = 0.5 s; the return
    is the course's R. Actions: torques / 500 N m. Observations (10,): joint angles [rad] (2),
    joint velocities [rad/s] (2), ball position and velocity in the arm plane [m, m/s] (2 + 2),
    time [s] (1), holding (1)."""

    DOMAIN, TASK = "thrower", "torque"
    BOUNDS: ClassVar[dict[str, tuple[float, float]]] = {"time": (0.0, 1.0),
                                                         "holding": (0.0, 1.0)}
    metadata: ClassVar[dict[str, Any]] = {"render_modes": ["rgb_array"], "render_fps": 100}


class SpinbotTracking(SuiteEnv):
    """``spinbot/tracking``: joint forces at 500 Hz track a smooth random reference for 2 s.
    Actions: forces / (100 N, 50 N m, 200 N). Observations (12,): position [m, rad, m],
    velocity, reference, reference velocity (3 each). Reward in [0, 1] per step."""

    DOMAIN, TASK = "spinbot", "tracking"
    TERMINAL_AT_END = False
    metadata: ClassVar[dict[str, Any]] = {"render_modes": ["rgb_array"], "render_fps": 500}


class ThrowerEpisodic(SuiteEnv):
    """``thrower/episodic``: one step whose action is the 10 DMP weights (action 1.0 = 3000);
    reward R(theta). Observations (4,): the ball's final position b_T and the target [m].

    Extension: ``step`` on a batch (N, 10) evaluates N throws in one batched rollout (see the
    module docstring); ``threads`` is that rollout's thread count (the result does not depend
    on it)."""

    DOMAIN, TASK = "thrower", "episodic"
    metadata: ClassVar[dict[str, Any]] = {"render_modes": ["rgb_array"], "render_fps": 100}

    def __init__(self, render_mode: str | None = None, *, threads: int = 1, **kwargs):
        super().__init__(render_mode, **kwargs)
        if threads < 1:
            raise InputError(f"threads must be >= 1, got {threads}")
        self.threads = int(threads)
        self._task = None

    def step(self, action):
        a = np.asarray(action, dtype=np.float64)
        if a.ndim == 2:
            return self.step_batch(a)
        return super().step(a)

    def step_batch(self, actions) -> tuple[np.ndarray, np.ndarray, bool, bool, dict]:
        """N one-step episodes from the initial state: observations (N, 4), rewards (N,),
        terminated True, truncated False, info {}. Needs no reset; leaves this environment's
        own episode (and what render() shows) as it was."""
        a = np.asarray(actions, dtype=np.float64)
        n = self.action_space.shape[0]
        if a.ndim != 2 or a.shape[1] != n or a.shape[0] < 1:
            raise InputError(f"a batch of DMP weights must have shape (N, {n}), got {a.shape}")
        if self._task is None:
            from thrower import ThrowTask

            self._task = ThrowTask(threads=self.threads)
        r = self._task.rollout(self.to_si(a))
        # the suite's rule (thrower.env.ThrowerEpisodic): R, and -1e12 for an unstable throw
        returns = np.asarray(r.returns, dtype=np.float64)
        reward = np.where(np.isfinite(returns), returns, -1e12)
        one = self.unflatten(self._flat(self._env.task.get_observation(self._env.physics)))
        obs = np.empty((a.shape[0], self.observation_space.shape[0]))
        # the suite's observation (thrower.env.ThrowerEpisodic): b_T, the landing point that the
        # reward scores
        obs[:, self.observation_slices["ball_position"]] = r.ball_final
        obs[:, self.observation_slices["target"]] = one["target"]
        return obs, reward, True, False, {}

