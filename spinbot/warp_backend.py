"""The Spinbot's digital controller on MuJoCo Warp: the same physics batched on a device.

``spinbot generate --backend warp`` (``GenerateConfig(backend="warp")``) replaces the CPU
:class:`spinbot.simulator.Simulator` by :class:`WarpSimulator`, which has the same interface.
Every simulation is a Warp world; each control period, on the device and batched over the
worlds, one kernel logs the sampled state and computes the held torque

    u_k = kp (q_des(t_k) - q(t_k)) + kd (qd_des(t_k) - qd(t_k)) + g_comp

into ``ctrl``, ``mujoco_warp.step`` advances the period (RK4, ``substeps`` steps) under it, and
a second kernel logs the accelerometer of site E at the step's start; the logs come back to
the host once per run. On a CUDA device one period is captured as a CUDA graph and replayed.
The physics is MuJoCo Warp's float32, so the logs agree with the CPU backend's to float32
precision (docs/spinbot.md, "Speed", gives the measured differences).

This module imports ``warp`` and ``mujoco_warp``; nothing else in the package does, so the
CPU path never loads them. :func:`robokit.warp.load` turns a missing extra into one line.
"""

# no `from __future__ import annotations`: Warp reads the kernels' annotations as objects
import copy
import time as _time

import mujoco
import numpy as np

from robokit.errors import InputError
from robokit.warp import load
from spinbot.controller import PDController
from spinbot.model import read_params
from spinbot.simulator import MJ_MAXVAL, Unstable, joint_accelerations

#: periods queued between two synchronizations (a signal is handled at the next one)
SYNC_EVERY = 256

_KERNELS = None


def device_name(wp=None) -> str:
    """The Warp device the backend uses (Warp's preferred: the first GPU, else the CPU)."""
    wp = wp or load()[0]
    return str(wp.get_preferred_device())


def device_note() -> str | None:
    """One line for the user when no GPU is there (Warp then runs on its CPU device), or None."""
    name = device_name()
    if name.startswith("cuda"):
        return None
    return ("no CUDA device: MuJoCo Warp runs on its CPU device (slow; the first run compiles "
            "its kernels for minutes, cached in ~/.cache/warp)")


def _kernels(wp):
    """The backend's two kernels, defined once (Warp compiles them on first launch)."""
    global _KERNELS
    if _KERNELS is not None:
        return _KERNELS

    @wp.kernel
    def hold(qpos: wp.array2d(dtype=wp.float32), qvel: wp.array2d(dtype=wp.float32),
             ff: wp.array3d(dtype=wp.float32), gains: wp.array(dtype=wp.float32),
             counter: wp.array(dtype=wp.int32), ctrl: wp.array2d(dtype=wp.float32),
             log_x: wp.array3d(dtype=wp.float32), log_u: wp.array3d(dtype=wp.float32)):
        w, j = wp.tid()
        k = counter[0]
        q = qpos[w, j]
        v = qvel[w, j]
        log_x[w, k, j] = q
        log_x[w, k, j + 3] = v
        u = ff[w, k, j] - (gains[j] * q + gains[j + 3] * v)
        ctrl[w, j] = u
        log_u[w, k, j] = u

    @wp.kernel
    def sense(sensordata: wp.array2d(dtype=wp.float32), adr: int,
              counter: wp.array(dtype=wp.int32), log_acc: wp.array3d(dtype=wp.float32)):
        w, j = wp.tid()
        log_acc[w, counter[0], j] = sensordata[w, adr + j]

    @wp.kernel
    def advance(counter: wp.array(dtype=wp.int32)):
        counter[0] = counter[0] + 1

    _KERNELS = (hold, sense, advance)
    return _KERNELS


class WarpSimulator:
    """Batches of digitally controlled Spinbot simulations on MuJoCo Warp (see the module
    docstring); the interface of :class:`spinbot.simulator.Simulator`. ``threads`` is
    accepted and ignored (the device decides)."""

    def __init__(self, model: mujoco.MjModel, nsim: int, threads: int = 0, substeps: int = 1,
                 device: str | None = None):
        self.wp, self.mjw = load()
        self.device = self.wp.get_device(device) if device else self.wp.get_preferred_device()
        self.params = read_params(model)
        self.period = float(model.opt.timestep)
        model = copy.copy(model)
        model.opt.timestep = self.period / substeps
        self.substeps = int(substeps)
        if self.params.friction != (0.0, 0.0, 0.0):
            raise InputError("--backend warp simulates the Spinbot without joint friction "
                             "(--friction 0); use --backend cpu for friction")
        model.opt.disableflags |= mujoco.mjtDisableBit.mjDSBL_CONSTRAINT
        self.model = model
        self.nsim = int(nsim)
        self.controller = PDController(self.params)
        self._gravity = np.asarray(model.opt.gravity, dtype=float).copy()
        self._adr = int(model.sensor("E_acc").adr[0])
        self.compile_seconds = 0.0
        with self.wp.ScopedDevice(self.device):
            self._m = self.mjw.put_model(model)
            self._gains = self.wp.array(np.concatenate([self.controller.kp, self.controller.kd]),
                                        dtype=self.wp.float32)
            self._counter = self.wp.zeros(1, dtype=self.wp.int32)
        self._d = None
        self._nworld = 0

    def _data(self, b: int):
        if self._d is None or self._nworld != b:
            with self.wp.ScopedDevice(self.device):
                self._d = self.mjw.make_data(self.model, nworld=b)
            self._nworld = b
        return self._d

    def reset(self, q0: np.ndarray, qd0: np.ndarray) -> None:
        """Start simulations 0..B-1 at (B, 3) positions and velocities."""
        d = self._data(q0.shape[0])
        with self.wp.ScopedDevice(self.device):
            self.mjw.reset_data(self._m, d)
            d.qpos.assign(np.ascontiguousarray(q0, dtype=np.float32))
            d.qvel.assign(np.ascontiguousarray(qd0, dtype=np.float32))

    def buffers(self, b: int, n: int) -> dict[str, np.ndarray]:
        """Empty (b, n, 3) buffers for q, qd, qdd, u."""
        return {k: np.empty((b, n, 3)) for k in ("q", "qd", "qdd", "u")}

    def warm_up(self) -> float:
        """Compile (or load from Warp's kernel cache) every kernel a run launches; seconds."""
        t0 = _time.perf_counter()
        probe = WarpSimulator.__new__(WarpSimulator)
        probe.__dict__.update(self.__dict__)
        probe._d, probe._nworld = None, 0
        q0 = np.tile([0.0, 0.0, 0.5], (1, 1))
        probe.reset(q0, np.zeros((1, 3)))
        probe.run(np.tile(q0[:, None], (1, 2, 1)), np.zeros((1, 2, 3)))
        self.compile_seconds = _time.perf_counter() - t0
        return self.compile_seconds

    def run(self, q_des, qd_des: np.ndarray | None = None,
            out: dict[str, np.ndarray] | None = None, *, batch: int | None = None,
            samples: int | None = None) -> dict[str, np.ndarray]:
        """As :meth:`spinbot.simulator.Simulator.run`: the logged q, qd, qdd, u (B, n, 3)."""
        if callable(q_des):
            q_des, qd_des = q_des(0, batch)
        b, n, _ = q_des.shape
        if self._d is None or self._nworld != b:
            raise InputError(f"reset {b} simulations before running them")
        out = self.buffers(b, n) if out is None else out
        if "q_des" in out:
            out["q_des"][...], out["qd_des"][...] = q_des, qd_des
        ff = self.controller.feedforward(q_des, qd_des)
        x, u, acc = self._simulate(ff.astype(np.float32))
        q, qd = out["q"], out["qd"]
        q[...], qd[...], out["u"][...] = x[..., :3], x[..., 3:], u
        bad = ~(np.abs(out["u"]) <= MJ_MAXVAL)
        if bad.any():
            row, k, j = (int(v) for v in np.argwhere(bad)[0])
            raise Unstable(row, k, j, f"torque {out['u'][row, k, j]:.3g}")
        out["qdd"][...] = joint_accelerations(q, qd, acc.astype(float), self._gravity)
        return out

    def _simulate(self, ff: np.ndarray):
        """The loop over the control periods on the device; (x, u, acc) logs on the host."""
        wp, mjw, m, d = self.wp, self.mjw, self._m, self._d
        hold, sense, advance = _kernels(wp)
        b, n, _ = ff.shape
        with wp.ScopedDevice(self.device):
            ff_d = wp.array(ff, dtype=wp.float32)
            log_x = wp.empty((b, n, 6), dtype=wp.float32)
            log_u = wp.empty((b, n, 3), dtype=wp.float32)
            log_acc = wp.empty((b, n, 3), dtype=wp.float32)
            self._counter.zero_()

            def period():
                wp.launch(hold, dim=(b, 3), inputs=[d.qpos, d.qvel, ff_d, self._gains,
                                                     self._counter, d.ctrl, log_x, log_u])
                mjw.step(m, d)  # the sensors describe the step's start: t_k under u_k
                wp.launch(sense, dim=(b, 3), inputs=[d.sensordata, self._adr, self._counter,
                                                      log_acc])
                for _ in range(self.substeps - 1):
                    mjw.step(m, d)
                wp.launch(advance, dim=1, inputs=[self._counter])

            graph = None
            if self.device.is_cuda:  # one period as a CUDA graph, replayed n times
                if not self.compile_seconds:
                    self.warm_up()  # kernels are loaded before a capture
                self._counter.zero_()
                try:
                    with wp.ScopedCapture() as capture:
                        period()
                    graph = capture.graph
                except Exception:  # noqa: BLE001 - a capture Warp refuses: launch directly
                    graph = None
            for k in range(n):
                if graph is not None:
                    wp.capture_launch(graph)
                else:
                    period()
                if k % SYNC_EVERY == SYNC_EVERY - 1:
                    wp.synchronize_device(self.device)  # signals are handled in between
            wp.synchronize_device(self.device)
            return log_x.numpy(), log_u.numpy(), log_acc.numpy()
