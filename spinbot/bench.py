"""Throughput of dataset generation against the bare physics of the same model.

``generate`` runs the digital controller once per control period in numpy (batched over the
trajectories) and one RK4 step per period in MuJoCo's threads; the bare baseline steps the same
compiled model (same timestep, integrator and substeps, constraints disabled as generation does)
open loop in one ``Batch.step`` call, so the ratio is the cost of the controller, the logging
and the sensor model. The model before issue 9 (implicit PD inside the actuators, one
``implicitfast`` step per sample) is timed in the same run for reference.
"""

from __future__ import annotations

import math
import os
import time
from dataclasses import dataclass

import mujoco
import numpy as np
from mujoco import batch as mjbatch

from robokit.config import check_fields, check_value, option
from robokit.errors import InputError
from spinbot.generation import GenerateConfig, generate
from spinbot.model import build_model, load_spec


@dataclass(frozen=True)
class BenchConfig:
    """Options of ``spinbot bench``."""

    samples: int = option(5000, help="samples per trajectory", unit="samples", integer=True,
                          low=1)
    trajectories: int = option(200, help="trajectories", integer=True, low=1)
    threads: int = option(0, help="threads (0: all CPUs)", integer=True, low=0)
    repeats: int = option(3, help="best of this many runs (each run's ratio is shown)",
                          integer=True, low=1)
    warp: bool = option(False, help="also measure --backend warp (MuJoCo Warp on its default "
                                    "device; needs the [gpu] extra; on a CPU the first run "
                                    "compiles for minutes)")
    warp_trajectories: int = option(4096, help="trajectories (Warp worlds) of the Warp run",
                                    integer=True, low=1)

    def __post_init__(self):
        check_fields(self)


def _best(fn, repeats: int) -> float:
    return min(_timed(fn)[0] for _ in range(repeats))


def _timed(fn) -> tuple[float, float]:
    """(wall seconds, CPU seconds of the whole process, every thread) of one call."""
    t0, c0 = time.perf_counter(), time.process_time()
    fn()
    return time.perf_counter() - t0, time.process_time() - c0


def _bare_batch(model: mujoco.MjModel, nsim: int, threads: int):
    model.opt.disableflags |= mujoco.mjtDisableBit.mjDSBL_CONSTRAINT  # as generate does
    return mjbatch.Batch(model, nsim=nsim, nthread=threads)


def run(config: BenchConfig | None = None, *, loop_samples: int = 20000, **kwargs) -> dict:
    """Samples/s of ``generate`` and of the bare batched physics (best of ``repeats``,
    interleaved: this machine is shared and its load drifts), with the ratio of every round
    (wall clock, and CPU time of the whole process) so that the spread shows; with ``warp``,
    the Warp backend too (:func:`run_warp`). ``config`` or the :class:`BenchConfig` fields as
    keywords (validated there); ``loop_samples``: the per-sample Python loop's length."""
    cfg = config if config is not None else BenchConfig(**kwargs)
    if not isinstance(cfg, BenchConfig):
        raise InputError(f"bench.run takes a BenchConfig, got {type(cfg).__name__}")
    check_value("loop_samples", loop_samples, integer=True, low=1)
    n, samples, threads = cfg.trajectories, cfg.samples, cfg.threads
    gen_cfg = GenerateConfig(samples=samples, trajectories=n, threads=threads)

    def gen():
        for _ in generate(gen_cfg):
            pass

    bare, old = _bare(n, samples, threads), _old_physics(n, samples, threads)
    # warm-up: the compiled kernels (spinbot.zoh, the trajectories) are built once per process
    for _ in generate(GenerateConfig(samples=min(samples, 200), trajectories=1, threads=threads)):
        pass
    rounds = []
    for _ in range(cfg.repeats):
        (tg, cg), (tb, cb), (to, _c) = _timed(gen), _timed(bare), _timed(old)
        rounds.append({"generate_s": tg, "bare_s": tb, "old_s": to, "wall_ratio": tb / tg,
                       "cpu_ratio": cb / cg if cg > 0 else float("nan")})
    total = gen_cfg.total
    gen_rate = total / min(r["generate_s"] for r in rounds)
    bare_rate = total / min(r["bare_s"] for r in rounds)
    loop_rate = loop_samples / _best(_python_loop(loop_samples), 1)
    out = {
        "samples": total,
        "trajectories": n,
        "threads": threads or "all",
        "physics": "RK4, one step per 2 ms control period, digital PD with zero-order hold",
        "native_hold": _native_hold(),
        "generate_samples_per_s": gen_rate,
        "bare_steps_per_s": bare_rate,
        "generate_over_bare": gen_rate / bare_rate,
        "python_loop_samples_per_s": loop_rate,
        "generate_over_loop": gen_rate / loop_rate,
        "old_physics_rollout_samples_per_s": total / min(r["old_s"] for r in rounds),
        "rounds": rounds,
        "wall_ratio_range": [min(r["wall_ratio"] for r in rounds),
                             max(r["wall_ratio"] for r in rounds)],
        "cpu_ratio_range": [min(r["cpu_ratio"] for r in rounds),
                            max(r["cpu_ratio"] for r in rounds)],
        "load_average": list(os.getloadavg()),
    }
    if cfg.warp:
        out["warp"] = run_warp(samples, cfg.warp_trajectories, cfg.repeats)
    return out


def _native_hold() -> bool:
    """Whether generation held the PD inside MuJoCo's step (spinbot.zoh) in this process."""
    from spinbot import zoh

    return zoh.available()


def _bare(trajectories: int, samples: int, threads: int):
    """The bare baseline: the same compiled model stepped open loop in one ``Batch.step``."""
    bare_b = _bare_batch(build_model(scene=False), trajectories, threads)

    def bare():
        bare_b.reset()
        bare_b.qpos[:, 2] = 0.5
        bare_b.ctrl[:] = (24.525, 0.0, 0.0)
        bare_b.step(nstep=samples)
    return bare


def _old_physics(trajectories: int, samples: int, threads: int):
    """The physics before issue 9: PD in affine actuators, implicitfast, one step a sample."""
    spec = load_spec(scene=False)
    spec.option.integrator = mujoco.mjtIntegrator.mjINT_IMPLICITFAST
    for name, kp, kd in zip(("q1", "q2", "q3"), (1000, 200, 1000), (100, 18, 77), strict=True):
        act = spec.actuator(name)
        act.biastype = mujoco.mjtBias.mjBIAS_AFFINE
        act.biasprm = [0, -kp, -kd] + [0] * 7
    old_b = _bare_batch(spec.compile(), trajectories, threads)
    old_ctrl = np.zeros((trajectories, samples, 3))
    old_ctrl[...] = (24.525, 0.0, 500.0)

    def old():
        old_b.reset()
        old_b.qpos[:, 2] = 0.5
        old_b.rollout(samples, control=old_ctrl, record=("sensordata", "qacc", "actuator_force"))
    return old


def _python_loop(loop_samples: int):
    """The same physics and logging, one simulation, Python every sample."""
    from spinbot.controller import PDController
    from spinbot.model import read_params

    m1 = build_model(scene=False)
    d = mujoco.MjData(m1)
    ctl = PDController(read_params(m1))
    log = np.empty((loop_samples, 12))
    q_des, qd_des = np.array([0.0, 0.0, 0.5]), np.zeros(3)

    def loop():
        mujoco.mj_resetData(m1, d)
        d.qpos[2] = 0.5
        for k in range(loop_samples):
            u = ctl.torque(d.qpos, d.qvel, q_des, qd_des)
            d.ctrl[:] = u
            mujoco.mj_forward(m1, d)
            log[k, 0:3], log[k, 3:6], log[k, 6:9], log[k, 9:12] = d.qpos, d.qvel, d.qacc, u
            mujoco.mj_step(m1, d)
    return loop


def run_warp(samples: int = 5000, trajectories: int = 4096, repeats: int = 3) -> dict:
    """Samples/s of ``generate --backend warp`` on Warp's device, the kernels' compile (or
    cache load) timed apart by a first tiny run."""
    from spinbot import warp_backend

    device = warp_backend.device_name()
    t0 = time.perf_counter()
    for _ in generate(GenerateConfig(samples=2, trajectories=1, backend="warp")):
        pass
    compile_s = time.perf_counter() - t0
    cfg = GenerateConfig(samples=samples, trajectories=trajectories, backend="warp")

    def gen():
        for _ in generate(cfg):
            pass
    t = _best(gen, repeats)
    return {"device": device, "samples": cfg.total, "trajectories": trajectories,
            "compile_s": compile_s, "generate_samples_per_s": cfg.total / t, "seconds": t}


def format_report(r: dict) -> str:
    """The lines ``spinbot bench`` prints for a :func:`run` result."""
    hold = {True: "the PD's hold inside MuJoCo's step", False: "the PD's hold in Python "
            "(spinbot.zoh unavailable)"}.get(r.get("native_hold"))
    out = [f"spinbot bench: {r['samples']} samples ({r['trajectories']} trajectories), "
           f"threads {r['threads']}" + (f", {hold}" if hold else "")]
    for key, label, unit in (("generate_samples_per_s", "generate", "samples/s"),
                             ("bare_steps_per_s", "bare Batch.step", "steps/s"),
                             ("python_loop_samples_per_s", "Python loop", "samples/s")):
        if key in r:
            v = r[key]
            shown = f"{v:>12,.0f}" if isinstance(v, (int, float)) and math.isfinite(v) else \
                f"{'n/a':>12}"
            out.append(f"  {label:<17} {shown} {unit}")
    if "generate_over_bare" in r:
        out.append(f"  generate / bare = {r['generate_over_bare']:.2f} (best of each), "
                   f"generate / loop = {r['generate_over_loop']:.1f}")
        lo, hi = r["wall_ratio_range"]
        clo, chi = r["cpu_ratio_range"]
        out.append(f"  generate / bare per round: {lo:.2f} to {hi:.2f} (wall clock), {clo:.2f} "
                   f"to {chi:.2f} (CPU time); load average {r['load_average'][0]:.1f}")
    if "warp" in r:
        w = r["warp"]
        out.append(f"  warp on {w['device']:<9} {w['generate_samples_per_s']:>12,.0f} samples/s "
                   f"({w['trajectories']} worlds; kernels compiled or loaded in "
                   f"{w['compile_s']:.1f} s, apart)")
    return "\n".join(out)


def consistency(ds) -> np.ndarray:
    """RMS of (central differences of the logged q - logged qdd) / RMS of qdd, per joint."""
    dt = float(ds.meta.get("log_dt", 0.002))
    num, den = np.zeros(3), np.zeros(3)
    for tr in ds.trajectories():
        s = ds.traj == tr
        q, a = ds.q[s], ds.qdd[s][1:-1]
        cd = (q[2:] - 2 * q[1:-1] + q[:-2]) / dt**2
        num += np.sum((cd - a) ** 2, axis=0)
        den += np.sum(a**2, axis=0)
    return np.sqrt(num / den)


def convergence(samples: int = 5000, trajectories: int = 4, seed: int = 2,
                substeps: tuple[int, ...] = (1, 2, 5), finer: int = 10) -> list[dict]:
    """The convergence study of models/spinbot/README.md: for each number of RK4 steps per
    control period, the largest difference of the logged q from a ``finer`` times finer run,
    the consistency of the log (:func:`consistency`), the rigid model identified from the
    positions alone (Savitzky-Golay) and the generation time."""
    from spinbot import identify
    from spinbot.generation import generate_dataset

    rows = []
    base = dict(samples=samples, trajectories=trajectories, seed=seed)
    for s in substeps:
        t0 = time.perf_counter()
        ds = generate_dataset(GenerateConfig(**base, substeps=s))
        seconds = time.perf_counter() - t0
        ref = generate_dataset(GenerateConfig(**base, substeps=s * finer))
        pos = identify.fit(generate_dataset(GenerateConfig(**base, substeps=s,
                                                           differentiate="savgol")), "rigid")
        rows.append({
            "substeps": s, "reference_substeps": s * finer,
            "max_abs_dq": np.abs(ds.q - ref.q).max(axis=0).tolist(),
            "central_difference_rms": consistency(ds).tolist(),
            "savgol_fit": {"m1": pos.m1, "m2": pos.m2, "g": pos.g},
            "savgol_rel_error": [pos.m1 / 1.0 - 1, pos.m2 / 1.5 - 1, pos.g / 9.81 - 1],
            "seconds": seconds,
        })
    return rows


if __name__ == "__main__":  # python -m spinbot.bench: the README's convergence table
    for r in convergence():
        dq = ", ".join(f"{v:.1e}" for v in r["max_abs_dq"])
        cd = ", ".join(f"{v:.2%}" for v in r["central_difference_rms"])
        er = ", ".join(f"{v:+.2%}" for v in r["savgol_rel_error"])
        print(f"| {r['substeps']} | {r['reference_substeps']} | {dq} | {cd} | {er} | "
              f"{r['seconds']:.2f} s |")
