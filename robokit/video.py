"""Offscreen rendering to MP4 (H.264 via imageio-ffmpeg) and GIF, written atomically."""

from __future__ import annotations

import contextlib
import math
import os
import shutil
import tempfile
import time
from collections.abc import Iterable, Iterator
from pathlib import Path

import numpy as np

from robokit.atomic import atomic_path, output_target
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


#: the longest frame a GIF holds (a 16-bit count of centiseconds)
GIF_MAX_FRAME_S = 655.35


def check_fps(fps: float, path: str | os.PathLike = "video") -> None:
    """Refuse a frame rate the format cannot hold (before anything is rendered)."""
    if not (isinstance(fps, (int, float)) and math.isfinite(fps) and fps > 0):
        raise InputError(f"{path}: frames per second must be a finite number > 0, got {fps!r}")
    if Path(path).suffix.lower() == ".gif" and 1.0 / fps > GIF_MAX_FRAME_S:
        raise InputError(f"{path}: one frame every {1.0 / fps:.4g} s; a GIF frame lasts at most "
                         f"{GIF_MAX_FRAME_S} s: use a smaller --stride")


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
    """Write frames (H, W, 3 uint8) to an MP4 or GIF atomically; returns count and timing.

    The contract of every other output holds: a failure (a full disk included) is one error,
    the target is left as it was and the temporary file removed; an MP4 that ffmpeg could not
    finish (it does not report it) is detected by its box structure and refused. A device or
    a pipe (``/dev/stdout``, ``>(cat)``) gets the finished video copied into it."""
    path = check_path(path)
    check_fps(fps, path)
    t0 = time.perf_counter()
    _, into = output_target(path)
    if into:
        with tempfile.TemporaryDirectory(prefix="robokit-video-") as folder:
            tmp = Path(folder) / f"video{path.suffix.lower()}"
            n = _encode(tmp, path, frames, fps)
            try:
                with open(tmp, "rb") as src, open(path, "wb") as dst:
                    shutil.copyfileobj(src, dst, 1 << 20)
            except OSError as exc:
                raise OSError(exc.errno, exc.strerror, str(path)) from None
    else:
        with atomic_path(path) as tmp:
            n = _encode(Path(tmp), path, frames, fps)
    return {"path": str(path), "frames": n, "seconds": time.perf_counter() - t0}


def _encode(tmp: Path, path: Path, frames: Iterable[np.ndarray], fps: float) -> int:
    """Encode ``frames`` into the regular file ``tmp`` (for ``path``); the frame count."""
    import imageio.v2 as imageio

    n = 0
    mp4 = path.suffix.lower() == ".mp4"
    if mp4:
        w = imageio.get_writer(tmp, format="FFMPEG", fps=fps, codec="libx264", quality=8,
                               macro_block_size=16, pixelformat="yuv420p",
                               ffmpeg_log_level="quiet")
    else:
        w = imageio.get_writer(tmp, format="GIF", mode="I", duration=1000.0 / fps, loop=0)
    try:
        for f in frames:
            w.append_data(np.asarray(f, dtype=np.uint8))
            n += 1
        _close(w)
    except OSError as exc:  # name the video, not imageio's temporary file or nothing
        with contextlib.suppress(Exception):
            _close(w)
        raise OSError(exc.errno, exc.strerror, str(path)) from None
    except BaseException:
        with contextlib.suppress(Exception):
            _close(w)
        raise
    if mp4:
        _check_mp4(tmp, path)
    return n


def _close(writer) -> None:
    """Close an imageio writer once: a failed close is not retried by its ``__del__`` (which
    would print a traceback at exit)."""
    try:
        writer.close()
    except BaseException:
        plugin = getattr(writer, "instance", None)  # imageio's v3 plugin (Pillow for GIF)
        with contextlib.suppress(Exception):
            plugin.images_to_write.clear()  # its __del__ would save them again
        with contextlib.suppress(Exception):
            plugin.request.finish()
        raise
    finally:
        with contextlib.suppress(AttributeError):
            writer.closed = True


def _check_mp4(tmp: Path, path: Path) -> None:
    """Refuse an MP4 whose top-level boxes do not fill the file or lack ``moov`` (the index
    ffmpeg writes last): what a full disk leaves, with ffmpeg exiting quietly."""
    size, pos, kinds = tmp.stat().st_size, 0, set()
    with open(tmp, "rb") as fh:
        while pos < size:
            fh.seek(pos)
            head = fh.read(16)
            if len(head) < 8:
                break
            box, kind = int.from_bytes(head[:4], "big"), head[4:8]
            if box == 1 and len(head) == 16:
                box = int.from_bytes(head[8:16], "big")
            elif box == 0:
                box = size - pos
            if box < 8:
                break
            kinds.add(kind)
            pos += box
    if pos != size or not {b"ftyp", b"moov", b"mdat"} <= kinds:
        try:
            full = os.statvfs(tmp.parent).f_bavail == 0
        except OSError:
            full = False
        why = "no space left on device" if full else "ffmpeg could not finish it"
        raise InputError(f"{path}: the video was not written completely ({why})")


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
