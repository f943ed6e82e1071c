"""rewards() throughput against a bare Batch.rollout of the same model and physics steps."""

from __future__ import annotations

import time

import mujoco
import numpy as np
from mujoco import batch as mjbatch

from thrower.task import ThrowTask


def _best(fn, repeats):
    best = np.inf
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        best = min(best, time.perf_counter() - t0)
    return best


def render_rate(task: ThrowTask, frames: int = 30, width: int = 640, height: int = 480) -> float:
    """Rendered frames/s of the side camera (no trail, no video encoding)."""
    from robokit import video

    d = mujoco.MjData(task.model)
    mujoco.mj_resetDataKeyframe(task.model, d, 0)
    mujoco.mj_forward(task.model, d)
    with video.renderer(task.model, width, height) as r:
        r.update_scene(d, camera="side")
        r.render()  # warm-up
        t0 = time.perf_counter()
        for _ in range(frames):
            r.update_scene(d, camera="side")
            r.render()
        return frames / (time.perf_counter() - t0)


def run(task: ThrowTask, batch: int = 250, repeats: int = 3, render: bool = False) -> dict:
    rng = np.random.default_rng(0)
    thetas = rng.normal(0, 10, (batch, task.n_weights))
    m = task.model
    steps = (task.dmp.steps - 1) * task.params.substeps
    b = mjbatch.Batch(m, nsim=batch, nthread=task.config.threads)
    ctrl = np.zeros((batch, steps, m.nu))

    def bare():
        b.reset(keyframe=0)
        b.rollout(steps, control=ctrl, record=("qpos",))

    # interleaved, best of each: this machine is shared, and load drifts between runs
    t_rew = t_bare = np.inf
    for _ in range(repeats):
        t_rew = min(t_rew, _best(lambda: task.rewards(thetas), 1))
        t_bare = min(t_bare, _best(bare, 1))
    d = mujoco.MjData(m)
    n_loop = max(1, batch // 25)

    def loop():
        for _ in range(n_loop):
            mujoco.mj_resetDataKeyframe(m, d, 0)
            for k in range(steps):
                d.ctrl[:] = 0.0
                d.eq_active[0] = k < task.config.release_step * task.params.substeps
                mujoco.mj_step(m, d)

    t_loop = _best(loop, 1)
    out = {"batch": batch, "physics_steps": steps, "threads": task.config.threads or "all",
           "rewards_per_s": batch / t_rew, "bare_per_s": batch / t_bare,
           "loop_per_s": n_loop / t_loop, "ratio_bare": t_bare / t_rew,
           "ratio_loop": (batch / t_rew) / (n_loop / t_loop)}
    if render:
        import os

        out["render_fps"] = render_rate(task)
        out["gl"] = os.environ.get("MUJOCO_GL", "default")
    return out
