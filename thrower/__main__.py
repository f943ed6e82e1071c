"""``python -m thrower``: the same as the ``thrower`` command."""

import sys

from robolearn.launch import launch

sys.exit(launch("thrower.cli", "thrower"))
