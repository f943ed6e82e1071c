"""Play back a Spinbot dataset (or a generated trajectory) as an offscreen video."""

from __future__ import annotations

import os

import mujoco
import numpy as np

from robokit import video
from spinbot.dataset import Dataset


def render_dataset(path: str | os.PathLike, ds: Dataset, model: mujoco.MjModel, *,
                   width: int = 640, height: int = 480, stride: int = 10, camera: str = "side",
                   text: bool = True, trajectory: int | None = None) -> dict:
    """One frame per ``stride`` samples of one trajectory; plays in real time."""
    traj = ds.trajectories()[0] if trajectory is None else trajectory
    sel = ds.select(ds.traj == traj)
    if len(sel) == 0:
        from robokit.errors import InputError

        raise InputError(f"trajectory {traj} is not in the dataset")
    dt = float(np.median(np.diff(sel.t))) if len(sel) > 1 else 0.002
    fps = 1.0 / (dt * stride)
    d = mujoco.MjData(model)
    with video.renderer(model, width, height) as r:
        def frames():
            for k in range(0, len(sel), stride):
                d.qpos[:3] = sel.q[k]
                mujoco.mj_forward(model, d)
                r.update_scene(d, camera=camera)
                img = r.render()
                if text:
                    q, u = sel.q[k], sel.u[k]
                    img = video.overlay(img, [
                        f"t = {sel.t[k]:.3f} s   trajectory {traj}",
                        f"q = {q[0]:+.3f} m, {q[1]:+.3f} rad, {q[2]:.3f} m",
                        f"u = {u[0]:+.1f} N, {u[1]:+.2f} N m, {u[2]:+.1f} N"], color=(240, 240, 240))
                yield img

        info = video.write(path, frames(), fps=fps)
    info.update(fps=fps, width=width, height=height,
                render_fps=info["frames"] / max(info["seconds"], 1e-9))
    return info


def playback_frames(ds: Dataset, trajectory: int | None = None) -> tuple[np.ndarray, float]:
    """The joint positions (n, 3) of one trajectory (default: the first) and their period [s],
    for a viewer playing them in real time."""
    from robokit.errors import InputError

    traj = ds.trajectories()[0] if trajectory is None else trajectory
    sel = ds.select(ds.traj == traj)
    if len(sel) == 0:
        raise InputError(f"trajectory {traj} is not in the dataset; it has "
                         f"{', '.join(str(int(k)) for k in ds.trajectories()[:10])}")
    dt = float(np.median(np.diff(sel.t))) if len(sel) > 1 else 0.002
    if not (np.isfinite(dt) and dt > 0):
        dt = 0.002
    return np.asarray(sel.q, dtype=float), dt


def view_frames(model: mujoco.MjModel, ds: Dataset,
                trajectory: int | None = None) -> tuple[np.ndarray, float]:
    """The viewer's frames: qpos (n, nq) of the model along one trajectory, and their period."""
    q, dt = playback_frames(ds, trajectory)
    qpos = np.tile(model.qpos0, (len(q), 1))
    qpos[:, :3] = q
    return qpos, dt


def view_dataset(model: mujoco.MjModel, ds: Dataset, *, trajectory: int | None = None,
                 loop: bool = True, prog: str = "spinbot") -> int:
    """MuJoCo's interactive viewer on the scene, playing one trajectory in real time (looping
    unless ``loop=False``) until the window is closed; without a display an InputError says
    to use ``<prog> render``."""
    from robokit.viewer import play

    qpos, dt = view_frames(model, ds, trajectory)
    traj = ds.trajectories()[0] if trajectory is None else trajectory
    return play(model, qpos, dt, loop=loop, title=f"{prog}: trajectory {traj}", prog=prog)
