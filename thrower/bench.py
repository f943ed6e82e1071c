"""``thrower bench``: rewards() throughput against bare ``Batch.rollout`` calls of the same
physics (the very runs rewards() makes, captured from one call and replayed: the same models,
controls, initial states and physics steps; for ``physics='accurate'`` its five runs), and
against a Python ``mj_step`` loop, all measured in the same run, interleaved.

Also :func:`convergence`, the study behind ``models/thrower/README.md``'s table: final ball
positions of several physics settings against a converged reference.
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import mujoco
import numpy as np
from mujoco import batch as mjbatch

from robokit.config import check_fields, option
from robokit.errors import InputError
from thrower.physics import CpuBackend
from thrower.task import ThrowTask


@dataclass(frozen=True)
class BenchConfig:
    """What ``thrower bench`` measures."""

    batch: int = option(250, help="rollouts per rewards() call", unit="rollouts", integer=True,
                        low=1, high=1_000_000)
    repeats: int = option(3, help="timed repetitions of each measurement; the best one counts "
                                  "(the machine may be shared)", integer=True, low=1, high=1000)
    render: bool = option(False, help="also measure offscreen rendering (frames/s at 640x480)")
    warp: bool = option(False, help="also measure the task on the MuJoCo Warp backend (needs the "
                                    "[gpu] extra; throws/s, with the first call's kernel "
                                    "compilation and graph capture reported apart)")
    seed: int = option(0, help="seed of the random weights theta ~ N(0, 10^2)", integer=True,
                       low=0)

    def __post_init__(self):
        check_fields(self)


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


def warp_rate(task: ThrowTask, thetas: np.ndarray, repeats: int) -> dict:
    """rewards() of the same task and throws on MuJoCo Warp: throws/s (best of ``repeats``
    after a first call), the first call's extra time (kernel compilation, CUDA graph capture)
    apart, and the largest differences from this task's rewards (float32 against float64)."""
    import dataclasses

    wtask = ThrowTask(dataclasses.replace(task.config, backend="warp"))
    t_first = _time(lambda: wtask.rewards(thetas))
    t_best = np.inf
    for _ in range(repeats):
        t_best = min(t_best, _time(lambda: wtask.rewards(thetas)))
    a, b = wtask.rollout(thetas), task.rollout(thetas)
    ok = ~(a.unstable | b.unstable)
    return {"device": str(wtask.backend.device), "rewards_per_s": len(thetas) / t_best,
            "first_call_s": t_first, "compile_s": max(0.0, t_first - t_best),
            "landing_diff_mm": float(1e3 * np.linalg.norm(a.ball_final - b.ball_final,
                                                          axis=1)[ok].max(initial=0.0)),
            "reward_diff_rel": float(np.abs(a.reward / b.reward - 1)[ok].max(initial=0.0))}


def _bare_runs(task: ThrowTask, thetas: np.ndarray) -> list[tuple]:
    """The physics ``task.rewards(thetas)`` runs, as bare ``Batch.rollout`` inputs: for each of
    its runs (each leg) the batch, the controls at every physics step, the initial states and
    the record's arrays, captured from one real call. Replaying them is the same physics, step
    for step (the same controls, states, models and steps), without the task's own work."""

    calls = []

    class Capture(CpuBackend):
        def run(self, run, key, control, qpos0, qvel0, spec):
            calls.append((run, np.array(control), np.array(qpos0), np.array(qvel0)))
            return super().run(run, key, control, qpos0, qvel0, spec)

    q_des, qd_des = task.dmp.rollout(thetas)
    task._scored(q_des, qd_des, Capture(task.config.threads))  # rewards()'s runs, unsplit
    bares = []
    for run, control, q0, v0 in calls:
        m, s = run.model, run.substeps
        b = mjbatch.Batch(m, nsim=len(q0), nthread=task.config.threads)
        ctrl = np.repeat(control, s, axis=1)
        out = {"qpos": np.empty((len(q0), ctrl.shape[1], m.nq)),
               "qvel": np.empty((len(q0), ctrl.shape[1], m.nv))}
        bares.append((b, ctrl, q0, v0, out))
    return bares


def run(task: ThrowTask, config: BenchConfig | None = None, **kwargs) -> dict:
    """Measure; ``config`` or the :class:`BenchConfig` fields as keywords.

    Longer than most functions here on purpose: the measurements interleave in one loop
    (bare rollouts, rewards, each backend) so that they share the machine's load drift."""
    if config is None:
        unknown = sorted(set(kwargs) - set(BenchConfig.__dataclass_fields__))
        if unknown:
            raise InputError(f"unknown bench setting {', '.join(map(repr, unknown))}; valid: "
                             f"{', '.join(BenchConfig.__dataclass_fields__)}")
        config = BenchConfig(**kwargs)
    if task.config.backend != "cpu":  # the bench's baselines are CPU runs: Warp goes beside them
        import dataclasses

        task = ThrowTask(dataclasses.replace(task.config, backend="cpu"))
        config = dataclasses.replace(config, warp=True)
    batch, repeats = config.batch, config.repeats
    thetas = np.random.default_rng(config.seed).normal(0, 10, (batch, task.n_weights))
    release = task.config.release_step
    bares = _bare_runs(task, thetas)
    spec = int(task._spec)

    def bare():
        for b, ctrl, q0, v0, out in bares:
            b.reset(keyframe=task._key, stage=mujoco.mjtStage.mjSTAGE_NONE)
            b.qpos[:] = q0
            b.qvel[:] = v0
            b.rollout(ctrl.shape[1], control=ctrl, control_spec=spec, record=("qpos", "qvel"),
                      out=out)

    task.rewards(thetas[:1])  # warm-up (allocations)
    # interleaved, best of each: this machine is shared, and load drifts between runs
    rounds = []
    for _ in range(repeats):
        rounds.append((_time(lambda: task.rewards(thetas)), _time(bare)))
    t_rew = min(r for r, _ in rounds)
    t_bare = min(b for _, b in rounds)
    per_round = [b / r for r, b in rounds]
    n_loop = max(1, batch // 25)
    datas = [(g.run.model, mujoco.MjData(g.run.model), g) for g in task.legs]

    def loop():
        for _ in range(n_loop):
            for m, d, g in datas:
                mujoco.mj_resetDataKeyframe(m, d, task._key)
                for k in range(g.start, g.stop):
                    d.ctrl[:] = 0.0
                    d.eq_active[task._eq] = k < release
                    for _ in range(g.run.substeps):
                        mujoco.mj_step(m, d)

    t_loop = np.inf
    for _ in range(repeats):
        t_loop = min(t_loop, _time(loop))
    out = {"batch": batch, "repeats": repeats, "physics": task.config.physics,
           "substeps": [g.run.substeps for g in task.legs],
           "physics_steps": int(sum((g.stop - g.start) * g.run.substeps for g in task.legs)),
           "threads": task.config.threads or "all",
           "rewards_per_s": batch / t_rew, "bare_per_s": batch / t_bare,
           "loop_per_s": n_loop / t_loop, "ratio_bare": t_bare / t_rew,
           "ratio_bare_rounds": [min(per_round), max(per_round)],
           "ratio_loop": (batch / t_rew) / (n_loop / t_loop)}
    if config.warp:
        out["warp"] = warp_rate(task, thetas, repeats)
    if config.render:
        import os

        out["render_fps"] = render_rate(task)
        out["gl"] = os.environ.get("MUJOCO_GL", "default")
    return out


#: Final mean policies mu (10 DMP weights) of one trial of each homework configuration, 100
#: iterations x 25 episodes on the fast physics (``SweepConfig(trials=1)``, seed 0; the
#: learned-sigma run at alpha 0.4 diverged and has none; the natural gradient equals PG at
#: alpha 0.4 by construction), and the CMA-ES best throw of issue 9.
MEAN_POLICIES = {
    "b_alpha0.1_nobaseline": [-494.628, 11.061, -1019.091, 651.777, 737.789, -179.679, -215.672,
                              -709.815, -314.231, -394.263],
    "c_alpha0.1_baseline": [-79.659, -260.078, -1045.679, 18.545, -15.066, -44.123, -214.15,
                            -529.438, 20.094, -20.255],
    "d_alpha0.2_baseline": [-72.903, -292.147, -1068.984, 44.508, -33.057, -8.496, -241.113,
                            -558.64, 51.553, -32.332],
    "d_alpha0.4_baseline": [-92.695, -290.553, -1083.708, 54.417, 11.88, 43.748, -265.179,
                            -527.279, 75.937, -72.532],
    "e_alpha0.4_learned_sigma_slow": [-91.061, -291.077, -1084.463, 60.511, 13.492, 38.045,
                                      -262.232, -527.056, 70.135, -65.639],
    "pg_alpha0.4_optimal_baseline": [-101.265, -294.805, -1089.8, 37.035, -6.824, 58.965,
                                     -263.643, -515.753, 64.875, -46.046],
    "reps_eps1": [13.221, -521.478, -1342.046, -1786.06, -3059.732, -61.472, 8.098, -0.933,
                  54.066, 197.845],
    "cmaes": [11.139, 167.53, -904.964, -907.521, -1881.981, 4.787, -768.49, -1219.145, 430.818,
              -1667.53],
    "cmaes best (issue 9)": [16, -16, -654, -765, -1248, -31, -401, -1267, -1677, -937],
}


def accuracy_throws(seed: int = 0, near: int = 20, random: int = 100) -> dict[str, np.ndarray]:
    """The throws of issue 17's accuracy requirement: the methods' final mean policies
    (:data:`MEAN_POLICIES`), ``near`` sigma=10 perturbations of each, and ``random`` sigma=100
    random throws."""
    mus = np.array(list(MEAN_POLICIES.values()), float)
    rng = np.random.default_rng(seed)
    return {"mean policies": mus,
            "near them": (mus[:, None] + rng.normal(0, 10, (len(mus), near, mus.shape[1]))
                          ).reshape(-1, mus.shape[1]),
            "sigma=100": rng.normal(0, 100, (random, mus.shape[1]))}


#: The settings of the convergence table in ``models/thrower/README.md`` (``thrower bench
#: --convergence``): the fast physics at 3 to 12 substeps, the accurate scheme at 3 and 4, and
#: one RK4 run at 4 and 6.
CONVERGENCE_SETTINGS = [
    {"physics": "fast"}, {"physics": "fast", "substeps": 4}, {"physics": "fast", "substeps": 6},
    {"physics": "fast", "substeps": 12}, {"physics": "accurate", "substeps": 3},
    {"physics": "accurate"}, {"physics": "fast", "substeps": 4, "integrator": "mjINT_RK4"},
    {"physics": "fast", "substeps": 6, "integrator": "mjINT_RK4"},
]


def setting_label(row: dict) -> str:
    """'fast (3)', 'accurate (4)', 'RK4 (6)' for a row of :func:`convergence`."""
    kw = row["setting"]
    name = "RK4" if kw.get("integrator") == "mjINT_RK4" else kw.get("physics", "accurate")
    return f"{name} ({row['substeps']})"


def convergence_table(rows: list[dict]) -> str:
    """The Markdown table of :func:`convergence`'s rows (landing error / reward error, cost)."""
    groups = [k for k in rows[0] if isinstance(rows[0][k], dict) and "position_mm" in rows[0][k]]
    lines = ["| physics (substeps) | " + " | ".join(groups) + " | cost |",
             "| --- | " + " | ".join("---" for _ in groups) + " | --- |"]
    for r in rows:
        cells = [f"{r[g]['position_mm']:.2g} mm / {100 * r[g]['reward_rel']:.2g} %"
                 for g in groups]
        lines.append(f"| {setting_label(r)} | " + " | ".join(cells)
                     + f" | {r['cost']:.2f}x |")
    return "\n".join(lines)


def convergence(settings: list[dict], *, groups: dict[str, np.ndarray] | None = None,
                reference: dict | None = None, batch_for_cost: int = 1250, repeats: int = 3,
                threads: int = 0, progress: bool = False) -> list[dict]:
    """Max landing-point error [mm] and relative reward error per group of throws against
    ``reference`` (ThrowTask keywords; default ``physics='reference'``, RK4 at 32 substeps),
    and the cost of rewards() at ``batch_for_cost`` throws relative to the first setting (best
    of ``repeats``, interleaved). A setting may name an ``integrator`` (``mjINT_RK4``, ...) for
    its single run (``physics='fast'``)."""
    groups = groups or accuracy_throws()
    th = np.concatenate(list(groups.values()))

    def make(kw):
        kw = dict(kw)
        integrator = kw.pop("integrator", None)
        t = ThrowTask(threads=threads, **kw)
        if integrator is not None:
            t.legs[0].run.model.opt.integrator = getattr(mujoco.mjtIntegrator, integrator)
        return t

    ref = make(reference or {"physics": "reference"})
    r_ref = ref.rollout(th)
    tasks = [make(kw) for kw in settings]
    cost_th = np.random.default_rng(1).normal(0, 10, (batch_for_cost, th.shape[1]))
    times = [np.inf] * len(tasks)
    for t in tasks:
        t.rewards(cost_th[:1])
    bar = None
    if progress:
        from tqdm import tqdm

        bar = tqdm(total=repeats * len(tasks), unit="timing", desc="convergence")
    for _ in range(repeats):
        for i, t in enumerate(tasks):
            times[i] = min(times[i], _time(lambda t=t: t.rewards(cost_th)))
            if bar is not None:
                bar.update()
    if bar is not None:
        bar.close()
    rows = []
    for kw, t, dt in zip(settings, tasks, times, strict=True):
        r = t.rollout(th)
        err = np.linalg.norm(r.ball_final - r_ref.ball_final, axis=1)
        derr = np.abs(r.reward / r_ref.reward - 1)
        row, off = {"setting": kw, "substeps": t.params.substeps, "cost": dt / times[0],
                    "unstable": int(r.unstable.sum())}, 0
        for g, gth in groups.items():
            sl = slice(off, off + len(gth))
            off += len(gth)
            row[g] = {"position_mm": float(1e3 * err[sl].max()),
                      "reward_rel": float(derr[sl].max())}
        rows.append(row)
    return rows
