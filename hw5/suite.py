"""dm_env environments in the style of the dm_control suite: ``load(domain, task)``.

Domains and tasks:

* ``spinbot`` / ``tracking`` — joint forces at 500 Hz track a smooth random reference.
* ``thrower`` / ``torque`` — joint torques at 100 Hz; the ball is released at t = 0.5 s;
  the course's reward, split over the episode (effort per step, distance at the end).
* ``thrower`` / ``episodic`` — one step whose action is the 10 DMP weights; reward R(theta).
"""

from __future__ import annotations

import collections

import numpy as np
from dm_control.rl import control

from hw5.errors import InputError

_DOMAINS = {}


def _register(domain: str, task: str):
    def deco(fn):
        _DOMAINS.setdefault(domain, {})[task] = fn
        return fn
    return deco


def load(domain: str, task: str, task_kwargs: dict | None = None,
         environment_kwargs: dict | None = None) -> control.Environment:
    """An environment by domain and task name; ``task_kwargs={'random': seed}`` seeds it."""
    import hw5.envs  # noqa: F401  (registers the tasks)

    if domain not in _DOMAINS:
        raise InputError(f"unknown domain {domain!r}; choose one of {', '.join(sorted(_DOMAINS))}")
    if task not in _DOMAINS[domain]:
        raise InputError(f"unknown task {task!r} for {domain}; choose one of "
                         f"{', '.join(sorted(_DOMAINS[domain]))}")
    return _DOMAINS[domain][task](**(task_kwargs or {}),
                                  environment_kwargs=environment_kwargs or {})


def all_tasks() -> list[tuple[str, str]]:
    import hw5.envs  # noqa: F401

    return [(d, t) for d in sorted(_DOMAINS) for t in sorted(_DOMAINS[d])]


def observation(**items) -> collections.OrderedDict:
    return collections.OrderedDict((k, np.asarray(v, dtype=np.float64).copy())
                                   for k, v in items.items())
