"""Synthetic Spinbot datasets: desired trajectories -> batched simulation -> sensor model.

:class:`GenerateConfig` declares every option of ``spinbot generate`` once (help, units,
choices; validation in ``__post_init__``); :func:`generate` yields the dataset in chunks of
whole trajectories, identical for any thread count.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Iterator
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass

import mujoco
import numpy as np

from robokit.config import option
from robokit.errors import InputError
from spinbot import sensors
from spinbot.dataset import Dataset
from spinbot.model import ModelOverrides, build_model, joint_ranges, read_params
from spinbot.simulator import Simulator, check_ranges
from spinbot.trajectories import FAMILIES, Excitation, make_excitation

#: samples per simulated chunk (memory ~ 200 bytes a sample)
CHUNK_SAMPLES = 1 << 20


def _positive_int(name: str, v) -> None:
    if isinstance(v, bool) or not isinstance(v, (int, np.integer)) or v < 1:
        raise InputError(f"{name} must be an integer >= 1, got {v!r}")


@dataclass(frozen=True)
class GenerateConfig:
    """What to generate. Model parameters are in ``overrides`` (a :class:`ModelOverrides`)."""

    samples: int = option(100, help="logged samples per trajectory (one per control period)",
                          unit="samples")
    trajectories: int = option(1, help="independent trajectories (simulations)")
    trajectory: str = option("sinusoids", help="desired-trajectory family", choices=FAMILIES)
    seed: int = option(0, help="seed of the random generator (trajectories and noise), >= 0")
    noise: dict = option(factory=dict, parse=sensors.parse_noise, metavar="SIGMA|KEY=SIGMA,...",
                         help="Gaussian sensor noise std: one value for all signals, or per "
                              "group q [m|rad], qd, qdd, u [N|N m], e.g. u=0.1,q=1e-4",
                         default_text="none")
    differentiate: str = option("none", choices=sensors.DIFFERENTIATE,
                                help="savgol: derive qd, qdd from the (noisy) positions by a "
                                     "Savitzky-Golay filter, as on a real robot")
    savgol_window: int = option(21, help="Savitzky-Golay window, odd", unit="samples")
    savgol_order: int = option(3, help="Savitzky-Golay polynomial order")
    fmax: float = option(1.0, help="highest excitation frequency", unit="Hz")
    margin: float = option(0.15, help="fraction of each joint range the desired trajectory "
                                      "keeps free at both ends, in [0, 0.5)", unit="1")
    threads: int = option(0, help="simulation threads (0: all CPUs); results do not depend on it")
    overrides: ModelOverrides = option(factory=ModelOverrides, cli=False,
                                       help="model parameter overrides")

    def __post_init__(self):
        _positive_int("samples", self.samples)
        _positive_int("trajectories", self.trajectories)
        if self.trajectory not in FAMILIES:
            raise InputError(
                f"unknown trajectory {self.trajectory!r}; choose one of {', '.join(FAMILIES)}"
            )
        if isinstance(self.seed, bool) or not isinstance(self.seed, (int, np.integer)) or (
                self.seed < 0):
            raise InputError(f"seed must be an integer >= 0, got {self.seed!r}")
        object.__setattr__(self, "noise", sensors.check_noise(self.noise))
        if self.differentiate not in sensors.DIFFERENTIATE:
            raise InputError(f"differentiate must be one of {', '.join(sensors.DIFFERENTIATE)}, "
                             f"got {self.differentiate!r}")
        if self.differentiate == "savgol":
            sensors.check_savgol(self.savgol_window, self.savgol_order)
            if self.samples < self.savgol_window:
                raise InputError(f"savgol needs at least {self.savgol_window} samples per "
                                 f"trajectory (the window), got {self.samples}")
        if not (isinstance(self.fmax, (int, float)) and np.isfinite(self.fmax)
                and self.fmax > 0):
            raise InputError(f"fmax must be a positive frequency [Hz], got {self.fmax!r}")
        if not (isinstance(self.margin, (int, float)) and 0 <= self.margin < 0.5):
            raise InputError(f"margin must be in [0, 0.5), got {self.margin!r}")
        if isinstance(self.threads, bool) or not isinstance(self.threads, (int, np.integer)) or (
                self.threads < 0):
            raise InputError(f"threads must be an integer >= 0 (0: all CPUs), got {self.threads!r}")
        object.__setattr__(self, "overrides", ModelOverrides.coerce(self.overrides))

    @property
    def total(self) -> int:
        return self.samples * self.trajectories


def trajectory_limits(model: mujoco.MjModel, margin: float) -> np.ndarray:
    """The box (3, 2) the desired positions stay in: the joint ranges shrunk by ``margin``."""
    rng = joint_ranges(model)
    width = rng[:, 1] - rng[:, 0]
    lim = np.stack([rng[:, 0] + margin * width, rng[:, 1] - margin * width], axis=1)
    if lim[2, 0] <= 0:
        raise InputError(f"q3 range {list(lim[2])} reaches 0: the inertia about q2 vanishes")
    return lim


def generate(config: GenerateConfig, progress: bool = False) -> Iterator[Dataset]:
    """Yield the dataset in chunks of whole trajectories (at most ~CHUNK_SAMPLES samples).

    The chunking depends only on the configuration, so results are identical for any
    thread count.
    """
    model = build_model(config.overrides, scene=False)
    params = read_params(model)
    dt = float(model.opt.timestep)
    limits = trajectory_limits(model, config.margin)
    rng = np.random.default_rng(config.seed)
    duration = config.samples * dt
    exc_all = make_excitation(
        config.trajectory, config.trajectories, duration, limits, rng, fmax=config.fmax
    )
    per_chunk = max(1, min(config.trajectories, CHUNK_SAMPLES // config.samples))
    steps_per_piece = max(1, min(config.samples, CHUNK_SAMPLES // per_chunk))
    sim = Simulator(model, nsim=per_chunk, threads=config.threads)
    full_range = joint_ranges(model)
    meta = metadata(config, params)

    bar = None
    if progress:
        from tqdm import tqdm

        bar = tqdm(total=config.total, unit="sample", unit_scale=True, desc="generate")
    pool = ThreadPoolExecutor(max_workers=1)
    try:
        for first in range(0, config.trajectories, per_chunk):
            ids = np.arange(first, min(first + per_chunk, config.trajectories))
            exc = _subset(exc_all, ids)
            t_all = np.arange(config.samples) * dt
            q0, qd0 = exc.evaluate(t_all[:1])
            sim.reset(q0[:, 0], qd0[:, 0])
            b = len(ids)
            bufs = sim.buffers(b, config.samples)
            des = {"q_des": np.empty((b, config.samples, 3)),
                   "qd_des": np.empty((b, config.samples, 3))}
            for s in range(0, config.samples, steps_per_piece):
                t = t_all[s : s + steps_per_piece]
                # groups of simulations: the next group's desired trajectories are evaluated
                # in numpy while MuJoCo's threads simulate this one (both release the GIL),
                # and each group records straight into its contiguous rows of the buffers
                groups = np.array_split(np.arange(b), min(4, b))
                piece = bufs if len(t) == config.samples else None
                if piece is None:
                    piece = {k: np.empty((b, len(t), v.shape[2])) for k, v in bufs.items()}
                nxt = _subset(exc, groups[0]).evaluate(t)
                for gi, g in enumerate(groups):
                    out = {k: v[g[0] : g[-1] + 1] for k, v in piece.items()}
                    des["q_des"][g[0] : g[-1] + 1, s : s + len(t)] = nxt[0]
                    des["qd_des"][g[0] : g[-1] + 1, s : s + len(t)] = nxt[1]
                    running = pool.submit(sim.run, *nxt, g, out)
                    if gi + 1 < len(groups):
                        nxt = _subset(exc, groups[gi + 1]).evaluate(t)
                    running.result()
                if piece is not bufs:  # a long trajectory simulated in several pieces
                    for k, v in piece.items():
                        bufs[k][:, s : s + len(t)] = v
                if bar is not None:
                    bar.update(b * len(t))
            log = sim.split(bufs)
            check_ranges(log["q"], full_range)
            sensors.apply(log, config.noise, rng, dt, config.differentiate,
                          config.savgol_window, config.savgol_order)
            n = config.samples
            yield Dataset(
                t=np.tile(t_all, b),
                traj=np.repeat(ids, n),
                q=log["q"].reshape(b * n, 3),
                qd=log["qd"].reshape(b * n, 3),
                qdd=log["qdd"].reshape(b * n, 3),
                u=log["u"].reshape(b * n, 3),
                q_des=des["q_des"].reshape(b * n, 3),
                qd_des=des["qd_des"].reshape(b * n, 3),
                meta=meta,
            )
    finally:
        pool.shutdown(wait=True)
        if bar is not None:
            bar.close()


def generate_dataset(config: GenerateConfig) -> Dataset:
    """The whole dataset in memory (for modest sizes)."""
    chunks = list(generate(config))
    if len(chunks) == 1:
        return chunks[0]
    return Dataset.concatenate(chunks)


def _subset(exc: Excitation, ids: np.ndarray) -> Excitation:
    return dataclasses.replace(exc, amp=exc.amp[ids], freq=exc.freq[ids], phase=exc.phase[ids])


def metadata(config: GenerateConfig, params) -> dict:
    """Everything needed to reproduce a dataset."""
    import importlib.metadata as im
    import platform

    from robokit.config import to_dict
    from spinbot.controller import DESCRIPTION

    def ver(pkg):
        try:
            return im.version(pkg)
        except im.PackageNotFoundError:
            return None

    cfg = to_dict(config)
    cfg.pop("threads")
    return {
        "generator": "spinbot generate",
        "log_dt": params.timestep,
        "log_rate_hz": 1.0 / params.timestep,
        "params": params.as_dict(),
        "controller": DESCRIPTION,
        "config": cfg,
        "versions": {
            "hw5-robot-learning": ver("hw5-robot-learning"),
            "mujoco": mujoco.__version__,
            "numpy": np.__version__,
            "python": platform.python_version(),
        },
    }
