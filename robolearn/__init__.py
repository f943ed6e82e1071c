"""robolearn: the layer on top of the three domains.

``robolearn.suite`` collects the domains' dm_env tasks (``load(domain, task)``,
``ALL_TASKS``); ``robolearn.gym`` is their Gymnasium view; ``robolearn.report`` writes the
one-page homework report (``robolearn report RESULTS_DIR``).

Importing the package has one effect: when Gymnasium is installed, it registers the
``robolearn/`` environment ids (by entry-point strings: nothing of MuJoCo is imported):
``robolearn/ThrowerTorque-v0``, ``robolearn/ThrowerEpisodic-v0``,
``robolearn/SpinbotTracking-v0``.
"""

import importlib.util as _util

from robokit import __version__

#: Gymnasium ids (namespace ``robolearn``) -> (entry point, max_episode_steps). The thrower's
#: episodes end in a true terminal state after 99 steps (torque) or one throw (episodic): no
#: TimeLimit, which would mark that step truncated too. The Spinbot stops at its 2 s limit.
GYM_ENVS = {
    "robolearn/ThrowerTorque-v0": ("robolearn.gym:ThrowerTorque", None),
    "robolearn/ThrowerEpisodic-v0": ("robolearn.gym:ThrowerEpisodic", None),
    "robolearn/SpinbotTracking-v0": ("robolearn.gym:SpinbotTracking", 1000),
}


def register_gym_envs() -> list[str]:
    """Register the Gymnasium ids (idempotent); returns them. Needs gymnasium."""
    from gymnasium.envs.registration import register, registry

    for env_id, (entry_point, steps) in GYM_ENVS.items():
        if env_id not in registry:
            register(id=env_id, entry_point=entry_point, max_episode_steps=steps)
    return list(GYM_ENVS)


if _util.find_spec("gymnasium") is not None:
    register_gym_envs()

__all__ = ["GYM_ENVS", "__version__", "register_gym_envs"]
