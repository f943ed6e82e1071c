"""``thrower bench``: rewards() throughput against a bare ``Batch.rollout`` of the same physics
(the same models, timesteps and physics steps: for ``physics='accurate'`` both of its runs),
and against a Python ``mj_step`` loop, all measured in the same run, interleaved.

Also :func:`convergence`, the study behind ``models/thrower/README.md``'s table: final ball
positions of several physics settings against a converged reference.
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import mujoco
import numpy as np
from mujoco import batch as mjbatch

from robokit.config import is_int, option
from robokit.errors import InputError
from thrower.task import ThrowTask


@dataclass(frozen=True)
class BenchConfig:
    """What ``thrower bench`` measures."""

    batch: int = option(250, help="rollouts per rewards() call", unit="rollouts")
    repeats: int = option(3, help="timed repetitions of each measurement; the best one counts "
                                  "(the machine may be shared)")
    render: bool = option(False, help="also measure offscreen rendering (frames/s at 640x480)")
    seed: int = option(0, help="seed of the random weights theta ~ N(0, 10^2)")

    def __post_init__(self):
        if not is_int(self.batch) or not 1 <= self.batch <= 1_000_000:
            raise InputError(f"batch must be an integer in 1..1000000 rollouts, got {self.batch!r}")
        if not is_int(self.repeats) or not 1 <= self.repeats <= 1000:
            raise InputError(f"repeats must be an integer in 1..1000, got {self.repeats!r}")
        if not is_int(self.seed) or self.seed < 0:
            raise InputError(f"seed must be an integer >= 0, got {self.seed!r}")


def _time(fn) -> float:
    t0 = time.perf_counter()
    fn()
    return time.perf_counter() - t0


def render_rate(task: ThrowTask, frames: int = 30, width: int = 640, height: int = 480) -> float:
    """Rendered frames/s of the side camera (no trail, no video encoding)."""
    from robokit import video

    d = mujoco.MjData(task.model)
    mujoco.mj_resetDataKeyframe(task.model, d, task.model.keyframe("home").id)
    mujoco.mj_forward(task.model, d)
    with video.renderer(task.model, width, height) as r:
        r.update_scene(d, camera="side")
        r.render()  # warm-up
        t0 = time.perf_counter()
        for _ in range(frames):
            r.update_scene(d, camera="side")
            r.render()
        return frames / (time.perf_counter() - t0)


def run(task: ThrowTask, config: BenchConfig | None = None, **kwargs) -> dict:
    """Measure; ``config`` or the :class:`BenchConfig` fields as keywords."""
    if config is None:
        unknown = sorted(set(kwargs) - set(BenchConfig.__dataclass_fields__))
        if unknown:
            raise InputError(f"unknown bench setting {', '.join(map(repr, unknown))}; valid: "
                             f"{', '.join(BenchConfig.__dataclass_fields__)}")
        config = BenchConfig(**kwargs)
    batch, repeats = config.batch, config.repeats
    thetas = np.random.default_rng(config.seed).normal(0, 10, (batch, task.n_weights))
    control_steps = task.dmp.steps - 1
    release = task.config.release_step
    runs = [(m, s) for m, s in zip(task._models, task._substeps, strict=True) if m is not None]
    bares = []
    for m, s in runs:
        b = mjbatch.Batch(m, nsim=batch, nthread=task.config.threads)
        ctrl = np.zeros((batch, control_steps * s, m.nu + m.neq))
        ctrl[:, : release * s, m.nu + task._eq] = 1.0  # the same hold and release
        bares.append((b, ctrl, control_steps * s))
    spec = int(task._spec)

    def bare():
        for b, ctrl, n in bares:
            b.reset(keyframe=task._key)
            b.rollout(n, control=ctrl, control_spec=spec, record=("qpos", "qvel"))

    task.rewards(thetas[:1])  # warm-up (allocations)
    # interleaved, best of each: this machine is shared, and load drifts between runs
    t_rew = t_bare = np.inf
    for _ in range(repeats):
        t_rew = min(t_rew, _time(lambda: task.rewards(thetas)))
        t_bare = min(t_bare, _time(bare))
    n_loop = max(1, batch // 25)
    datas = [(m, mujoco.MjData(m), s) for m, s in runs]

    def loop():
        for _ in range(n_loop):
            for m, d, s in datas:
                mujoco.mj_resetDataKeyframe(m, d, task._key)
                for k in range(control_steps * s):
                    d.ctrl[:] = 0.0
                    d.eq_active[task._eq] = k < release * s
                    mujoco.mj_step(m, d)

    t_loop = np.inf
    for _ in range(repeats):
        t_loop = min(t_loop, _time(loop))
    out = {"batch": batch, "repeats": repeats, "physics": task.config.physics,
           "substeps": [s for _, s in runs],
           "physics_steps": int(sum(control_steps * s for _, s in runs)),
           "threads": task.config.threads or "all",
           "rewards_per_s": batch / t_rew, "bare_per_s": batch / t_bare,
           "loop_per_s": n_loop / t_loop, "ratio_bare": t_bare / t_rew,
           "ratio_loop": (batch / t_rew) / (n_loop / t_loop)}
    if config.render:
        import os

        out["render_fps"] = render_rate(task)
        out["gl"] = os.environ.get("MUJOCO_GL", "default")
    return out


def issue9_throws(seed: int = 0) -> dict[str, np.ndarray]:
    """The three groups of issue 9: the CMA-ES best throw of the homework (on the fast physics),
    20 sigma=10 perturbations of it and 20 sigma=100 random throws."""
    best = np.array([16, -16, -654, -765, -1248, -31, -401, -1267, -1677, -937], float)
    rng = np.random.default_rng(seed)
    return {"best throw": best[None], "near it": best + rng.normal(0, 10, (20, 10)),
            "sigma=100": rng.normal(0, 100, (20, 10))}


def convergence(settings: list[dict], *, groups: dict[str, np.ndarray] | None = None,
                reference: dict | None = None, batch_for_cost: int = 1250, repeats: int = 3,
                threads: int = 0) -> list[dict]:
    """Max final-ball-position and reward errors per group of throws against ``reference``
    (ThrowTask keywords; default: RK4 at 16 substeps, which agrees with the accurate physics at
    240 substeps to 0.01 mm), and the cost of rewards() at ``batch_for_cost`` throws relative
    to the first setting (best of ``repeats``, interleaved)."""
    groups = groups or issue9_throws()
    th = np.concatenate(list(groups.values()))

    def make(kw):
        kw = dict(kw)
        integrator = kw.pop("integrator", None)
        t = ThrowTask(threads=threads, **kw)
        if integrator is not None:
            for m in t._models:
                if m is not None:
                    m.opt.integrator = getattr(mujoco.mjtIntegrator, integrator)
            t._batches = [None, None]
        return t

    ref = make(reference or {"physics": "fast", "substeps": 16, "integrator": "mjINT_RK4"})
    r_ref = ref.rollout(th)
    tasks = [make(kw) for kw in settings]
    cost_th = np.random.default_rng(1).normal(0, 10, (batch_for_cost, th.shape[1]))
    times = [np.inf] * len(tasks)
    for t in tasks:
        t.rewards(cost_th[:1])
    for _ in range(repeats):
        for i, t in enumerate(tasks):
            times[i] = min(times[i], _time(lambda t=t: t.rewards(cost_th)))
    rows = []
    for kw, t, dt in zip(settings, tasks, times, strict=True):
        r = t.rollout(th)
        err = np.linalg.norm(r.ball_final - r_ref.ball_final, axis=1)
        derr = np.abs(r.reward - r_ref.reward)
        row, off = {"setting": kw, "cost": dt / times[0], "unstable": int(r.unstable.sum())}, 0
        for g, gth in groups.items():
            sl = slice(off, off + len(gth))
            off += len(gth)
            row[g] = {"position_mm": float(1e3 * err[sl].max()),
                      "reward": float(derr[sl].max())}
        rows.append(row)
    return rows
