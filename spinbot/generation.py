"""Synthetic Spinbot datasets: desired trajectories -> batched simulation -> sensor model.

:class:`GenerateConfig` declares every option of ``spinbot generate`` once (help, units,
choices; validation in ``__post_init__``); :func:`generate` yields the dataset in chunks of
whole trajectories, identical for any thread count.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Iterator
from dataclasses import dataclass

import mujoco
import numpy as np

from robokit.config import check_fields, option
from robokit.errors import InputError
from spinbot import sensors
from spinbot.dataset import Dataset
from spinbot.model import JOINTS, ModelOverrides, build_model, joint_ranges, read_params
from spinbot.simulator import Simulator, Unstable, check_trajectories
from spinbot.trajectories import FAMILIES, Excitation, make_excitation

#: samples per simulated chunk (memory ~ 200 bytes a sample)
CHUNK_SAMPLES = 1 << 20
#: RK4 steps per control period at most (a convergence study needs tens; this bounds the work)
MAX_SUBSTEPS = 1000
#: the physics backends: MuJoCo's C engine, or MuJoCo Warp (spinbot.warp_backend)
BACKENDS = ("cpu", "warp")


@dataclass(frozen=True)
class GenerateConfig:
    """What to generate. Model parameters are in ``overrides`` (a :class:`ModelOverrides`)."""

    samples: int = option(100, help="logged samples per trajectory (one per control period)",
                          unit="samples", integer=True, low=1)
    trajectories: int = option(1, help="independent trajectories (simulations)", integer=True,
                               low=1)
    trajectory: str = option("sinusoids", help="desired-trajectory family", choices=FAMILIES)
    seed: int = option(0, help="seed of the random generator (trajectories and noise), >= 0",
                       integer=True, low=0)
    noise: dict = option(factory=dict, parse=sensors.parse_noise, metavar="SIGMA|KEY=SIGMA,...",
                         help="Gaussian sensor noise std: one value for all signals, or per "
                              "group q [m|rad], qd, qdd, u [N|N m], e.g. u=0.1,q=1e-4",
                         default_text="none")
    differentiate: str = option("none", choices=sensors.DIFFERENTIATE,
                                help="savgol: derive qd, qdd from the (noisy) positions by a "
                                     "Savitzky-Golay filter, as on a real robot")
    savgol_window: int = option(21, help="Savitzky-Golay window, odd", unit="samples",
                                integer=True, low=1)
    savgol_order: int = option(3, help="Savitzky-Golay polynomial order", integer=True, low=0)
    fmax: float = option(1.0, help="highest excitation frequency", unit="Hz", low=0,
                         low_open=True)
    margin: float = option(0.15, help="fraction of each joint range the desired trajectory "
                                      "keeps free at both ends, in [0, 0.5)", unit="1", low=0,
                           high=0.5, high_open=True)
    threads: int = option(0, help="simulation threads (0: all CPUs); results do not depend on it",
                          integer=True, low=0)
    substeps: int = option(1, help="RK4 steps per control period (the torque is held over the "
                                   f"period), at most {MAX_SUBSTEPS}; 1 is converged, more is for "
                                   "convergence studies", integer=True, low=1, high=MAX_SUBSTEPS)
    backend: str = option("cpu", choices=BACKENDS,
                          help="physics: cpu (mujoco.batch, float64) or warp (MuJoCo Warp on "
                               "its default device, a GPU if there is one, float32; needs the "
                               "[gpu] extra)")
    overrides: ModelOverrides = option(factory=ModelOverrides, cli=False,
                                       help="model parameter overrides")

    def __post_init__(self):
        check_fields(self)
        for name, choices in (("trajectory", FAMILIES), ("differentiate", sensors.DIFFERENTIATE),
                              ("backend", BACKENDS)):
            if getattr(self, name) not in choices:
                raise InputError(f"{name} must be one of {', '.join(choices)}, got "
                                 f"{getattr(self, name)!r}")
        object.__setattr__(self, "noise", sensors.check_noise(self.noise))
        if self.differentiate == "savgol":
            sensors.check_savgol(self.savgol_window, self.savgol_order)
            if self.samples < self.savgol_window:
                raise InputError(f"savgol needs at least {self.savgol_window} samples per "
                                 f"trajectory (the window), got {self.samples}")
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
    thread count. Raises InputError before simulating if the controller cannot be stable or
    the work cannot fit in memory, and naming the trajectory and time if a simulation
    becomes unstable; nothing unstable is ever yielded.

    Longer than most functions here on purpose: it is the one loop over chunks (simulate,
    check, sense, yield, with the progress bar and the signal checks); its steps are this
    module's functions.
    """
    _check_config(config)
    model = build_model(config.overrides, scene=False)
    params = read_params(model)
    dt = float(model.opt.timestep)
    check_feasible(config, model, params)
    limits = trajectory_limits(model, config.margin)
    rng = np.random.default_rng(config.seed)
    duration = config.samples * dt
    exc_all = make_excitation(
        config.trajectory, config.trajectories, duration, limits, rng, fmax=config.fmax
    )
    per_chunk = _per_chunk(config)
    steps_per_piece = max(1, min(config.samples, chunk_samples(config.backend) // per_chunk))
    sim = make_simulator(config.backend, model, per_chunk, config.threads, config.substeps)
    full_range = joint_ranges(model)
    meta = metadata(config, params, sim.controller)

    bar = None
    if progress:
        from tqdm import tqdm

        bar = tqdm(total=config.total, unit="sample", unit_scale=True, desc="generate")
    try:
        for first in range(0, config.trajectories, per_chunk):
            ids = np.arange(first, min(first + per_chunk, config.trajectories))
            exc = _subset(exc_all, ids)
            t_all = np.arange(config.samples) * dt
            q0, qd0 = exc.evaluate(t_all[:1], dt)
            sim.reset(q0[:, 0], qd0[:, 0])
            b, n = len(ids), config.samples
            log = sim.buffers(b, n)
            des = {"q_des": np.empty((b, n, 3)), "qd_des": np.empty((b, n, 3))}
            for s in range(0, n, steps_per_piece):
                t = t_all[s : s + steps_per_piece]
                whole = len(t) == n
                piece = {**log, **des} if whole else {
                    k: np.empty((b, len(t), 3)) for k in (*log, *des)}

                def desired(lo, hi, t=t, exc=exc, piece=piece):  # by each simulation thread
                    return _subset(exc, np.arange(lo, hi)).evaluate(
                        t, dt, out=(piece["q_des"][lo:hi], piece["qd_des"][lo:hi]))
                try:
                    sim.run(desired, out=piece, batch=b, samples=len(t))
                except Unstable as exc_:
                    raise _unstable(exc_, first, (s + exc_.sample) * dt, config) from None
                if not whole:  # a long trajectory simulated in several pieces
                    for k, v in piece.items():
                        (log if k in log else des)[k][:, s : s + len(t)] = v
                if bar is not None:
                    bar.update(b * len(t))
            try:
                check_trajectories(log, full_range, dt, first)
            except Unstable as exc_:
                raise _unstable(exc_, first, exc_.sample * dt, config) from None
            sensors.apply(log, config.noise, rng, dt, config.differentiate,
                          config.savgol_window, config.savgol_order)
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
        if bar is not None:
            bar.close()


def _check_config(config) -> None:
    if not isinstance(config, GenerateConfig):
        raise InputError(f"expected a spinbot.generation.GenerateConfig, got "
                         f"{type(config).__name__}")


def chunk_samples(backend: str) -> int:
    """Samples simulated at once: ~1 M on the CPU, 8x more on Warp (more worlds per call)."""
    return CHUNK_SAMPLES * (8 if backend == "warp" else 1)


def _per_chunk(config: GenerateConfig) -> int:
    """Trajectories simulated at once (depends on the configuration only)."""
    return max(1, min(config.trajectories, chunk_samples(config.backend) // config.samples))


def make_simulator(backend: str, model: mujoco.MjModel, nsim: int, threads: int = 0,
                   substeps: int = 1):
    """The simulator of a backend: ``cpu`` (:class:`spinbot.simulator.Simulator`) or ``warp``
    (:class:`spinbot.warp_backend.WarpSimulator`, imported only here)."""
    if backend == "warp":
        from spinbot.warp_backend import WarpSimulator

        return WarpSimulator(model, nsim=nsim, threads=threads, substeps=substeps)
    return Simulator(model, nsim=nsim, threads=threads, substeps=substeps)


def _unstable(exc: Unstable, first: int, t: float, config: GenerateConfig) -> InputError:
    return InputError(
        f"trajectory {first + exc.row}: the simulation is unstable at t = {t:.4g} s "
        f"({exc.what}, joint {JOINTS[exc.joint]}); nothing was written. Bring the model "
        "parameters you changed (" + (", ".join(_flags(config)) or "none") + ") back towards "
        "the model's values, or lower --fmax")


def _flags(config: GenerateConfig) -> list[str]:
    names = {"g": "--gravity"}
    return [names.get(k, "--" + k.replace("_", "-")) for k in config.overrides.given()]


#: bytes held per sample while a chunk is simulated and written (signals, desired, buffers)
BYTES_PER_SAMPLE = 8 * 3 * 14


def memory_estimate(config: GenerateConfig) -> int:
    """Bytes the generation holds at once (one chunk of trajectories)."""
    return _per_chunk(config) * config.samples * BYTES_PER_SAMPLE


def check_feasible(config: GenerateConfig, model: mujoco.MjModel, params) -> None:
    """InputError before any work when the configuration cannot work: memory it cannot have,
    an excitation above the controller's Nyquist frequency, torques MuJoCo refuses, or a
    digital loop that cannot be stable."""
    from robokit import memory

    _check_config(config)
    need = memory_estimate(config)
    avail = memory.available_bytes()
    if need > avail:
        raise InputError(
            f"{config.samples} samples per trajectory need about {need / 2**30:.3g} GiB at once "
            f"(one trajectory is simulated whole), more than the {avail / 2**30:.3g} GiB "
            "available; use fewer --samples and more --trajectories")
    nyquist = 0.5 / params.timestep
    if config.fmax >= nyquist:
        raise InputError(
            f"fmax {config.fmax:g} Hz is at or above the Nyquist frequency of the "
            f"{1 / params.timestep:g} Hz controller ({nyquist:g} Hz); lower --fmax")
    from spinbot.controller import check_stable
    from spinbot.dynamics import gravity_compensation
    from spinbot.simulator import MJ_MAXVAL

    gc = float(gravity_compensation(params)[0])
    if not gc <= MJ_MAXVAL:
        raise InputError(
            f"the weight to carry, (m1 + m2) g = {gc:.3g} N, exceeds the largest force MuJoCo "
            f"applies ({MJ_MAXVAL:g} N); lower --gravity, --m1 or --m2")
    check_stable(model, params)


def generate_dataset(config: GenerateConfig) -> Dataset:
    """The whole dataset in memory (for modest sizes)."""
    _check_config(config)
    chunks = list(generate(config))
    if len(chunks) == 1:
        return chunks[0]
    return Dataset.concatenate(chunks)


def replay(ds: Dataset, overrides: ModelOverrides | dict | None = None, threads: int = 0,
           substeps: int = 1) -> Dataset:
    """Simulate the dataset's desired trajectory on a (possibly different) model.

    Each trajectory of ``ds`` starts from its first logged state and tracks its recorded
    ``q_des``, ``qd_des`` under the digital controller of the model built with ``overrides``
    (``None``: the Spinbot as shipped). Returns the noise-free log, sample for sample aligned
    with ``ds`` (same ``t`` and ``traj``). This is the simulation the instrumental-variable
    identification needs: the regressors of the identified model driven by the same reference.
    """
    if not isinstance(ds, Dataset):
        raise InputError(f"replay needs a spinbot.dataset.Dataset, got {type(ds).__name__}")
    if not ds.has_desired:
        raise InputError("the dataset has no desired trajectory (q_des, qd_des) to replay; "
                         "datasets from spinbot generate record it")
    model = build_model(ModelOverrides.coerce(overrides), scene=False)
    params = read_params(model)
    from spinbot.controller import check_stable

    check_stable(model, params)
    out = {k: np.empty_like(ds.q) for k in ("q", "qd", "qdd", "u")}
    trajs = ds.trajectories()
    rows = {int(tr): np.flatnonzero(ds.traj == tr) for tr in trajs}
    by_len: dict[int, list[int]] = {}
    for tr, idx in rows.items():
        by_len.setdefault(len(idx), []).append(tr)
    full_range = joint_ranges(model)
    for n, group in sorted(by_len.items()):
        idx = np.stack([rows[tr] for tr in group])  # (B, n) rows of the dataset
        sim = Simulator(model, nsim=len(group), threads=threads, substeps=substeps)
        sim.reset(ds.q[idx[:, 0]], ds.qd[idx[:, 0]])
        try:
            log = sim.run(ds.q_des[idx], ds.qd_des[idx])
            check_trajectories(log, full_range, params.timestep)
        except Unstable as exc:
            raise InputError(f"replaying trajectory {group[exc.row]}: the simulation is unstable "
                             f"at sample {exc.sample} ({exc.what}); the model parameters are "
                             "far from the data's") from None
        for k in out:
            out[k][idx] = log[k]
    meta = dict(ds.meta, replay=metadata_model(params, sim.controller, substeps))
    return Dataset(t=ds.t.copy(), traj=ds.traj.copy(), meta=meta, q_des=ds.q_des.copy(),
                   qd_des=ds.qd_des.copy(), **out)


def metadata_model(params, controller, substeps: int) -> dict:
    """The model, controller and integrator a log was simulated with."""
    return {"params": params.as_dict(), "controller": controller.describe(),
            "integrator": f"RK4, {substeps} step(s) per control period"}


def _subset(exc: Excitation, ids: np.ndarray) -> Excitation:
    return dataclasses.replace(exc, amp=exc.amp[ids], freq=exc.freq[ids], phase=exc.phase[ids])


def metadata(config: GenerateConfig, params, controller=None) -> dict:
    """Everything needed to reproduce a dataset."""
    import importlib.metadata as im
    import platform

    from robokit.config import to_dict
    from spinbot.controller import PDController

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
        "controller": (controller or PDController(params)).describe(),
        "integrator": f"RK4, {config.substeps} step(s) per control period"
                      + (", MuJoCo Warp (float32)" if config.backend == "warp" else ""),
        "config": cfg,
        "versions": {
            "hw5-robot-learning": ver("hw5-robot-learning"),
            "mujoco": mujoco.__version__,
            "numpy": np.__version__,
            "python": platform.python_version(),
        },
    }
