"""How a throw is simulated: the plain runs, and the schemes that turn runs into converged numbers.

A *run* is one real MuJoCo simulation of a batch of throws: a model (its integrator and
timestep), the controls held over each 0.01 s control step (the PD's ``ctrl`` and the weld's
``eq_active``), an initial state, and MuJoCo's state recorded at every control sample. A
*backend* makes runs (:class:`CpuBackend`: ``mujoco.batch``; ``thrower.warp_backend``: MuJoCo
Warp). The physics settings (``ThrowConfig.physics``) combine runs:

- ``fast``: one implicitfast run at 3 substeps.
- ``reference``: one RK4 run at 32 substeps, converged (it agrees with RK4 at 64 substeps to
  about 1e-5 mm and 1e-7 of the reward; ``models/thrower/README.md``).
- ``accurate`` (the default): five runs, each a real MuJoCo simulation.

  1. Up to the release window, two implicitfast runs (s and s // 2 substeps, :func:`accurate_pairs`)
     whose *states* are Richardson-extrapolated sample by sample (the effort is computed from
     the extrapolated states: its error then falls from 5 % to 0.3 %).
  2. An RK4 run over the last :data:`WINDOW` control steps before the release, started from
     the extrapolated state (the weld's 10 ms dynamics decide the ball's release velocity, and a
     first-order integrator does not resolve them). The ball's free flight after the release is
     in closed form from this run's release state.
  3. From that release state to the end, a second extrapolated pair half as fine (s // 2 and
     s // 4 substeps), for the effort of the arm after the release: the weld is off, the motion
     is smooth, and 1 substep extrapolates well there.

  The whole-motion run at s substeps that ``ThrowTask.rollout`` reports as the trajectories is
  not part of it: ``rewards`` does not make it, ``rollout`` makes it and uses its first samples
  for run 1 (the same numbers, bit for bit).
"""

from __future__ import annotations

import copy
import itertools
import threading
from dataclasses import dataclass

import mujoco
import numpy as np

from robokit.mujoco_warnings import native_warnings_off

WINDOW = 4
"""Control steps before the release that ``accurate`` re-simulates with RK4 (the weld's time
constant is 0.01 s, so 40 ms forget the extrapolated ball-in-hand state to a few percent)."""
WINDOW_SUBSTEPS = 5
"""RK4 substeps of the release window (RK4 is unstable below 4 here: h kd / I_min > 2.8)."""
REFERENCE_SUBSTEPS = 32
"""Substeps of ``physics='reference'`` (RK4)."""
PART_ROWS = 32
"""The fewest throws :func:`split_rows` gives a part (a thread) of their own."""
CHUNK = 256
"""Throws per ``Batch.rollout`` call: between calls Python runs, so a SIGINT or SIGTERM is
honoured within one chunk (results are bit-identical for any split)."""


@dataclass(frozen=True)
class Simulation:
    """One run of B throws, sampled at the control rate (n + 1 samples, index 0 = the start)."""

    qpos: np.ndarray  # (B, n + 1, nq)
    qvel: np.ndarray  # (B, n + 1, nv)
    unstable: np.ndarray  # (B,) MuJoCo's warnings, non-finite or runaway states


@dataclass(frozen=True)
class Terms:
    """What the reward and the result read from a run's (or an extrapolated) state."""

    q: np.ndarray  # (B, steps, 2) [rad]
    qd: np.ndarray  # (B, steps, 2) [rad/s]
    u: np.ndarray  # (B, steps, 2) [N m]
    effort: np.ndarray  # (B,) sum of |u|^2 [N^2 m^2]
    ball_pos: np.ndarray  # (B, steps, 2) [m]
    ball_vel: np.ndarray  # (B, steps, 2) [m/s]


@dataclass(frozen=True)
class Run:
    """A model to run: ``substeps`` physics steps per control step."""

    model: mujoco.MjModel
    substeps: int


@dataclass(frozen=True)
class Leg:
    """One run of a physics setting: ``run`` over control steps ``start .. stop``."""

    run: Run
    start: int
    stop: int


def accurate_legs(m: mujoco.MjModel, sub: int, n: int, rel: int, dt: float) -> list[Leg]:
    """``accurate``'s five runs over n control steps of ``dt``, released at ``rel``: the
    extrapolated pair (:func:`accurate_pairs`) up to the release window, the RK4 window, and a
    second pair (half as fine) from the window's release state to the end, for the effort after
    the release. The partner is never at 1 substep while the ball is held (at 0.01 s the weld's
    time constant is clamped to two timesteps: outside the smooth regime); after the release the
    weld is off and the arm alone is smooth, so there 1 substep extrapolates well."""
    start = max(0, rel - WINDOW)
    copies: dict[int, mujoco.MjModel] = {sub: m}

    def run(s: int) -> Run:
        if s not in copies:
            copies[s] = substeps_copy(m, s, dt)
        return Run(copies[s], s)

    pre, post = accurate_pairs(sub)
    return [Leg(run(pre[0]), 0, start), Leg(run(pre[1]), 0, start),
            Leg(Run(rk4_copy(m, WINDOW_SUBSTEPS, dt), WINDOW_SUBSTEPS), start, rel),
            Leg(run(post[0]), rel, n), Leg(run(post[1]), rel, n)]


def extrapolated(fine: Simulation, coarse: Simulation, s: int, c: int, quat: slice
                 ) -> tuple[np.ndarray, np.ndarray]:
    """The Richardson-extrapolated states (qpos, qvel) of two runs from the same state, the
    quaternion at ``quat`` (the ball's) renormalized."""
    qpos = richardson(fine.qpos, coarse.qpos, s, c)
    qvel = richardson(fine.qvel, coarse.qvel, s, c)
    with np.errstate(over="ignore", invalid="ignore"):
        qpos[..., quat] /= np.linalg.norm(qpos[..., quat], axis=-1, keepdims=True)
    return qpos, qvel


def accurate_pairs(substeps: int) -> tuple[tuple[int, int], tuple[int, int]]:
    """``accurate``'s extrapolated pairs of substeps at ``substeps`` (>= 3): before the release
    (s, max(2, s // 2)) and after it (max(2, s // 2), max(1, s // 4)); 4 gives (4, 2), (2, 1)."""
    half = max(2, substeps // 2)
    return (substeps, half), (half, max(1, substeps // 4))


def rk4_copy(m: mujoco.MjModel, substeps: int, dt: float) -> mujoco.MjModel:
    """The model with MuJoCo's RK4 integrator at ``dt / substeps``."""
    r = copy.copy(m)
    r.opt.integrator = mujoco.mjtIntegrator.mjINT_RK4
    r.opt.timestep = dt / substeps
    return r


def finish(qpos0: np.ndarray, qvel0: np.ndarray, qpos: np.ndarray, qvel: np.ndarray,
           warnings: np.ndarray, sub: int) -> Simulation:
    """A Simulation from the recorded physics steps (B, n * sub, .) and the initial state."""
    qpos = np.concatenate([qpos0[:, None], qpos[:, sub - 1 :: sub]], axis=1)
    qvel = np.concatenate([qvel0[:, None], qvel[:, sub - 1 :: sub]], axis=1)
    return sampled(qpos, qvel, warnings)


def sampled(qpos: np.ndarray, qvel: np.ndarray, warnings: np.ndarray) -> Simulation:
    """A Simulation from the states at the control samples (B, n + 1, .), flagging MuJoCo's
    warnings, non-finite and runaway states."""
    with np.errstate(over="ignore", invalid="ignore"):
        # a NaN or inf anywhere in qpos makes its sum non-finite; a NaN speed fails "<= 1e6"
        bad_q = ~np.isfinite(qpos.sum(axis=(1, 2)))
        fast = ~(np.maximum(qvel.max(axis=(1, 2)), -qvel.min(axis=(1, 2))) <= 1e6)
    return Simulation(qpos=qpos, qvel=qvel, unstable=(warnings > 0) | bad_q | fast)


class Stopped(Exception):
    """A run given up between two chunks because its :attr:`CpuBackend.stop` was set."""


class CpuBackend:
    """Runs on ``mujoco.batch.Batch.rollout`` (all threads; bit-identical for any count)."""

    name = "cpu"

    def __init__(self, threads: int = 0):
        self.threads = threads
        self.stop = None
        """A ``threading.Event``, or None: once set, run() raises :class:`Stopped` at its next
        chunk (the thread that owns the backend is told to give up)."""
        self._batches: dict[int, object] = {}
        self._kept: dict[tuple, tuple[np.ndarray, np.ndarray, np.ndarray]] = {}

    def _buffers(self, m: mujoco.MjModel, rows: int, n: int, sub: int, nc: int
                 ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """The per-physics-step controls and the records of one chunk (at most CHUNK rows) of
        an ``n``-step run of ``m``, kept for the next call of the same run (one set per run:
        at most 256 x steps x (nq + nv + nc) values each)."""
        key = (id(m), n, sub, nc, m.nq, m.nv)
        kept = self._kept.get(key)
        if kept is None or kept[0].shape[0] < rows:
            kept = (np.empty((rows, n * sub, nc)), np.empty((rows, n * sub, m.nq)),
                    np.empty((rows, n * sub, m.nv)))
            self._kept[key] = kept
        return kept

    def run(self, run: Run, key: int, control: np.ndarray, qpos0: np.ndarray,
            qvel0: np.ndarray, spec: int) -> Simulation:
        """Simulate ``control`` (B, n, nu + neq), held over each control step, from the states
        ``qpos0`` (B, nq), ``qvel0`` (B, nv) (the keyframe's other fields)."""
        from mujoco import batch as mjbatch

        m, sub = run.model, run.substeps
        b, n, _ = control.shape
        batch = self._batches.get(id(m))
        if batch is None or batch.nsim < b:
            batch = mjbatch.Batch(m, nsim=max(b, 1), nthread=self.threads)
            self._batches[id(m)] = batch
        # the states at the control samples; every physics step is recorded into one chunk's
        # buffers, kept between calls (no fresh pages per call), and sampled from there
        qpos = np.empty((b, n + 1, m.nq))
        qvel = np.empty((b, n + 1, m.nv))
        qpos[:, 0], qvel[:, 0] = qpos0, qvel0
        ctrl, rec_q, rec_v = self._buffers(m, min(b, CHUNK), n, sub, control.shape[2])
        warn = np.zeros(b)
        for lo in range(0, b, CHUNK):  # Python between chunks: signals stay live
            if self.stop is not None and self.stop.is_set():
                raise Stopped
            hi = min(b, lo + CHUNK)
            ids = np.arange(lo, hi)
            rows = hi - lo
            batch.reset(ids=ids, keyframe=key, stage=mujoco.mjtStage.mjSTAGE_NONE)
            batch.qpos[ids] = qpos0[ids]
            batch.qvel[ids] = qvel0[ids]
            w0 = np.asarray(batch.warning[ids]).sum(axis=(1, 2))
            # each control held over its physics steps (np.repeat, into the kept buffer)
            ctrl[:rows].reshape(rows, n, sub, -1)[:] = control[lo:hi, :, None, :]
            with native_warnings_off():
                batch.rollout(n * sub, control=ctrl[:rows], control_spec=spec,
                              record=("qpos", "qvel"), ids=ids,
                              out={"qpos": rec_q[:rows], "qvel": rec_v[:rows]})
            warn[ids] = np.asarray(batch.warning[ids]).sum(axis=(1, 2)) - w0
            qpos[lo:hi, 1:] = rec_q[:rows, sub - 1 :: sub]
            qvel[lo:hi, 1:] = rec_v[:rows, sub - 1 :: sub]
        return sampled(qpos, qvel, warn)


def richardson(fine: np.ndarray, coarse: np.ndarray, s: int, c: int) -> np.ndarray:
    """x(h = 0) ~ (s x_s - c x_c) / (s - c) for an error linear in h (runs at s, c substeps)."""
    w = s / (s - c)
    with np.errstate(over="ignore", invalid="ignore"):
        return w * fine + (1.0 - w) * coarse


def flight(p0: np.ndarray, v0: np.ndarray, gravity: np.ndarray, t: np.ndarray) -> np.ndarray:
    """Closed-form free flight: positions (B, len(t), 2) from (B, 2) position and velocity."""
    t = t[None, :, None]
    with np.errstate(over="ignore", invalid="ignore"):
        return p0[:, None] + v0[:, None] * t + 0.5 * gravity * t**2


def substeps_copy(m: mujoco.MjModel, substeps: int, dt: float) -> mujoco.MjModel:
    """The model (its integrator) at ``dt / substeps``."""
    r = copy.copy(m)
    r.opt.timestep = dt / substeps
    return r


def distance(ball_pos: np.ndarray, target: np.ndarray, measure: str, release: int) -> np.ndarray:
    """(B,) distance [m] of ball trajectories (B, steps, 2) to the target by ``measure``: the
    last sample ("final"), the closest approach after the release ("closest"), or |x| where the
    ball comes down through the target's height, linearly interpolated ("height"; the last
    crossing, else the last sample)."""
    d = ball_pos - target
    if measure == "final":
        return np.linalg.norm(d[:, -1], axis=-1)
    after = d[:, release:]
    if measure == "closest":
        return np.linalg.norm(after, axis=-1).min(axis=1)
    z = after[..., 1]
    out = np.linalg.norm(d[:, -1], axis=-1)
    for i in range(ball_pos.shape[0]):
        cross = np.flatnonzero((z[i, :-1] > 0) & (z[i, 1:] <= 0))
        if cross.size:
            k = cross[-1]
            s = z[i, k] / (z[i, k] - z[i, k + 1])
            out[i] = abs(after[i, k, 0] + s * (after[i, k + 1, 0] - after[i, k, 0]))
    return out


def split_rows(b: int, threads: int) -> list[slice]:
    """The rows of a batch of ``b`` throws in at most ``threads`` parts of about equal size,
    each of at least :data:`PART_ROWS` (one part where the batch is smaller)."""
    k = max(1, min(threads, b // PART_ROWS))
    bounds = np.linspace(0, b, k + 1).round().astype(int)
    return [slice(int(lo), int(hi)) for lo, hi in itertools.pairwise(bounds)]


def in_parts(score, parts: list[slice], q_des: np.ndarray, qd_des: np.ndarray,
             backends: list[CpuBackend]) -> tuple[np.ndarray, ...]:
    """``score(q_des[p], qd_des[p], backend)`` of every part ``p`` in its own thread, on its own
    single-threaded CPU backend (``backends`` grows to the parts' number and is kept by the
    caller for its next call); the parts' arrays concatenated in order. The calling thread
    waits interruptibly: on Ctrl-C or SIGTERM (an exception raised here), or when a part
    fails, the others give up at their next chunk before it propagates, so nothing keeps
    running behind it."""
    from concurrent.futures import ThreadPoolExecutor

    while len(backends) < len(parts):
        backends.append(CpuBackend(threads=1))
    mine = backends[: len(parts)]
    stop = threading.Event()
    for backend in mine:
        backend.stop = stop
    pool = ThreadPoolExecutor(len(parts), thread_name_prefix="thrower-rewards")
    try:
        futures = [pool.submit(score, q_des[p], qd_des[p], backend)
                   for p, backend in zip(parts, mine, strict=True)]
        done = [f.result() for f in futures]
    finally:
        stop.set()
        pool.shutdown(wait=True, cancel_futures=True)
        for backend in mine:
            backend.stop = None
    return tuple(np.concatenate(column) for column in zip(*done, strict=True))
