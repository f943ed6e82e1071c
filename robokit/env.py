"""Small helpers the domains' dm_env tasks share."""

from __future__ import annotations

import collections

import numpy as np


def observation(**items) -> collections.OrderedDict:
    """An ordered observation dict of float64 copies (dm_control suite convention)."""
    return collections.OrderedDict((k, np.asarray(v, dtype=np.float64).copy())
                                   for k, v in items.items())
