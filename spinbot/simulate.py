"""Batched Spinbot simulation under PD control with gravity compensation, logged at 500 Hz.

The PD law runs inside MuJoCo's step (affine actuators, see ``spinbot.xml``), so whole
datasets are produced by ``mujoco.batch.Batch.rollout`` across many simulations with no
Python per physics step. Each logged sample holds the state *before* a step and that step's
acceleration and actuator force, all from one ``mj_forward``, so that for every sample

    u = inverse_dynamics(q, qd, qdd)      (+ damping and friction terms when enabled)
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Iterator
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass, field

import mujoco
import numpy as np
from mujoco import batch as mjbatch
from scipy.signal import savgol_filter

from robokit.errors import InputError
from spinbot.dataset import Dataset
from spinbot.dynamics import gravity_compensation
from spinbot.model import JOINTS, build_model, joint_ranges, read_params
from spinbot.trajectories import FAMILIES, Excitation, make_excitation

NOISE_KEYS = ("q", "qd", "qdd", "u")
#: samples per simulated chunk (memory ~ 200 bytes a sample)
CHUNK_SAMPLES = 1 << 20
_SENSORS = tuple(f"{j}_pos" for j in JOINTS) + tuple(f"{j}_vel" for j in JOINTS)


@dataclass(frozen=True)
class GenerateConfig:
    """What to generate. Model parameters are separate (``overrides``).

    Attributes:
      samples: logged samples per trajectory (500 Hz, one every 2 ms).
      trajectories: number of independent trajectories (simulations).
      trajectory: desired-trajectory family, one of FAMILIES.
      seed: seed of the numpy Generator for trajectories and noise.
      noise: Gaussian sensor noise std per signal group {q [m|rad], qd, qdd, u [N|N m]}.
      differentiate: 'none' logs MuJoCo's qd, qdd; 'savgol' derives them from the (noisy)
        positions with a Savitzky-Golay filter, as on a real robot.
      savgol_window: filter window [samples], odd.
      savgol_order: filter polynomial order.
      fmax: highest excitation frequency [Hz].
      margin: fraction of each joint range kept free at both ends by the trajectory.
      threads: simulation threads (0: all CPUs). Results do not depend on it.
      overrides: model parameter overrides (see spinbot.model.apply_overrides).
    """

    samples: int = 100
    trajectories: int = 1
    trajectory: str = "sinusoids"
    seed: int = 0
    noise: dict = field(default_factory=dict)
    differentiate: str = "none"
    savgol_window: int = 21
    savgol_order: int = 3
    fmax: float = 1.0
    margin: float = 0.15
    threads: int = 0
    overrides: dict = field(default_factory=dict)

    def __post_init__(self):
        if self.samples < 1:
            raise InputError(f"samples must be >= 1, got {self.samples}")
        if self.trajectories < 1:
            raise InputError(f"trajectories must be >= 1, got {self.trajectories}")
        if self.trajectory not in FAMILIES:
            raise InputError(
                f"unknown trajectory {self.trajectory!r}; choose one of {', '.join(FAMILIES)}"
            )
        bad = set(self.noise) - set(NOISE_KEYS)
        if bad:
            raise InputError(f"unknown noise keys {sorted(bad)}; valid: {', '.join(NOISE_KEYS)}")
        for k, v in self.noise.items():
            if not (math.isfinite(v) and v >= 0):
                raise InputError(f"noise {k} must be a finite std >= 0, got {v}")
        if self.differentiate not in ("none", "savgol"):
            raise InputError(f"differentiate must be 'none' or 'savgol', got {self.differentiate!r}")
        if self.differentiate == "savgol":
            w, o = self.savgol_window, self.savgol_order
            if w % 2 == 0 or w < 3 or o >= w or o < 2:
                raise InputError(f"savgol window must be odd >= 3 and > order >= 2, got {w}, {o}")
            if self.samples < w:
                raise InputError(f"savgol needs at least {w} samples per trajectory")
        if not (math.isfinite(self.fmax) and self.fmax > 0):
            raise InputError(f"fmax must be a positive frequency [Hz], got {self.fmax}")
        if not 0 <= self.margin < 0.5:
            raise InputError(f"margin must be in [0, 0.5), got {self.margin}")
        if self.threads < 0:
            raise InputError(f"threads must be >= 0, got {self.threads}")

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


class Simulator:
    """Runs batches of PD-tracking simulations of one compiled model.

    ``run(exc, t0, nstep)`` continues each simulation for nstep steps and returns the
    logged signals; state persists between calls, so long trajectories run in pieces.
    """

    def __init__(self, model: mujoco.MjModel, nsim: int, threads: int = 0):
        self.model = model
        self.params = read_params(model)
        if self.params.friction == (0.0, 0.0, 0.0):
            # no frictionloss: the only constraints would be joint limits, which the
            # trajectories keep clear of (checked after each run); skipping the constraint
            # pipeline makes the step cheaper
            model.opt.disableflags |= mujoco.mjtDisableBit.mjDSBL_CONSTRAINT
        self.batch = mjbatch.Batch(model, nsim=nsim, nthread=threads)
        self._sens = [model.sensor(s).adr[0] for s in _SENSORS]
        self._kp = np.asarray(self.params.kp)
        self._kd = np.asarray(self.params.kd)
        self._gcomp = gravity_compensation(self.params)

    def reset(self, q0: np.ndarray, qd0: np.ndarray, ids: np.ndarray | None = None) -> None:
        ids = np.arange(q0.shape[0]) if ids is None else np.asarray(ids)
        self.batch.reset(ids=ids, stage=mujoco.mjtStage.mjSTAGE_NONE)
        self.batch.qpos[ids] = q0
        self.batch.qvel[ids] = qd0

    def run(self, q_des: np.ndarray, qd_des: np.ndarray, ids: np.ndarray | None = None,
            out: dict[str, np.ndarray] | None = None) -> dict[str, np.ndarray]:
        """Step simulations ``ids`` (default 0..B-1) along desired (B, n, 3) trajectories,
        one step a sample; ``out`` may give C-contiguous buffers for 'sensordata', 'qacc' and
        'actuator_force' of shape (B, n, ...) to record into."""
        b, n, _ = q_des.shape
        ids = np.arange(b) if ids is None else np.asarray(ids)
        ctrl = self._kp * q_des
        ctrl += self._kd * qd_des
        ctrl += self._gcomp
        rec = self.batch.rollout(n, control=ctrl, record=("sensordata", "qacc", "actuator_force"),
                                 ids=ids, out=out)
        status = self.batch.status[ids]
        if np.any(status != 0):
            bad = int(ids[np.flatnonzero(status)[0]])
            raise InputError(
                f"simulation {bad} failed: {self.batch.error(bad) or 'MuJoCo warning'}"
            )
        return rec

    def split(self, rec: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
        """Views q, qd, qdd, u (B, n, 3) of recorded buffers (no copies)."""
        sens = rec["sensordata"]
        p, v = self._sens[0], self._sens[3]
        return {"q": sens[..., p : p + 3], "qd": sens[..., v : v + 3],
                "qdd": rec["qacc"][..., :3], "u": rec["actuator_force"]}


def generate(config: GenerateConfig, progress: bool = False) -> Iterator[Dataset]:
    """Yield the dataset in chunks of whole trajectories (at most ~CHUNK_SAMPLES samples).

    The chunking depends only on the configuration, so results are identical for any
    thread count.
    """
    model = build_model(**config.overrides, scene=False)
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
    nsens = model.nsensordata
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
            bufs = {"sensordata": np.empty((b, config.samples, nsens)),
                    "qacc": np.empty((b, config.samples, model.nv)),
                    "actuator_force": np.empty((b, config.samples, model.nu))}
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
            _check_ranges(log["q"], full_range)
            _postprocess(log, config, rng, dt)
            n = config.samples
            yield Dataset(
                t=np.tile(t_all, b),
                traj=np.repeat(ids, n),
                q=log["q"].reshape(b * n, 3),
                qd=log["qd"].reshape(b * n, 3),
                qdd=log["qdd"].reshape(b * n, 3),
                u=log["u"].reshape(b * n, 3),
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
    cat = {k: np.concatenate([getattr(c, k) for c in chunks]) for k in
           ("t", "traj", "q", "qd", "qdd", "u")}
    return Dataset(**cat, meta=chunks[0].meta)


def _subset(exc: Excitation, ids: np.ndarray) -> Excitation:
    return dataclasses.replace(exc, amp=exc.amp[ids], freq=exc.freq[ids], phase=exc.phase[ids])


def _check_ranges(q: np.ndarray, rng: np.ndarray) -> None:
    lo, hi = q.min(axis=(0, 1)), q.max(axis=(0, 1))
    for j in range(3):
        if lo[j] < rng[j, 0] or hi[j] > rng[j, 1]:
            raise InputError(
                f"joint {JOINTS[j]} left its range {list(rng[j])} ([{lo[j]:.3f}, {hi[j]:.3f}]);"
                " lower --fmax or raise --margin"
            )


def _postprocess(log: dict, config: GenerateConfig, rng: np.random.Generator, dt: float) -> None:
    """Sensor noise, then (optionally) velocities and accelerations from noisy positions."""
    for key in NOISE_KEYS:
        sigma = float(config.noise.get(key, 0.0))
        if sigma > 0:
            log[key] = log[key] + rng.normal(0.0, sigma, log[key].shape)
    if config.differentiate == "savgol":
        w, o = config.savgol_window, config.savgol_order
        log["qd"] = savgol_filter(log["q"], w, o, deriv=1, delta=dt, axis=1, mode="interp")
        log["qdd"] = savgol_filter(log["q"], w, o, deriv=2, delta=dt, axis=1, mode="interp")


def metadata(config: GenerateConfig, params) -> dict:
    """Everything needed to reproduce a dataset."""
    import importlib.metadata as im
    import platform

    def ver(pkg):
        try:
            return im.version(pkg)
        except im.PackageNotFoundError:
            return None

    return {
        "generator": "spinbot generate",
        "log_dt": params.timestep,
        "log_rate_hz": 1.0 / params.timestep,
        "params": params.as_dict(),
        "controller": "PD + gravity compensation: u = kp (q_des - q) + kd (qd_des - qd) + g_comp",
        "config": {
            k: v for k, v in dataclasses.asdict(config).items() if k not in ("threads",)
        },
        "versions": {
            "hw5-robot-learning": ver("hw5-robot-learning"),
            "mujoco": mujoco.__version__,
            "numpy": np.__version__,
            "python": platform.python_version(),
        },
    }
