"""``python -m gridworld``: the same as the ``gridworld`` command."""

import sys

from robolearn.launch import launch

sys.exit(launch("gridworld.cli", "gridworld"))
