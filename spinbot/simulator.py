"""Batched physics of the Spinbot under its digital controller, logged at the control rate.

Each control period the controller (:mod:`spinbot.controller`) computes the torque from the
sampled state and holds it while MuJoCo advances the period (one RK4 step, or ``substeps``
finer steps for convergence studies). By default the hold runs inside MuJoCo's step
(:mod:`spinbot.zoh`, a native ``mjcb_control``): one ``Batch.rollout`` call advances a group of
simulations by many periods, and compiled kernels write its log. Where that callback cannot be
installed, Python holds the torque instead, one ``Batch.step`` call per period batched over the
simulations; the two give the same numbers, bit for bit.

Each logged sample k holds, at t_k = k T: the state (q, qd), the torque u_k that acted from
t_k on, and the acceleration qdd that happened at t_k, from the ``mj_forward`` that starts the
step (MuJoCo's acceleration of site E, mapped to the joints by the exact kinematics of the
chain). So on every sample, to round-off,

    u = inverse_dynamics(q, qd, qdd)      (+ damping and friction terms when enabled)

and the logged motion obeys the logged torques: q is the converged rigid-body solution.
"""

from __future__ import annotations

import copy
import os
import threading
from concurrent.futures import ThreadPoolExecutor

import mujoco
import numpy as np
from mujoco import batch as mjbatch

from robokit.config import check_value
from robokit.errors import InputError
from robokit.mujoco_warnings import mujoco_warnings_counted
from spinbot import zoh
from spinbot.controller import PDController
from spinbot.model import JOINTS, read_params

#: a state beyond this many times the joint range (or a speed beyond 1e4 per second) is runaway
_RUNAWAY = 1e3
#: MuJoCo resets a simulation whose controls, velocities or accelerations exceed this
MJ_MAXVAL = mujoco.mjMAXVAL
#: RK4 steps (simulations x steps) one MuJoCo call makes at most, about 0.1 s: signals are
#: handled between calls
STEP_WORK = 1 << 16


class Unstable(InputError):
    """A simulation became unstable; ``row`` is its index in the batch, ``sample`` when."""

    def __init__(self, row: int, sample: int, joint: int, what: str):
        self.row, self.sample, self.joint, self.what = row, sample, joint, what
        super().__init__(what)


def _offset(model: mujoco.MjModel, component: int) -> int:
    """Where a component starts in a row of the batch's state (mjSTATE_INTEGRATION)."""
    lower = int(mujoco.mjtState.mjSTATE_INTEGRATION) & (int(component) - 1)
    return mujoco.mj_stateSize(model, lower)


class Simulator:
    """Batches of digitally controlled Spinbot simulations of one compiled model.

    ``run(q_des, qd_des)`` continues the simulations for as many control periods as the
    desired trajectory (B, n, 3) has samples; state persists between calls, so long
    trajectories run in pieces. ``substeps`` splits each period into that many RK4 steps
    (the held torque is the same): 1 is converged (see models/spinbot/README.md).

    The simulations are split into one group per thread, each a ``mujoco.batch.Batch`` run by
    its own Python thread (MuJoCo releases the GIL). ``native`` (default): the held PD inside
    MuJoCo's step (:meth:`_native_group`), else, or when the callback cannot be installed, the
    PD held by Python period by period (:meth:`_group`). The logged torque is computed by the
    same float operations as the applied one, so it is bit-identical to it. Every simulation's
    numbers are computed element by element, so results are bit-identical for any thread
    count and batch split, and a signal (Ctrl-C, SIGTERM) is handled between two MuJoCo
    calls, each bounded to about ``STEP_WORK`` RK4 steps.
    """

    def __init__(self, model: mujoco.MjModel, nsim: int, threads: int = 0, substeps: int = 1,
                 native: bool = True):
        check_value("substeps", substeps, integer=True, low=1)
        check_value("nsim", nsim, integer=True, low=1)
        check_value("threads", threads, integer=True, low=0)
        self.params = read_params(model)
        self.period = float(model.opt.timestep)
        model = copy.copy(model)
        model.opt.timestep = self.period / substeps
        self.substeps = int(substeps)
        #: the held PD inside MuJoCo's step (spinbot.zoh) where it can be: the model has the
        #: userdata rows and the callback is available; else Python holds it period by period
        #: (the same numbers, bit for bit)
        self.native = bool(native) and model.nuserdata == zoh.NUSERDATA
        if self.params.friction == (0.0, 0.0, 0.0):
            # no frictionloss: the only constraints would be joint limits, which the
            # trajectories keep clear of (checked after each run); skipping the constraint
            # pipeline makes the step cheaper
            model.opt.disableflags |= mujoco.mjtDisableBit.mjDSBL_CONSTRAINT
        self.model = model
        self.nsim = int(nsim)
        ngroup = max(1, min(self.nsim, threads or os.cpu_count() or 1))
        edges = np.linspace(0, self.nsim, ngroup + 1).round().astype(int)
        self._groups = [(int(lo), int(hi)) for lo, hi in zip(edges[:-1], edges[1:], strict=True)
                        if hi > lo]
        self._batches = [mjbatch.Batch(model, nsim=hi - lo, nthread=1) for lo, hi in self._groups]
        self.controller = PDController(self.params)
        st = mujoco.mjtState
        x0 = _offset(model, st.mjSTATE_QPOS)
        if _offset(model, st.mjSTATE_QVEL) != x0 + 3:  # pragma: no cover - the model's layout
            raise RuntimeError("unexpected state layout")
        c0 = _offset(model, st.mjSTATE_CTRL)
        self._x, self._c = slice(x0, x0 + 6), slice(c0, c0 + model.nu)
        adr = model.sensor("E_acc").adr[0]
        self._acc = slice(adr, adr + 3)
        # the joint sensors: the sampled state, as the native path records it
        self._pos = np.array([model.sensor(f"{j}_pos").adr[0] for j in JOINTS], np.int64)
        self._vel = np.array([model.sensor(f"{j}_vel").adr[0] for j in JOINTS], np.int64)
        self._gravity = np.asarray(model.opt.gravity, dtype=float).copy()
        self._gain = np.concatenate([self.controller.kp, self.controller.kd])

    def _parts(self, b: int):
        """(batch, first row, rows) of the groups that hold simulations 0..b-1."""
        for batch, (lo, hi) in zip(self._batches, self._groups, strict=True):
            if lo < b:
                yield batch, lo, min(hi, b) - lo

    def reset(self, q0: np.ndarray, qd0: np.ndarray) -> None:
        """Start simulations 0..B-1 at (B, 3) positions and velocities."""
        x = np.concatenate([q0, qd0], axis=1)
        for batch, lo, n in self._parts(q0.shape[0]):
            batch.reset(ids=np.arange(n), stage=mujoco.mjtStage.mjSTAGE_NONE)
            batch.state[:n, self._x] = x[lo : lo + n]

    def buffers(self, b: int, n: int) -> dict[str, np.ndarray]:
        """Empty (b, n, 3) buffers for q, qd, qdd, u."""
        return {k: np.empty((b, n, 3)) for k in ("q", "qd", "qdd", "u")}

    def run(self, q_des, qd_des: np.ndarray | None = None,
            out: dict[str, np.ndarray] | None = None, *, batch: int | None = None,
            samples: int | None = None) -> dict[str, np.ndarray]:
        """Advance simulations 0..B-1 along desired (B, n, 3) trajectories, one control period
        a sample, and return the logged q, qd, qdd, u (B, n, 3) (into ``out`` if given).

        ``q_des`` may instead be a function ``(lo, hi) -> (q_des, qd_des)`` of rows lo..hi,
        (hi - lo, n, 3) each, with ``batch`` = B and ``samples`` = n: each thread then
        evaluates its own rows, and ``out`` records them too if it has 'q_des' and 'qd_des'.
        """
        if callable(q_des):
            desired, b, n = q_des, batch, samples
        else:
            b, n, _ = q_des.shape

            def desired(lo, hi):
                return q_des[lo:hi], qd_des[lo:hi]
        if b > self.nsim:
            raise InputError(f"{b} trajectories for a simulator of {self.nsim}")
        out = self.buffers(b, n) if out is None else out
        parts = list(self._parts(b))
        # instability is detected below, not printed
        with mujoco_warnings_counted(), zoh.installed() as native:
            group = self._native_group if native and self.native else self._group
            if len(parts) == 1:
                failed = group(*parts[0], desired, out, None)
            else:
                failed = self._threads(parts, desired, out, group)
        if failed is not None:
            raise failed
        return out

    def _threads(self, parts, desired, out, group) -> Unstable | None:
        """Every group in its own thread; the first failure (by sample, row).

        The calling thread waits interruptibly: on Ctrl-C or SIGTERM (an exception raised
        here) the groups stop at their next control period before it propagates, so nothing
        keeps running behind it."""
        stop = threading.Event()
        pool = ThreadPoolExecutor(len(parts))
        try:
            futures = [pool.submit(group, *p, desired, out, stop) for p in parts]
            errors = [f.result() for f in futures]
        finally:
            stop.set()
            pool.shutdown(wait=True, cancel_futures=True)
        failed = [e for e in errors if e is not None]
        return min(failed, key=lambda e: (e.sample, e.row)) if failed else None

    def _group(self, batch, lo: int, b: int, desired, out: dict[str, np.ndarray],
               stop: threading.Event | None) -> Unstable | None:
        """One group's run (rows lo..lo+b of ``out``): its desired trajectory, the loop over
        the control periods, then over the whole log at once the logged torque (the same
        float operations as the applied one, so bit-identical to it), its check and the
        joint accelerations."""
        q_des, qd_des = desired(lo, lo + b)
        rows = slice(lo, lo + b)
        _record_desired(out, rows, q_des, qd_des)
        ff = self.controller.feedforward(q_des, qd_des)
        n = ff.shape[1]
        lx, lacc = np.empty((b, n, 6)), np.empty((b, n, 3))
        failed = self._loop(batch, b, ff, lx, lacc, stop)
        if failed == "stopped":
            return None
        q, qd, u = out["q"][rows], out["qd"][rows], out["u"][rows]
        q[...] = lx[..., :3]
        qd[...] = lx[..., 3:]
        lx *= self._gain
        np.subtract(ff, np.add(lx[..., :3], lx[..., 3:]), out=u)
        bad = ~(np.abs(u) <= MJ_MAXVAL)  # also NaN: MuJoCo zeroes such a control
        if bad.any():
            row, k, j = (int(v) for v in np.argwhere(bad)[0])
            if failed is None or (k, row) < (failed.sample, failed.row):
                failed = Unstable(row, k, j, f"torque {u[row, k, j]:.3g}")
        if failed is not None:
            failed.row += lo
            return failed
        out["qdd"][rows] = joint_accelerations(q, qd, lacc, self._gravity)
        return None

    def _loop(self, batch, b: int, ff: np.ndarray, lx: np.ndarray, lacc: np.ndarray,
              stop: threading.Event | None) -> Unstable | str | None:
        """The loop over the control periods of one group of b simulations: log the state,
        hold the torque, step. Returns an Unstable (row in the group), "stopped" or None.

        Per period: 4 numpy operations on (b, 6) arrays and one ``Batch.step`` (more when
        ``substeps`` makes a period longer than ``STEP_WORK``); ``stop`` is looked at every
        period."""
        n = ff.shape[1]
        ids = None if b == batch.nsim else np.arange(b)
        state = batch.state[:b]  # live rows: time, qpos, qvel, ..., ctrl, ...
        x, ctrl, time = state[:, self._x], state[:, self._c], state[:, 0]
        sens = batch.bind("sensordata")[:b]
        fb6, fb = np.empty((b, 6)), np.empty((b, 3))
        gain, acc, step = self._gain, self._acc, batch.step
        per_call = max(1, STEP_WORK // b)
        left = self.substeps - 1
        rest = [per_call] * (left // per_call) + ([left % per_call] if left % per_call else [])
        t0 = time.copy()
        for k in range(n):  # per control period, batched over the group's simulations
            if stop is not None and stop.is_set():  # about 0.1 us: every period
                return "stopped"
            xk = lx[:, k]
            xk[...] = x
            np.multiply(xk, gain, out=fb6)  # elementwise: bit-identical for any batch size
            np.add(fb6[:, :3], fb6[:, 3:], out=fb)
            np.subtract(ff[:, k], fb, out=ctrl)  # u_k = kp (q_des - q) + kd (qd_des - qd) + g
            step(ids=ids, nstep=1)  # the sensors describe the step's start: t_k under u_k
            lacc[:, k] = sens[:, acc]
            for m in rest:
                step(ids=ids, nstep=m)
        return self._check_run(batch, b, n, time, t0)

    def _native_group(self, batch, lo: int, b: int, desired, out: dict[str, np.ndarray],
                      stop: threading.Event | None) -> Unstable | None:
        """As :meth:`_group`, with the held PD inside MuJoCo's step (:mod:`spinbot.zoh`): one
        ``Batch.rollout`` per ``STEP_WORK`` physics steps, its inputs the law's userdata rows;
        each call's samples are logged at once (state, the torque recomputed by the law's
        operations, so bit-identical to the applied one, its check and the joint
        accelerations) while they are in the cache."""
        q_des, qd_des = desired(lo, lo + b)
        rows = slice(lo, lo + b)
        _record_desired(out, rows, q_des, qd_des)
        n, sub = q_des.shape[1], self.substeps
        q, qd, qdd, u = (out[k][rows] for k in ("q", "qd", "qdd", "u"))
        ids = None if b == batch.nsim else np.arange(b)
        time = batch.state[:b, 0]  # live: the clock after each call
        acc, kp, kd = self._acc, self.controller.kp, self.controller.kd
        g, kernels = self.controller.g_comp, zoh.kernels()
        per_call = max(1, STEP_WORK // (b * sub))  # control periods per call
        h = self.period / sub
        # only the sensors are recorded: computed at each step's start, they hold the sampled
        # state (the joint sensors copy qpos and qvel) and E's acceleration at that instant.
        # Buffers are reused by every call (no fresh pages): the inputs' constant columns are
        # written once, and a shorter last call views the first rows
        most = min(n, per_call) * sub
        inputs = zoh.rows(np.zeros((b, most // sub, 3)), kp, kd, sub).ravel()
        ns = batch.model.nsensordata
        buf, clock = np.empty(b * most * ns), np.empty(b * most)
        tspec = int(mujoco.mjtState.mjSTATE_TIME)
        for k0 in range(0, n, per_call):
            if stop is not None and stop.is_set():
                return None
            k1 = min(n, k0 + per_call)
            k = (k1 - k0) * sub
            t0 = time.copy()
            control = inputs[: b * k * zoh.NUSERDATA].reshape(b, k // sub, sub, zoh.NUSERDATA)
            qdc_des, qddc_des = q_des[:, k0:k1], qd_des[:, k0:k1]
            kernels.inputs(qdc_des, qddc_des, kp, kd, g, control)
            rec = batch.rollout(k, control=control.reshape(b, k, zoh.NUSERDATA),
                                control_spec=zoh.SPEC, record=(tspec, "sensordata"), ids=ids,
                                out={"sensordata": buf[: b * k * ns].reshape(b, k, ns),
                                     tspec: clock[: b * k].reshape(b, k, 1)})
            sens, times = rec["sensordata"], rec[tspec][..., 0]
            # the log of the call's samples: the sampled states, the law's torque (the applied
            # operations), the joint accelerations from E's accelerometer
            qc, qdc, uc = q[:, k0:k1], qd[:, k0:k1], u[:, k0:k1]
            nbad = kernels.log(sens, self._pos, self._vel, acc.start, sub, qdc_des, qddc_des,
                               kp, kd, g, self._gravity, qc, qdc, uc, qdd[:, k0:k1])
            failed = self._first_failure(batch, times, uc if nbad else None, t0, h, sub, k0)
            if failed is not None:
                failed.row += lo
                return failed
        return None

    def _first_failure(self, batch, times: np.ndarray, u: np.ndarray | None, t0: np.ndarray,
                       h: float, sub: int, k0: int) -> Unstable | None:
        """The earliest failure (by sample, then row) of one rollout call: a torque MuJoCo
        refuses, a simulation that stopped (its warnings rose: its records repeat) or that
        MuJoCo reset (its clock restarted): the first step whose time (``times``, after each
        step) is not the schedule's."""
        found = []
        bad = None if u is None else ~(np.abs(u) <= MJ_MAXVAL)  # NaN too: MuJoCo zeroes it
        if bad is not None and bad.any():
            per = bad.any(axis=2)
            k = int(np.flatnonzero(per.any(axis=0))[0])
            row = int(np.flatnonzero(per[:, k])[0])
            j = int(np.flatnonzero(bad[row, k])[0])
            found.append((k0 + k, row, j, f"torque {u[row, k, j]:.3g}"))
        steps = np.arange(1, times.shape[1] + 1)
        off = np.abs(times - t0[:, None] - steps * h) > 0.5 * h
        if off.any():
            first = np.where(off.any(axis=1), np.argmax(off, axis=1), times.shape[1])
            row = int(np.argmin(first))
            j = int(first[row])
            stopped = j > 0 and times[row, j] == times[row, j - 1]
            j -= stopped  # a stop repeats the record of the step that warned
            what = batch.error(row) or ("MuJoCo stopped the simulation (a warning)" if stopped
                                        else "MuJoCo reset the simulation (huge velocity or "
                                             "acceleration)")
            found.append((k0 + j // sub, row, 0, what))
        if not found:
            return None
        k, row, j, what = min(found, key=lambda f: (f[0], f[1]))
        return Unstable(row, k, j, what)

    def _check_run(self, batch, b: int, n: int, time: np.ndarray, t0: np.ndarray
                   ) -> Unstable | None:
        """The first simulation MuJoCo stopped (warnings) or reset (its clock restarted)."""
        status = np.asarray(batch.status)[:b]
        if np.any(status != 0):
            bad = int(np.flatnonzero(status)[0])
            return Unstable(bad, n - 1, 0, batch.error(bad) or "MuJoCo warning")
        # MuJoCo resets a simulation whose state or acceleration blows up (time restarts at 0)
        lost = np.flatnonzero(np.abs(time - t0 - n * self.period) > 0.5 * self.period)
        if lost.size:
            row = int(lost[0])  # after the reset the clock restarted from 0
            k = int(np.clip(n - 1 - round(float(time[row]) / self.period), 0, n - 1))
            return Unstable(row, k, 0, "MuJoCo reset the simulation (huge velocity or acceleration)")
        return None


def _record_desired(out: dict[str, np.ndarray], rows: slice, q_des: np.ndarray,
                    qd_des: np.ndarray) -> None:
    """The desired trajectory into ``out`` if it records it (and does not hold it already)."""
    if "q_des" not in out:
        return
    for key, v in (("q_des", q_des), ("qd_des", qd_des)):
        dst = out[key][rows]
        if not np.may_share_memory(dst, v):  # desired() may have written into out already
            dst[...] = v


def joint_accelerations(q: np.ndarray, qd: np.ndarray, acc: np.ndarray,
                        gravity: np.ndarray) -> np.ndarray:
    """Joint accelerations (B, n, 3) from the world acceleration of E (B, n, 3), as the
    accelerometer reads it (kinematic acceleration - gravity), exact for the chain (E at
    radius q3 on the turntable at angle q2, on the carriage at height q1). Overwrites ``acc``."""
    a = acc
    a += gravity
    c, s = np.cos(q[..., 1]), np.sin(q[..., 1])
    a_r = a[..., 0] * c
    a_r += a[..., 1] * s
    a_t = a[..., 1] * c
    a_t -= a[..., 0] * s
    w = qd[..., 1]
    a[..., 0] = a[..., 2]
    a_t -= 2.0 * qd[..., 2] * w
    a_t /= q[..., 2]
    a[..., 1] = a_t
    a_r += q[..., 2] * w * w
    a[..., 2] = a_r
    return a


def _over_time(ufunc, a: np.ndarray) -> np.ndarray:
    """``ufunc.reduce(a, axis=1)`` of a (B, n, 3) log, (B, 3), in a layout numpy reduces fast
    (blocks of 64 samples side by side: the inner axis is long and contiguous)."""
    b, n, j = a.shape
    k = min(n, 64)
    m = n // k
    out = ufunc.reduce(ufunc.reduce(a[:, : m * k].reshape(b, m, k * j), axis=1).reshape(b, k, j),
                       axis=1)
    if m * k < n:
        out = ufunc(out, ufunc.reduce(a[:, m * k :], axis=1))
    return out


def check_trajectories(log: dict[str, np.ndarray], ranges: np.ndarray, dt: float,
                       first: int = 0) -> None:
    """Unstable (row, sample, joint) when a log (B, n, 3) is non-finite or runs away;
    InputError naming the trajectory (``first`` + row) and the time when it leaves the ranges."""
    q, qd = log["q"], log["qd"]
    width = ranges[:, 1] - ranges[:, 0]
    center = ranges.mean(axis=1)
    lo, hi = _over_time(np.minimum, q), _over_time(np.maximum, q)  # (B, 3); NaN propagates
    vlo, vhi = _over_time(np.minimum, qd), _over_time(np.maximum, qd)
    with np.errstate(invalid="ignore", over="ignore"):
        sane = (np.abs(lo - center) <= _RUNAWAY * width) & (np.abs(hi - center) <= _RUNAWAY * width)
        sane &= (np.abs(vlo) <= _RUNAWAY * 10 * width) & (np.abs(vhi) <= _RUNAWAY * 10 * width)
        sane = sane.all(axis=1)
        for key in ("qdd", "u"):
            sane &= np.isfinite(log[key].reshape(len(sane), -1).sum(axis=1))
    if not np.all(sane):
        row = int(np.flatnonzero(~sane)[0])
        bad = ~(np.isfinite(log["q"][row]) & np.isfinite(log["qd"][row])
                & np.isfinite(log["qdd"][row]) & np.isfinite(log["u"][row]))
        with np.errstate(invalid="ignore"):
            bad |= np.abs(q[row] - center) > _RUNAWAY * width
            bad |= np.abs(qd[row]) > _RUNAWAY * 10 * width
        k, j = (int(x) for x in np.argwhere(bad)[0]) if bad.any() else (0, 0)
        what = "runaway state" if np.all(np.isfinite(q[row, k])) else "non-finite state"
        raise Unstable(row, k, j, what)
    out = (lo < ranges[:, 0]) | (hi > ranges[:, 1])
    if np.any(out):
        row, j = (int(x) for x in np.argwhere(out)[0])
        k = int(np.argmax((q[row, :, j] < ranges[j, 0]) | (q[row, :, j] > ranges[j, 1])))
        raise InputError(
            f"trajectory {first + row}: joint {JOINTS[j]} left its range "
            f"[{ranges[j, 0]:g}, {ranges[j, 1]:g}] at t = {k * dt:.4g} s (reached "
            f"{q[row, k, j]:.4g}); lower --fmax, raise --margin or change the gains --kp, --kd")
