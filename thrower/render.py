"""Offscreen videos of throws: side camera, the ball's trail, the release, a text overlay.

Frames are the throw's samples (the DMP's control period, 0.01 s); a video plays in real time at
1 / (stride * period) frames/s. The trajectories shown are the task's real simulation; the
overlay's reward and distance are the task's (for ``physics='accurate'``, extrapolated).
"""

from __future__ import annotations

import os

import mujoco
import numpy as np

from robokit import video
from robokit.errors import InputError
from thrower.task import ThrowTask

TRAIL_HELD = (0.95, 0.75, 0.2, 0.9)
TRAIL_FREE = (0.95, 0.3, 0.1, 0.9)


def _add_sphere(scene, pos, radius, rgba):
    if scene.ngeom >= scene.maxgeom:
        return
    g = scene.geoms[scene.ngeom]
    mujoco.mjv_initGeom(g, mujoco.mjtGeom.mjGEOM_SPHERE, np.array([radius, 0, 0]),
                        np.asarray(pos, dtype=float), np.eye(3).ravel(),
                        np.asarray(rgba, dtype=np.float32))
    scene.ngeom += 1


def video_fps(task: ThrowTask, stride: int) -> float:
    """Frames/s that play every ``stride``-th sample in real time."""
    return 1.0 / (stride * task.dmp.dt)


def check_stride(task: ThrowTask, stride) -> None:
    """A stride of 1 .. steps - 1 samples (a larger one would leave a throw of two frames at
    under 1 frame/s, which no video format holds)."""
    n = task.dmp.steps - 1
    if isinstance(stride, bool) or not isinstance(stride, (int, np.integer)) or not 1 <= stride <= n:
        raise InputError(f"--stride must be an integer in 1..{n} (samples of a throw), got {stride!r}")


def throw_frames(task: ThrowTask, theta: np.ndarray, renderer, *, camera: str = "side",
                 stride: int = 2, text: bool = True, label: str = "", hold_s: float = 0.6):
    """Yield RGB frames of one throw: every ``stride``-th sample, then a ``hold_s`` still."""
    theta = np.asarray(theta, dtype=float).reshape(1, -1)
    r = task.rollout(theta)
    if r.unstable[0]:
        raise InputError("the simulation of this throw is unstable (MuJoCo's warnings or a "
                         "runaway state): it has no reward and no video; use smaller DMP weights")
    qpos = r.state_qpos[0]
    m = task.model
    d = mujoco.MjData(m)
    rel = task.config.release_step
    ball3 = np.zeros((qpos.shape[0], 3))
    ball3[:, [0, 2]] = r.ball_pos[0]
    reward, dist = float(r.reward[0]), float(r.distance[0])
    eq = m.equality("hold").id
    frame_idx = list(range(0, qpos.shape[0], stride))
    if frame_idx[-1] != qpos.shape[0] - 1:
        frame_idx.append(qpos.shape[0] - 1)
    last = None
    for k in frame_idx:
        d.qpos[:] = qpos[k]
        d.eq_active[eq] = k < rel
        mujoco.mj_forward(m, d)
        renderer.update_scene(d, camera=camera)
        for j in range(0, k + 1):
            _add_sphere(renderer.scene, ball3[j], 0.012, TRAIL_HELD if j < rel else TRAIL_FREE)
        if k >= rel:
            _add_sphere(renderer.scene, ball3[rel], 0.03, (1.0, 1.0, 1.0, 0.8))  # release mark
        img = renderer.render()
        if text:
            t = k * task.dmp.dt
            lines = [f"t = {t:.2f} s" + ("   RELEASE" if rel <= k < rel + 4 else
                                          ("   holding" if k < rel else "   ball free")),
                     f"reward {reward:.4g}   distance to target {dist:.3f} m"]
            if label:
                lines.insert(0, label)
            img = video.overlay(img, lines, color=(20, 20, 20))
        last = img
        yield img
    for _ in range(int(hold_s * video_fps(task, stride))):
        yield last


def render_throws(path: str | os.PathLike, task: ThrowTask, thetas: list[np.ndarray],
                  labels: list[str] | None = None, *, width: int = 640, height: int = 480,
                  stride: int = 2, text: bool = True, camera: str = "side") -> dict:
    """Render one or several throws in sequence into one MP4/GIF (real time at stride 2)."""
    check_stride(task, stride)
    path = video.check_path(path)
    labels = labels or [""] * len(thetas)

    with video.renderer(task.model, width, height) as rend:
        def frames():
            for th, lab in zip(thetas, labels, strict=True):
                yield from throw_frames(task, th, rend, camera=camera, stride=stride, text=text,
                                        label=lab)

        info = video.write(path, frames(), fps=video_fps(task, stride))
    info["fps"] = video_fps(task, stride)
    info["width"], info["height"] = width, height
    info["render_fps"] = info["frames"] / max(info["seconds"], 1e-9)
    return info


def render_grid(path: str | os.PathLike, task: ThrowTask, thetas: list[np.ndarray],
                labels: list[str], *, width: int = 640, height: int = 480, stride: int = 2,
                text: bool = True, camera: str = "side") -> dict:
    """Several throws side by side in a grid, played in sync (to show learning)."""
    check_stride(task, stride)
    path = video.check_path(path)
    n = len(thetas)
    cols = int(np.ceil(np.sqrt(n)))
    rows = int(np.ceil(n / cols))
    tw, th = width // cols, height // rows
    video.check_size(width, height, task.model)
    with video.renderer(task.model, tw, th, tile=True) as rend:
        gens = [throw_frames(task, t, rend, camera=camera, stride=stride, text=text, label=lab)
                for t, lab in zip(thetas, labels, strict=True)]

        def frames():
            for tiles in zip(*gens, strict=True):
                canvas = np.full((height, width, 3), 30, dtype=np.uint8)
                for i, tile in enumerate(tiles):
                    r, c = divmod(i, cols)
                    canvas[r * th : (r + 1) * th, c * tw : (c + 1) * tw] = tile
                yield canvas

        info = video.write(path, frames(), fps=video_fps(task, stride))
    info.update(fps=video_fps(task, stride), width=width, height=height,
                render_fps=info["frames"] / max(info["seconds"], 1e-9), grid=[rows, cols])
    return info


def target_pixel(task: ThrowTask, width: int, height: int, camera: str = "side") -> np.ndarray:
    """Pixel (col, row) of the target in the camera image (for tests and overlays)."""
    m = task.model
    d = mujoco.MjData(m)
    mujoco.mj_resetDataKeyframe(m, d, m.keyframe("home").id)
    mujoco.mj_forward(m, d)
    cam = m.camera(camera).id
    pos, mat = d.cam_xpos[cam], d.cam_xmat[cam].reshape(3, 3)
    target = d.site("shoulder_site").xpos + np.array([task.target[0], 0.0, task.target[1]])
    p = mat.T @ (target - pos)
    f = 0.5 * height / np.tan(np.deg2rad(m.cam_fovy[cam]) / 2)
    return np.array([width / 2 + f * p[0] / -p[2], height / 2 - f * p[1] / -p[2]])
