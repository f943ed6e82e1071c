"""Throughput of dataset generation against the bare physics of the same model."""

from __future__ import annotations

import time

import mujoco
import numpy as np
from mujoco import batch as mjbatch

from spinbot.generation import GenerateConfig, generate
from spinbot.model import build_model


def _best(fn, repeats: int) -> float:
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return min(times)


def run(samples: int = 5000, trajectories: int = 200, threads: int = 0, repeats: int = 3,
        loop_samples: int = 20000) -> dict:
    """Samples/s of ``generate`` vs ``Batch.step`` (same model, steps, threads) vs a Python loop.

    Each rate is the best of ``repeats`` runs: this machine is shared and noisy.
    """
    cfg = GenerateConfig(samples=samples, trajectories=trajectories, threads=threads)
    total = cfg.total

    def gen():
        for _ in generate(cfg):
            pass


    model = build_model(scene=False)
    model.opt.disableflags |= mujoco.mjtDisableBit.mjDSBL_CONSTRAINT  # as generate does
    b = mjbatch.Batch(model, nsim=trajectories, nthread=threads)

    def bare():
        b.reset()
        b.qpos[:, 2] = 0.5
        b.step(nstep=samples)

    # interleaved, best of each: this machine is shared, and load drifts between runs
    t_gen = t_bare = np.inf
    for _ in range(repeats):
        t_gen = min(t_gen, _best(gen, 1))
        t_bare = min(t_bare, _best(bare, 1))

    m1 = build_model(scene=False)
    d = mujoco.MjData(m1)
    log = np.empty((loop_samples, 12))

    def loop():
        mujoco.mj_resetData(m1, d)
        d.qpos[2] = 0.5
        for k in range(loop_samples):
            d.ctrl[:] = (0.0, 0.0, 500.0)
            mujoco.mj_forward(m1, d)
            log[k, 0:3], log[k, 3:6], log[k, 6:9], log[k, 9:12] = (
                d.qpos, d.qvel, d.qacc, d.actuator_force)
            mujoco.mj_step(m1, d)

    t_loop = _best(loop, 1)
    gen_rate, bare_rate, loop_rate = total / t_gen, total / t_bare, loop_samples / t_loop
    return {
        "samples": total,
        "trajectories": trajectories,
        "threads": threads or "all",
        "generate_samples_per_s": gen_rate,
        "bare_steps_per_s": bare_rate,
        "python_loop_samples_per_s": loop_rate,
        "generate_over_bare": gen_rate / bare_rate,
        "generate_over_loop": gen_rate / loop_rate,
    }
