"""The thrower's runs on MuJoCo Warp (``ThrowConfig(backend='warp')``, ``--backend warp``).

The same runs as :class:`thrower.physics.CpuBackend`, on ``mujoco_warp``: one world per throw
(``nworld`` = the batch), the model's integrator (implicitfast, or RK4 for the release window
and the reference) and timestep, the PD inside the step (the model's affine actuators), the
release as the weld's ``eq_active`` switched off per world at the release step, so the ball
leaves the hand mid-swing exactly as on the CPU. The controls of every control step are
uploaded once; each control step copies its ``ctrl`` and ``eq_active`` into the worlds, takes
``substeps`` ``mujoco_warp.step`` calls and copies ``qpos`` / ``qvel`` into a device record. On
a CUDA device the whole run is captured once per (model, batch) as a CUDA graph and replayed.

Float32: Warp runs in single precision; the landing points and rewards agree with the CPU
backend's float64 to the tolerance measured in ``tests/test_thrower_warp.py`` (documented in
docs/thrower.md).

One correction to mujoco_warp 4.0.0 (:func:`_constraints_at_this_state`): its ``fwd_position``
builds the constraints before ``fwd_velocity`` computes the bodies' velocities, so the weld's
reference acceleration takes its ``Jdot qvel`` term (the hand's centripetal acceleration) from
the velocities of the previous evaluation; MuJoCo's CPU takes the current ones. In the swing
that lag moved the ball 0.03 to 0.1 mm off the CPU's within one step and the rewards 1.5e-3
off; with the velocities refreshed before the constraints the ball agrees to float32 rounding.

What MuJoCo Warp does not give: MuJoCo's warning counters (instability is
detected from non-finite or runaway states only) and bit-identity with the CPU backend.

Nothing here runs, and ``warp`` is not imported, unless ``backend='warp'`` is asked for; without
the ``[gpu]`` extra, or without a CUDA device (and no ``warp_device='cpu'``), it says so in one
line (:class:`robokit.errors.InputError`).
"""

from __future__ import annotations

import contextlib
import time

import mujoco
import numpy as np

from robokit.errors import InputError
from robokit.warp import load
from thrower.physics import Run, Simulation, finish


@contextlib.contextmanager
def _constraints_at_this_state():
    """While it is on, mujoco_warp builds the constraints from the current state's body
    velocities (``com_vel`` run before ``make_constraint``, as MuJoCo's CPU has them), not from
    those of the previous evaluation. Scoped: other users of mujoco_warp in the process see it
    unchanged outside the backend's runs. The CUDA graph captured inside it keeps it."""
    from mujoco_warp._src import constraint, smooth

    original = constraint.make_constraint

    def make_constraint(m, d):
        smooth.com_vel(m, d)
        original(m, d)

    constraint.make_constraint = make_constraint
    try:
        yield
    finally:
        constraint.make_constraint = original


def _import():
    """warp and mujoco_warp, initialized quietly (:func:`robokit.warp.load`)."""
    return load()


class WarpBackend:
    """Runs on MuJoCo Warp. ``device``: a Warp device ("cuda:0", "cpu"); None: the first CUDA
    device, refused in one line where there is none."""

    name = "warp"

    def __init__(self, device: str | None = None):
        wp, mjw = _import()
        self.wp, self.mjw = wp, mjw
        if device is None:
            if wp.get_cuda_device_count() == 0:
                raise InputError("--backend warp: no CUDA device here; use --backend cpu, or "
                                 "--warp-device cpu to run MuJoCo Warp on the CPU (slow)")
            device = "cuda:0"
        try:
            self.device = wp.get_device(device)
        except (RuntimeError, ValueError) as exc:
            raise InputError(f"--warp-device {device!r}: {exc}") from None
        self._models: dict[int, object] = {}
        self._datas: dict[tuple[int, int], object] = {}
        self._graphs: dict[tuple[int, int, int], object] = {}
        self.compile_seconds = 0.0  # the first run of each model on this device (kernels)

    def _model(self, m: mujoco.MjModel):
        mw = self._models.get(id(m))
        if mw is None:
            mw = self.mjw.put_model(m)
            self._models[id(m)] = (mw, m)  # keep m alive: the key is its id
            return mw
        return mw[0]

    def _data(self, m: mujoco.MjModel, key: int, b: int):
        d = self._datas.get((id(m), b))
        if d is None:
            host = mujoco.MjData(m)
            mujoco.mj_resetDataKeyframe(m, host, key)
            d = self.mjw.put_data(m, host, nworld=b)
            self._datas[(id(m), b)] = d
        return d

    def _buffers(self, m: mujoco.MjModel, b: int, n: int) -> dict:
        k = (id(m), b, n)
        buf = self._graphs.get(k)
        if buf is None:
            wp = self.wp
            buf = {"ctrl": wp.zeros((n, b, m.nu), dtype=float),
                   "eq": wp.zeros((n, b, m.neq), dtype=bool),
                   "q": wp.zeros((n + 1, b, m.nq), dtype=float),
                   "v": wp.zeros((n + 1, b, m.nv), dtype=float), "graph": None}
            self._graphs[k] = buf
        return buf

    def _steps(self, mw, d, m: mujoco.MjModel, buf: dict, b: int, n: int, sub: int) -> None:
        """Every control step: its controls into the worlds, ``sub`` physics steps, the state
        into the record (all on the device)."""
        wp, mjw = self.wp, self.mjw
        for k in range(n):
            wp.copy(d.ctrl, buf["ctrl"], 0, k * b * m.nu, b * m.nu)
            wp.copy(d.eq_active, buf["eq"], 0, k * b * m.neq, b * m.neq)
            for _ in range(sub):
                mjw.step(mw, d)
            wp.copy(buf["q"], d.qpos, (k + 1) * b * m.nq, 0, b * m.nq)
            wp.copy(buf["v"], d.qvel, (k + 1) * b * m.nv, 0, b * m.nv)

    def run(self, run: Run, key: int, control: np.ndarray, qpos0: np.ndarray,
            qvel0: np.ndarray, spec: int) -> Simulation:
        """As :meth:`thrower.physics.CpuBackend.run`, on the Warp device (float32)."""
        wp = self.wp
        m, sub = run.model, run.substeps
        b, n, _ = control.shape
        f32 = np.float32
        with wp.ScopedDevice(self.device), _constraints_at_this_state():
            first = id(m) not in self._models
            t0 = time.perf_counter()
            mw = self._model(m)
            d = self._data(m, key, b)
            buf = self._buffers(m, b, n)
            buf["ctrl"].assign(np.ascontiguousarray(control[..., : m.nu].transpose(1, 0, 2), f32))
            buf["eq"].assign(np.ascontiguousarray(control[..., m.nu :].transpose(1, 0, 2) > 0.5))
            d.qpos.assign(np.ascontiguousarray(qpos0, f32))
            d.qvel.assign(np.ascontiguousarray(qvel0, f32))
            d.qacc_warmstart.zero_()
            d.time.zero_()
            if not self.device.is_cuda:
                self._steps(mw, d, m, buf, b, n, sub)
            else:  # one CUDA graph per (model, batch, steps), replayed
                if buf["graph"] is None:
                    self._steps(mw, d, m, buf, b, n, sub)  # loads the kernels before capture
                    d.qpos.assign(np.ascontiguousarray(qpos0, f32))
                    d.qvel.assign(np.ascontiguousarray(qvel0, f32))
                    d.qacc_warmstart.zero_()
                    d.time.zero_()
                    with wp.ScopedCapture() as cap:
                        self._steps(mw, d, m, buf, b, n, sub)
                    buf["graph"] = cap.graph
                wp.capture_launch(buf["graph"])
            qpos = buf["q"].numpy().astype(np.float64).transpose(1, 0, 2)[:, 1:]
            qvel = buf["v"].numpy().astype(np.float64).transpose(1, 0, 2)[:, 1:]
            if first:
                self.compile_seconds += time.perf_counter() - t0
        # the record holds one state per control step: finish() with one "substep" each
        return finish(np.asarray(qpos0, float), np.asarray(qvel0, float), qpos, qvel,
                      np.zeros(b), 1)
