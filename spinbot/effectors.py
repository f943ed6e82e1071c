"""Mountable end effectors (``models/effectors/``), attached at site E with MjSpec."""

from __future__ import annotations

import mujoco

from robokit.errors import InputError
from robokit.paths import models_dir

PREFIX = "ee_"


def available() -> list[str]:
    return sorted(p.stem for p in (models_dir() / "effectors").glob("*.xml"))


def mount(spec: mujoco.MjSpec, name: str) -> mujoco.MjsBody:
    """Attach effector ``name`` at the Spinbot's site E; its bodies are prefixed 'ee_'."""
    names = available()
    if name not in names:
        raise InputError(f"unknown end effector {name!r}; choose one of {', '.join(names)}")
    child = mujoco.MjSpec.from_file(str(models_dir() / "effectors" / f"{name}.xml"))
    return spec.site("E").attach_body(child.body(name), PREFIX, "")
