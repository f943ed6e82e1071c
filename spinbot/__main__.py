"""``python -m spinbot``: the same as the ``spinbot`` command."""

import sys

from robolearn.launch import launch

sys.exit(launch("spinbot.cli", "spinbot"))
