"""Lazy re-exports for package ``__init__`` modules (PEP 562).

A domain's ``__init__`` names its public API without importing it, so ``import spinbot``
is cheap and imports neither mujoco nor matplotlib; the first attribute access imports the
module that defines the name.
"""

from __future__ import annotations

import importlib
from collections.abc import Callable, Mapping


def attach(package: str, names: Mapping[str, str]) -> tuple[Callable, Callable, list[str]]:
    """``__getattr__``, ``__dir__`` and ``__all__`` for ``package``; ``names`` maps each public
    name to the module that defines it."""
    table = dict(names)

    def __getattr__(name: str):
        try:
            module = table[name]
        except KeyError:
            raise AttributeError(f"module {package!r} has no attribute {name!r}") from None
        return getattr(importlib.import_module(module), name)

    def __dir__() -> list[str]:
        return sorted(table)

    return __getattr__, __dir__, sorted(table)
