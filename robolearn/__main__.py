"""``python -m robolearn``: the same as the ``robolearn`` command."""

import sys

from robolearn.launch import launch

sys.exit(launch("robolearn.cli", "robolearn"))
