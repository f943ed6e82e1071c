"""Mountable end effectors, each a model folder of its own under ``models/`` (menagerie
layout: ``models/NAME/NAME.xml`` with README, CHANGELOG, LICENSE and a scene), attached at the
Spinbot's site E with MjSpec."""

from __future__ import annotations

import mujoco

from robokit.errors import InputError
from robokit.paths import models_dir

PREFIX = "ee_"
#: the end effectors that ship with the project, one model folder each
EFFECTORS = ("gripper", "racket")


def available() -> list[str]:
    """Names of the end effectors whose model folder is present."""
    root = models_dir()
    return [n for n in EFFECTORS if (root / n / f"{n}.xml").is_file()]


def mount(spec: mujoco.MjSpec, name: str) -> mujoco.MjsBody:
    """Attach effector ``name`` at the Spinbot's site E; its names are prefixed 'ee_'."""
    names = available()
    if name not in names:
        raise InputError(f"unknown end effector {name!r}; choose one of {', '.join(names)}")
    child = mujoco.MjSpec.from_file(str(models_dir() / name / f"{name}.xml"))
    return spec.site("E").attach_body(child.body(name), PREFIX, "")
