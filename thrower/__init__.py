"""Ball throwing on MuJoCo (homework 5.3): DMPs, batched rollouts, episodic policy search.

Importing the package is cheap and has no side effects; names load on first use.
"""

from robokit import __version__
from robokit.lazy import attach

__getattr__, __dir__, __all__ = attach(__name__, {
    "DMP": "thrower.dmp", "desired_trajectory": "thrower.dmp",
    "ThrowConfig": "thrower.model", "ThrowTask": "thrower.task",
    "SearchConfig": "thrower.search", "run_many": "thrower.search",
    "homework": "thrower.experiments", "SweepConfig": "thrower.experiments",
    "run_configs": "thrower.experiments", "ExploreConfig": "thrower.exploration",
    "TuneConfig": "thrower.tune",
})
__all__ = [*__all__, "__version__"]
