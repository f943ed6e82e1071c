"""dm_env environments in the style of the dm_control suite: ``load(domain, task)``.

The suite sits on top of the domains: each domain module (``spinbot.env``, ``thrower.env``)
owns its Physics, Tasks and a ``SUITE`` registry (``dm_control.utils.containers.TaggedTasks``),
and this module collects the domains that have one.

Domains and tasks:

* ``spinbot`` / ``tracking`` — joint forces at 500 Hz track a smooth random reference.
* ``thrower`` / ``torque`` — joint torques at 100 Hz; the ball is released at t = 0.5 s;
  the course's reward, split over the episode (effort per step, distance at the end).
* ``thrower`` / ``episodic`` — one step whose action is the 10 DMP weights; reward R(theta).
"""

from __future__ import annotations

import inspect
import numbers
from typing import TYPE_CHECKING

import numpy as np

from robokit.errors import InputError
from spinbot import env as spinbot_env
from thrower import env as thrower_env

if TYPE_CHECKING:
    from dm_control.rl import control

_DOMAINS = {"spinbot": spinbot_env, "thrower": thrower_env}

#: every (domain, task) pair, sorted
ALL_TASKS: tuple[tuple[str, str], ...] = tuple(
    (d, t) for d in sorted(_DOMAINS) for t in sorted(_DOMAINS[d].SUITE))


def load(domain: str, task: str, task_kwargs: dict | None = None,
         environment_kwargs: dict | None = None) -> control.Environment:
    """An environment by domain and task name; ``task_kwargs={'random': seed}`` seeds it."""
    if domain not in _DOMAINS:
        raise InputError(f"unknown domain {domain!r}; choose one of {', '.join(sorted(_DOMAINS))}")
    tasks = _DOMAINS[domain].SUITE
    if task not in tasks:
        raise InputError(f"unknown task {task!r} for {domain}; choose one of "
                         f"{', '.join(sorted(tasks))}")
    factory = tasks[task]
    kwargs = _checked_kwargs(factory, domain, task, task_kwargs, environment_kwargs)
    return factory(**kwargs, environment_kwargs=dict(environment_kwargs or {}))


def _checked_kwargs(factory, domain: str, task: str, task_kwargs, environment_kwargs) -> dict:
    """``task_kwargs`` checked at the boundary: a dict of the task's keywords, ``random`` a
    seed (an integer >= 0), a ``numpy.random.RandomState`` or None."""
    for label, value in (("task_kwargs", task_kwargs), ("environment_kwargs", environment_kwargs)):
        if value is not None and not isinstance(value, dict):
            raise InputError(f"{label} must be a dict or None, got {type(value).__name__}")
    kwargs = dict(task_kwargs or {})
    valid = [p for p in inspect.signature(factory).parameters if p != "environment_kwargs"]
    unknown = sorted(set(kwargs) - set(valid))
    if unknown:
        raise InputError(f"unknown task_kwargs {', '.join(map(repr, unknown))} for {domain}/{task}; "
                         f"valid: {', '.join(valid)}")
    seed = kwargs.get("random")
    ok = (seed is None or isinstance(seed, np.random.RandomState)
          or (isinstance(seed, numbers.Integral) and not isinstance(seed, bool)
              and 0 <= int(seed) < 2**32))
    if not ok:
        raise InputError(f"task_kwargs['random'] must be a seed (an integer in [0, 2**32)), a "
                         f"numpy.random.RandomState or None, got {seed!r}")
    return kwargs


def all_tasks() -> list[tuple[str, str]]:
    """Every (domain, task) pair (the same as ``ALL_TASKS``)."""
    return list(ALL_TASKS)
