"""Small helpers the domains' dm_env tasks share."""

from __future__ import annotations

import collections

import numpy as np


def observation(**items) -> collections.OrderedDict:
    """An ordered observation dict of float64 copies (dm_control suite convention)."""
    return collections.OrderedDict((k, np.asarray(v, dtype=np.float64).copy())
                                   for k, v in items.items())


def check_action(action, shape: tuple[int, ...], low=None, high=None, name: str = "action"
                 ) -> np.ndarray:
    """``action`` as a float64 array of ``shape``, clipped to [low, high] when given.

    Raises :class:`robokit.errors.InputError` (a ValueError) in one line for a wrong shape, a
    non-numeric or complex type, or NaN / infinite entries, instead of a deep broadcasting or
    simulation error."""
    from robokit.errors import InputError

    try:
        a = np.asarray(action)
    except Exception as exc:  # noqa: BLE001 - ragged lists and other odd objects
        raise InputError(f"{name} must be an array of shape {shape}, got {type(action).__name__}"
                         ) from exc
    if a.dtype == bool or not (np.issubdtype(a.dtype, np.integer)
                               or np.issubdtype(a.dtype, np.floating)):
        raise InputError(f"{name} must hold real numbers, got dtype {a.dtype} "
                         f"({type(action).__name__})")
    if a.shape != tuple(shape):
        raise InputError(f"{name} must have shape {tuple(shape)}, got {a.shape}")
    a = a.astype(np.float64)
    if not np.all(np.isfinite(a)):
        raise InputError(f"{name} holds NaN or infinite values: {a.tolist()}")
    if low is not None or high is not None:
        a = np.clip(a, low, high)
    return a
