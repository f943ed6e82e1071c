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
* observations: one float32 Box (Gymnasium's MuJoCo environments and Stable-Baselines3 use
  float32), the suite's observation entries concatenated in order, in SI units
  (``env.unwrapped.observation_slices`` names them; ``unflatten(obs)`` splits them). Time
  and the hold flag have their physical bounds; quantities without one (the free ball, the
  unlimited hinges, velocities) are bounded by float32's range, +-3.4e38, instead of +-inf.
* actions are checked: a wrong shape, a non-numeric type or a NaN / infinite entry raises
  :class:`robokit.errors.InputError` (a ValueError) in one line; entries outside the Box are
  clipped to it. Observations and rewards are always finite (a diverged simulation ends the
  episode with the suite's penalty, ``thrower.env.DIVERGED_PENALTY``).
* rewards: the suite's, times ``reward_scale`` (default 1: the course's R). ``reward_scale``
  is the remedy for the thrower's returns of size 1e5 to 1e7 (docs/environments.md).
* episode ends: a throw ends in a true terminal state (dm_env discount 0): ``terminated``;
  the thrower's ids are registered without a TimeLimit. The Spinbot's tracking task stops at
  its 2 s time limit (discount 1): ``truncated``. The same as Shimmy's
  ``DmControlCompatibilityV0`` on the suite's tasks.
* seeding: ``reset(seed=...)`` seeds ``np_random``; each reset draws the dm_env task's seed
  from it, so the same seed gives the same episode; ``info["task_seed"]`` is that seed
  (``suite.load(domain, task, task_kwargs={"random": task_seed})`` replays the episode).
* rendering: ``rgb_array`` (one frame) or ``rgb_array_list`` (the frames since the last
  reset or render, Gymnasium's convention; on ``ThrowerEpisodic`` a step adds the throw's
  frames at ``metadata["render_fps"]``: this is how to record a throw). The headless GL
  backend is chosen when rendering starts (:func:`robokit.gl.activate`); importing this
  module changes nothing.

Extension (outside the Gymnasium API, which it leaves intact): ``ThrowerEpisodic``'s ``step``
also takes a batch of weight vectors (N, 10) and returns observations (N, 4), rewards (N,) and
one ``terminated``: the whole population of an evolution strategy in one batched MuJoCo rollout,
the same numbers as N single steps. Call it on ``env.unwrapped`` (the checking wrapper that
``gymnasium.make`` adds expects single steps).
"""

from __future__ import annotations

from typing import Any, ClassVar

import gymnasium
import numpy as np
from gymnasium import spaces

from robokit.env import check_action
from robokit.errors import InputError
from robolearn import suite

#: the bound used for quantities that have no physical one (float32's largest value)
UNBOUNDED = float(np.finfo(np.float32).max)


class SuiteEnv(gymnasium.Env):
    """A Gymnasium view of one dm_env suite task (subclasses name the task)."""

    DOMAIN: ClassVar[str]
    TASK: ClassVar[str]
    CAMERA: ClassVar[str] = "side"
    #: physical bounds of observation entries (low, high); the others are +-UNBOUNDED
    BOUNDS: ClassVar[dict[str, tuple[float, float]]] = {}

    metadata: ClassVar[dict[str, Any]] = {"render_modes": ["rgb_array", "rgb_array_list"],
                                          "render_fps": 100}

    def __init__(self, render_mode: str | None = None, *, width: int = 640, height: int = 480,
                 camera: str | None = None, si_actions: bool = False, reward_scale: float = 1.0):
        if render_mode not in (None, *self.metadata["render_modes"]):
            raise InputError(f"render_mode {render_mode!r} is not supported; choose one of "
                             f"{', '.join(self.metadata['render_modes'])} or None")
        for name, v in (("width", width), ("height", height)):
            if isinstance(v, bool) or not isinstance(v, (int, np.integer)) or v < 1:
                raise InputError(f"render {name} must be a positive number of pixels, got {v!r}")
        if (isinstance(reward_scale, bool) or not isinstance(reward_scale, (int, float))
                or not np.isfinite(reward_scale) or not reward_scale > 0):
            raise InputError(f"reward_scale must be a finite number > 0, got {reward_scale!r}")
        self.render_mode = render_mode
        self.width, self.height = int(width), int(height)
        self.camera = camera or self.CAMERA
        self.reward_scale = float(reward_scale)
        self._env = suite.load(self.DOMAIN, self.TASK)
        spec = self._env.action_spec()
        self.si_actions = bool(si_actions)
        #: SI value of action 1.0 per component (N, N m; DMP weights)
        self.action_scale = np.broadcast_to(np.asarray(spec.maximum, np.float64), spec.shape).copy()
        if self.si_actions:
            low = np.broadcast_to(np.asarray(spec.minimum, np.float64), spec.shape)
            self.action_space = spaces.Box(low.astype(np.float32), self.action_scale.astype(np.float32),
                                           dtype=np.float32)
        else:
            self.action_space = spaces.Box(-1.0, 1.0, shape=spec.shape, dtype=np.float32)
        self.observation_slices: dict[str, slice] = {}
        low, high, i = [], [], 0
        for name, s in self._env.observation_spec().items():
            n = int(np.prod(s.shape))
            self.observation_slices[name] = slice(i, i + n)
            lo, hi = self.BOUNDS.get(name, (-UNBOUNDED, UNBOUNDED))
            low += [lo] * n
            high += [hi] * n
            i += n
        self.observation_space = spaces.Box(np.array(low, np.float32), np.array(high, np.float32),
                                            dtype=np.float32)
        self._frames: list[np.ndarray] = []
        self._needs_reset = True
        self._closed = False

    # ------------------------------------------------------------------ translation
    def _flat(self, observation) -> np.ndarray:
        flat = np.concatenate([np.asarray(v, dtype=np.float64).ravel()
                               for v in observation.values()])
        # in the Box: a free ball far away stays finite in float32
        return np.clip(flat, self.observation_space.low, self.observation_space.high
                       ).astype(np.float32)

    def unflatten(self, obs: np.ndarray) -> dict[str, np.ndarray]:
        """The suite's named observation entries of a flat observation (or a batch of them)."""
        obs = np.asarray(obs)
        return {k: obs[..., s].copy() for k, s in self.observation_slices.items()}

    def to_si(self, action) -> np.ndarray:
        """The SI action the suite receives for a Gymnasium action (checked: shape, real
        numbers, finite; clipped to the action Box)."""
        a = check_action(action, self.action_space.shape, self.action_space.low,
                         self.action_space.high)
        return a if self.si_actions else a * self.action_scale

    # ------------------------------------------------------------------ Gymnasium API
    def reset(self, *, seed: int | None = None, options: dict | None = None):
        super().reset(seed=seed)
        # the dm_control task draws its episode (e.g. the Spinbot's reference) from its own
        # RandomState: reseed it from np_random, so reset(seed=s) fixes the episode
        task_seed = int(self.np_random.integers(2**32))
        self._env.task.random.seed(task_seed)
        ts = self._env.reset()
        self._needs_reset = False
        self._frames = []
        self._record()
        return self._flat(ts.observation), {"task_seed": task_seed}

    def step(self, action):
        if self._needs_reset:
            raise gymnasium.error.ResetNeeded("call reset() before step() (the episode ended or "
                                              "never started)")
        ts = self._env.step(self.to_si(action))
        obs = self._flat(ts.observation)
        reward = float(ts.reward) * self.reward_scale
        terminated = truncated = False
        if ts.last():
            self._needs_reset = True
            terminated = ts.discount == 0.0  # a true terminal state
            truncated = not terminated  # a time limit (dm_env discount 1)
        self._record()
        return obs, reward, terminated, truncated, {}

    # ------------------------------------------------------------------ rendering
    def _frame(self) -> np.ndarray:
        return self._env.physics.render(height=self.height, width=self.width,
                                        camera_id=self.camera)

    def _step_frames(self) -> list[np.ndarray]:
        """The frames a reset or step adds in ``rgb_array_list`` mode (the current view)."""
        return [self._frame()]

    def _record(self) -> None:
        if self.render_mode == "rgb_array_list":
            self._frames += self._step_frames()

    def render(self):
        if self.render_mode is None:
            gymnasium.logger.warn("render() without a render_mode; make the environment with "
                                  "render_mode='rgb_array'")
            return None
        if self.render_mode == "rgb_array_list":
            frames, self._frames = self._frames, []
            return frames
        return self._frame()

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
    is the course's R (times ``reward_scale``). Actions: torques / 150 N m. Observations (10,):
    joint angles [rad] (2), joint velocities [rad/s] (2), ball position and velocity in the arm
    plane [m, m/s] (2 + 2), time [s] (1), holding (1). The 99th step is terminal."""

    DOMAIN, TASK = "thrower", "torque"
    BOUNDS: ClassVar[dict[str, tuple[float, float]]] = {"time": (0.0, 1.0),
                                                         "holding": (0.0, 1.0)}


class SpinbotTracking(SuiteEnv):
    """``spinbot/tracking``: joint forces at 500 Hz track a smooth random reference for 2 s.
    Actions: forces / (100 N, 50 N m, 200 N). Observations (12,): position [m, rad, m],
    velocity, reference, reference velocity (3 each). Reward in [0, 1] per step."""

    DOMAIN, TASK = "spinbot", "tracking"
    metadata: ClassVar[dict[str, Any]] = {"render_modes": ["rgb_array", "rgb_array_list"],
                                          "render_fps": 500}


class ThrowerEpisodic(SuiteEnv):
    """``thrower/episodic``: one step whose action is the 10 DMP weights (action 1.0 = 3000);
    reward R(theta). Observations (4,): the ball's landing point b_T that the reward scores
    (``ThrowResult.ball_final``) and the target [m]. The step is terminal.

    Rendering: ``rgb_array`` shows the state after the throw; ``rgb_array_list`` returns, after
    a step, the throw's frames, every ``FRAME_STRIDE``-th 100 Hz sample: ``render_fps`` = 50,
    real time (how to record a throw: docs/environments.md).

    Extension: ``step`` on a batch (N, 10) evaluates N throws in one batched rollout (see the
    module docstring); ``threads`` is that rollout's thread count (the result does not depend
    on it)."""

    DOMAIN, TASK = "thrower", "episodic"
    FRAME_STRIDE: ClassVar[int] = 2
    metadata: ClassVar[dict[str, Any]] = {"render_modes": ["rgb_array", "rgb_array_list"],
                                          "render_fps": 50}

    def __init__(self, render_mode: str | None = None, *, threads: int = 1, **kwargs):
        super().__init__(render_mode, **kwargs)
        if isinstance(threads, bool) or not isinstance(threads, (int, np.integer)) or threads < 1:
            raise InputError(f"threads must be an integer >= 1, got {threads!r}")
        self.threads = int(threads)
        self._task = None

    def _step_frames(self) -> list[np.ndarray]:
        throw = self._env.task.last_throw
        if throw is None:  # after a reset: the arm at rest
            return [self._frame()]
        physics = self._env.physics
        saved = physics.get_state().copy()
        frames = []
        try:
            steps = throw.state_qpos.shape[1]  # sample 0 is the reset's frame; the last is kept
            index = sorted({*range(self.FRAME_STRIDE, steps, self.FRAME_STRIDE), steps - 1})
            for qpos in throw.state_qpos[0, index]:
                with physics.reset_context():
                    physics.data.qpos[:] = qpos
                frames.append(self._frame())
        finally:
            with physics.reset_context():
                physics.set_state(saved)
        return frames

    def step(self, action):
        a = np.asarray(action) if isinstance(action, (list, tuple, np.ndarray)) else action
        if isinstance(a, np.ndarray) and a.ndim == 2:
            return self.step_batch(a)
        return super().step(a)

    def step_batch(self, actions) -> tuple[np.ndarray, np.ndarray, bool, bool, dict]:
        """N one-step episodes from the initial state: observations (N, 4), rewards (N,),
        terminated True, truncated False, info {}. Needs no reset; leaves this environment's
        own episode (and what render() shows) as it was."""
        a = np.asarray(actions)
        n = self.action_space.shape[0]
        if a.ndim != 2 or a.shape[1] != n or a.shape[0] < 1:
            raise InputError(f"a batch of DMP weights must have shape (N, {n}), got {a.shape}")
        si = self.to_si_batch(a)
        if self._task is None:
            from thrower import ThrowTask

            self._task = ThrowTask(threads=self.threads)
        r = self._task.rollout(si)
        # the suite's rule (thrower.env.ThrowerEpisodic): R, and the penalty for an unstable throw
        from thrower.env import DIVERGED_PENALTY

        returns = np.asarray(r.returns, dtype=np.float64)
        reward = np.where(np.isfinite(returns), returns, DIVERGED_PENALTY) * self.reward_scale
        one = self.unflatten(self._flat(self._env.task.get_observation(self._env.physics)))
        obs = np.empty((a.shape[0], self.observation_space.shape[0]))
        # the suite's observation (thrower.env.ThrowerEpisodic): b_T, ThrowResult.ball_final,
        # the landing point that the reward scores
        obs[:, self.observation_slices["ball_position"]] = np.where(
            np.isfinite(r.ball_final), r.ball_final, 0.0)
        obs[:, self.observation_slices["target"]] = one["target"]
        return obs.astype(np.float32), reward, True, False, {}

    def to_si_batch(self, actions) -> np.ndarray:
        """:meth:`to_si` for a batch (N, 10) of actions."""
        a = np.asarray(actions)
        return np.stack([self.to_si(row) for row in a])
