"""robokit: the foundation the three tools share.

Model files, the project's errors, atomic output, command lines generated from config
dataclasses, headless GL selection, video writing and figure saving. It imports no domain
package (``spinbot``, ``gridworld``, ``thrower``), and importing it changes nothing: no
environment variable, no matplotlib backend, no output. Entry points configure (see
:func:`robokit.cli.run` and :func:`robokit.gl.setup`). The one exception is the project's own
command processes (``spinbot ...``, ``python -m thrower ...``): there SIGINT / SIGTERM are held
from this first line until the command runs (:mod:`robokit._entry`).
"""

from robokit import _entry  # noqa: F401  (signals held while a command starts; see there)
from robokit.errors import InputError, RobokitError
from robokit.paths import model_path

#: the project's one version: pyproject.toml reads it (hatch's dynamic version), every package
#: re-exports it, run.json records it
__version__ = "0.2.0"

__all__ = ["InputError", "RobokitError", "__version__", "model_path"]
