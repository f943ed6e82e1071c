"""Offscreen rendering to MP4 (H.264 via imageio-ffmpeg) and GIF, written atomically."""

from __future__ import annotations

import contextlib
import os
import time
from collections.abc import Iterable, Iterator
from pathlib import Path

import numpy as np

from robokit.atomic import atomic_path
from robokit.errors import InputError
from robokit.gl import HINT

FORMATS = (".mp4", ".gif")


def check_size(width: int, height: int, model=None) -> None:
    if width < 16 or height < 16 or width % 16 or height % 16:
        raise InputError(f"video size must be multiples of 16 pixels, got {width} x {height}")
    if model is not None:
        ow, oh = int(model.vis.global_.offwidth), int(model.vis.global_.offheight)
        if width > ow or height > oh:
            raise InputError(f"video size {width} x {height} exceeds the model's offscreen buffer "
                             f"{ow} x {oh}")


def check_path(path: str | os.PathLike) -> Path:
    path = Path(path)
    if path.suffix.lower() not in FORMATS:
        raise InputError(f"{path}: video format must be one of {', '.join(FORMATS)}")
    return path


@contextlib.contextmanager
def renderer(model, width: int, height: int, tile: bool = False) -> Iterator:
    """A mujoco.Renderer that is closed explicitly; a clear error when no GL backend works.
    ``tile``: a part of a larger frame, exempt from the multiple-of-16 rule."""
    import mujoco

    if not tile:
        check_size(width, height, model)
    try:
        r = mujoco.Renderer(model, height=height, width=width)
    except Exception as exc:  # noqa: BLE001 - the GL stack raises many kinds
        backend = os.environ.get("MUJOCO_GL", "default")
        raise InputError(f"offscreen rendering failed (MUJOCO_GL={backend}): "
                         f"{str(exc).strip().splitlines()[0] if str(exc).strip() else exc!r}; "
                         f"{HINT}") from exc
    try:
        yield r
    finally:
        r.close()


def write(path: str | os.PathLike, frames: Iterable[np.ndarray], fps: float) -> dict:
    """Write frames (H, W, 3 uint8) to an MP4 or GIF atomically; returns count and timing."""
    import imageio.v2 as imageio

    path = check_path(path)
    n, t0 = 0, time.perf_counter()
    with atomic_path(path) as tmp:
        if path.suffix.lower() == ".mp4":
            w = imageio.get_writer(tmp, format="FFMPEG", fps=fps, codec="libx264", quality=8,
                                   macro_block_size=16, pixelformat="yuv420p",
                                   ffmpeg_log_level="error")
        else:
            w = imageio.get_writer(tmp, format="GIF", mode="I", duration=1000.0 / fps, loop=0)
        try:
            for f in frames:
                w.append_data(np.asarray(f, dtype=np.uint8))
                n += 1
        finally:
            w.close()
    return {"path": str(path), "frames": n, "seconds": time.perf_counter() - t0}


def overlay(img: np.ndarray, lines: list[str], color=(255, 255, 255)) -> np.ndarray:
    """Draw text lines in the top-left corner."""
    from PIL import Image, ImageDraw, ImageFont

    im = Image.fromarray(img)
    draw = ImageDraw.Draw(im)
    size = max(10, img.shape[0] // 30)  # 16 px at 480 lines
    try:
        font = ImageFont.load_default(size=size)
    except TypeError:  # Pillow < 10.1: a fixed bitmap font
        font = ImageFont.load_default()
    y = 8
    for line in lines:
        draw.text((10, y), line, fill=color, font=font)
        y += size + 4
    return np.asarray(im)
