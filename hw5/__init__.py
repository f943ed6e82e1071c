"""Shared plumbing for the homework-5 packages: model files, errors, atomic output, CLI glue."""

from hw5 import gl as _gl

_gl.setup()  # choose a headless GL backend before anything imports mujoco

from hw5.errors import HW5Error, InputError  # noqa: E402
from hw5.paths import model_path  # noqa: E402

__all__ = ["HW5Error", "InputError", "model_path"]
