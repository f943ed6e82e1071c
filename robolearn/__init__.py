"""robolearn: the layer on top of the three domains.

``robolearn.suite`` collects the domains' dm_env tasks (``load(domain, task)``,
``ALL_TASKS``). Importing the package has no side effects.
"""

from robokit import __version__

__all__ = ["__version__"]
