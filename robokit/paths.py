"""Find the MJCF models, in the source tree or in an installed wheel.

The wheel ships ``models/`` as ``robokit/models``; a source checkout (or editable install)
has it at the repository root. Nothing depends on the working directory.
"""

from __future__ import annotations

from pathlib import Path

from robokit.errors import InputError

_HERE = Path(__file__).resolve().parent
_CANDIDATES = (_HERE / "models", _HERE.parent / "models")


def models_dir() -> Path:
    """The folder holding one sub-folder per robot."""
    for cand in _CANDIDATES:
        if (cand / "spinbot").is_dir():
            return cand
    raise InputError(f"MJCF models not found (looked in {', '.join(map(str, _CANDIDATES))})")


def model_path(robot: str, filename: str = "scene.xml") -> Path:
    """Path of ``models/<robot>/<filename>``; raises InputError naming the valid robots."""
    root = models_dir()
    path = root / robot / filename
    if not path.is_file():
        robots = sorted(p.name for p in root.iterdir() if p.is_dir())
        raise InputError(f"no model file {robot}/{filename}; robots: {', '.join(robots)}")
    return path
