"""The digital PD's zero-order hold inside MuJoCo's step: a native ``mjcb_control`` callback.

The Spinbot's controller samples the state once per control period and holds the torque
(:mod:`spinbot.controller`). Computed in Python, that needs one ``Batch.step`` call per period;
computed here, a whole trajectory runs in one ``Batch.rollout`` call, with the rollout's
per-step inputs carrying the law's known parts in ``userdata`` (:data:`LAYOUT`):

    userdata = [flag, ff_1, ff_2, ff_3, kp_1, kp_2, kp_3, kd_1, kd_2, kd_3]
    ctrl_i   = ff_i - (kp_i q_i + kd_i qd_i)       when flag == SAMPLE, then flag = HELD

MuJoCo calls ``mjcb_control`` at every evaluation of the dynamics (four per RK4 step); only
the first one of a period sees ``flag == SAMPLE`` (set by the rollout's input at the period's
first physics step), so the torque is computed from the sampled state ``x(t_k)`` and held by
the later evaluations: the same zero-order hold, and the same floating-point operations in the
same order as the numpy law (``tests/test_spinbot_zoh.py``: bit-identical logs).

The callback is compiled with numba (``numba.cfunc``, about a second once per process) and
installed through ctypes, so MuJoCo calls it without the Python interpreter (no GIL; the batch's
threads run in parallel). It reads ``mjData`` through field offsets found at run time and
verified against the bindings' arrays; a model whose ``nuserdata`` is not :data:`NUSERDATA`
(any other model of the process while the callback is installed) is left alone after one load.
The callback is process-wide, so :func:`installed` installs it for the time of a run only,
counted across threads, and refuses (returns False: the caller steps period by period in
Python instead) when another program's ``mjcb_control`` is installed. :func:`kernels` holds
the two compiled kernels the native path runs around each rollout call: its inputs and its log.
"""

from __future__ import annotations

import contextlib
import ctypes
import functools
import threading
from collections.abc import Callable, Iterator
from dataclasses import dataclass

import mujoco
import numpy as np

from robokit import signals

NUSERDATA = 10
"""``nuserdata`` of a model the callback controls (``models/spinbot/spinbot.xml``)."""
SAMPLE = 7254.0
"""``userdata[0]`` at the first physics step of a control period: sample and compute."""
HELD = -7254.0
"""``userdata[0]`` after the sample, and at the period's other physics steps: hold."""
LAYOUT = {"flag": slice(0, 1), "ff": slice(1, 4), "kp": slice(4, 7), "kd": slice(7, 10)}
"""Where the law's parts sit in ``userdata``."""
SPEC = int(mujoco.mjtState.mjSTATE_USERDATA)
"""The rollout's ``control_spec``: the inputs are the userdata rows."""

_lock = threading.Lock()
_users = 0  # installed() blocks now running


def _offsets() -> tuple[int, int, int, int, int]:
    """Byte offsets of ``nuserdata`` in mjModel and of the qpos, qvel, ctrl, userdata pointers
    in mjData, found in this library's structs and checked against the bindings' arrays."""
    from mujoco.introspect import structs

    xml = ('<mujoco><size nuserdata="{}"/><worldbody><body><joint name="j" type="slide"/>'
           '<geom size="1"/></body></worldbody><actuator><motor joint="j"/></actuator>'
           '</mujoco>')
    models = [mujoco.MjModel.from_xml_string(xml.format(n)) for n in (NUSERDATA, 3)]
    # mjModel opens with its sizes, all mjtSize (int64): nuserdata's offset is its index
    fields = [f for f in structs.STRUCTS["mjModel"].fields]
    index = [f.name for f in fields].index("nuserdata")
    if any(str(f.type) != "mjtSize" for f in fields[:index + 1]):
        raise RuntimeError("mjModel's leading fields are not all mjtSize")
    m_off = 8 * index
    for m, n in zip(models, (NUSERDATA, 3), strict=True):
        if ctypes.c_int64.from_address(m._address + m_off).value != n:
            raise RuntimeError("nuserdata is not where mjModel's declaration puts it")
    m = models[0]
    d = mujoco.MjData(m)
    want = [a.ctypes.data for a in (d.qpos, d.qvel, d.ctrl, d.userdata)]
    found: dict[int, int] = {}
    qpos = None
    for off in range(0, 1 << 22, 8):  # stops at the last of the four, inside the struct
        word = ctypes.c_uint64.from_address(d._address + off).value
        if qpos is None:  # qpos and qvel are consecutive fields: no other pair matches
            if word == want[0] and ctypes.c_uint64.from_address(
                    d._address + off + 8).value == want[1]:
                qpos = off
            continue
        for i in (2, 3):
            if word == want[i] and i not in found:
                found[i] = off
        if len(found) == 2:
            return m_off, qpos, qpos + 8, found[2], found[3]
    raise RuntimeError("mjData's pointers not found")


def _compile():
    """The numba cfunc ``void(const mjModel*, mjData*)`` for these offsets."""
    import numba
    from llvmlite import ir
    from numba import types
    from numba.core import cgutils  # noqa: F401 - numba's code generation helpers
    from numba.extending import intrinsic

    m_nud, o_qpos, o_qvel, o_ctrl, o_ud = _offsets()

    @intrinsic
    def _field(typingctx, base, offset):
        """The double* stored at byte ``offset`` of the struct at ``base``."""
        sig = types.CPointer(types.float64)(types.voidptr, types.intp)

        def codegen(context, builder, signature, args):
            addr = builder.add(builder.ptrtoint(args[0], ir.IntType(64)), args[1])
            return builder.load(builder.inttoptr(addr, ir.PointerType(ir.PointerType(
                ir.DoubleType()))))
        return sig, codegen

    @intrinsic
    def _size(typingctx, base, offset):
        """The int64 at byte ``offset`` of the struct at ``base``."""
        sig = types.int64(types.voidptr, types.intp)

        def codegen(context, builder, signature, args):
            addr = builder.add(builder.ptrtoint(args[0], ir.IntType(64)), args[1])
            return builder.load(builder.inttoptr(addr, ir.PointerType(ir.IntType(64))))
        return sig, codegen

    @numba.cfunc(types.void(types.voidptr, types.voidptr), nopython=True, error_model="numpy")
    def control(m, d):  # pragma: no cover - runs inside MuJoCo, not in Python
        if _size(m, m_nud) != NUSERDATA:
            return
        ud = _field(d, o_ud)
        if ud[0] != SAMPLE:
            return
        q, qd, u = _field(d, o_qpos), _field(d, o_qvel), _field(d, o_ctrl)
        for i in range(3):  # the numpy law's operations, in its order
            u[i] = ud[1 + i] - (ud[4 + i] * q[i] + ud[7 + i] * qd[i])
        ud[0] = HELD

    return control


@functools.cache
def _callback() -> tuple[object | None, str | None]:
    """(the compiled callback, None), or (None, why it is unavailable), once per process."""
    try:
        with signals.held():  # a signal inside numba's compiler would be lost (held_calls)
            return _compile(), None
    except (ImportError, RuntimeError, OSError) as exc:
        return None, f"{type(exc).__name__}: {exc}"


def available() -> bool:
    """Whether the callback can be used here (numba imports and the offsets check out)."""
    return _callback()[0] is not None


def why_not() -> str | None:
    """Why :func:`available` is False (None when it is True)."""
    return _callback()[1]


@contextlib.contextmanager
def installed() -> Iterator[bool]:
    """Within the block the callback is MuJoCo's ``mjcb_control`` (True), or it could not be
    (False: unavailable, or another ``mjcb_control`` is installed, which is left as it is).
    Nested and concurrent blocks share one installation."""
    global _users
    if not available():
        yield False
        return
    cf = _callback()[0]
    with _lock:
        current = mujoco.get_mjcb_control() if _users == 0 else cf.ctypes
        ours = current is None or current is cf.ctypes
        if ours:
            if _users == 0:
                mujoco.set_mjcb_control(cf.ctypes)
            _users += 1
    if not ours:
        yield False
        return
    try:
        yield True
    finally:
        with _lock:
            _users -= 1
            if _users == 0:
                mujoco.set_mjcb_control(None)


def rows(ff: np.ndarray, kp: np.ndarray, kd: np.ndarray, substeps: int) -> np.ndarray:
    """The rollout's inputs (B, n * substeps, NUSERDATA) for the feedforward ff (B, n, 3):
    SAMPLE at each period's first physics step, HELD at its others."""
    b, n, _ = ff.shape
    out = np.empty((b, n, substeps, NUSERDATA))
    out[..., LAYOUT["flag"]] = HELD
    out[:, :, 0, 0] = SAMPLE
    out[..., LAYOUT["ff"]] = ff[:, :, None, :]
    out[..., LAYOUT["kp"]] = kp
    out[..., LAYOUT["kd"]] = kd
    return out.reshape(b, n * substeps, NUSERDATA)


def _inputs(q_des, qd_des, kp, kd, g, control):  # pragma: no cover - compiled by numba
    """The rollout's inputs (B, m, sub, NUSERDATA): the feedforward kp q_des + kd qd_des + g
    (PDController.feedforward's operations) at every physics step of each period."""
    for i in range(control.shape[0]):
        for p in range(control.shape[1]):
            for j in range(3):
                f = kp[j] * q_des[i, p, j]
                f += kd[j] * qd_des[i, p, j]
                f += g[j]
                for s in range(control.shape[2]):
                    control[i, p, s, 1 + j] = f


def _log(sens, pos, vel, acc0, sub, q_des, qd_des, kp, kd, g, gravity, q, qd, u, qdd
         ):  # pragma: no cover - compiled by numba
    """One rollout call's log, sample by sample, from the sensors of each period's first step
    (evaluated at its start): the state (the joint sensors at ``pos``, ``vel``), the torque of
    the law (ff - (kp q + kd qd): the applied operations, so bit-identical), and the joint
    accelerations from E's accelerometer at ``acc0`` (``spinbot.simulator.joint_accelerations``'
    operations). Returns the number of torques MuJoCo would refuse (|u| > mjMAXVAL or NaN)."""
    nbad = 0
    for i in range(q.shape[0]):
        for p in range(q.shape[1]):
            for j in range(3):
                q[i, p, j] = sens[i, p * sub, pos[j]]
                qd[i, p, j] = sens[i, p * sub, vel[j]]
            for j in range(3):
                f = kp[j] * q_des[i, p, j]
                f += kd[j] * qd_des[i, p, j]
                f += g[j]
                fb = kp[j] * q[i, p, j]
                fb += kd[j] * qd[i, p, j]
                v = f - fb
                u[i, p, j] = v
                if not abs(v) <= mujoco.mjMAXVAL:
                    nbad += 1
            a0 = sens[i, p * sub, acc0] + gravity[0]
            a1 = sens[i, p * sub, acc0 + 1] + gravity[1]
            a2 = sens[i, p * sub, acc0 + 2] + gravity[2]
            c, s = np.cos(q[i, p, 1]), np.sin(q[i, p, 1])
            a_r = a0 * c
            a_r += a1 * s
            a_t = a1 * c
            a_t -= a0 * s
            w = qd[i, p, 1]
            a_t -= 2.0 * qd[i, p, 2] * w
            a_t /= q[i, p, 2]
            a_r += q[i, p, 2] * w * w
            qdd[i, p, 0] = a2
            qdd[i, p, 1] = a_t
            qdd[i, p, 2] = a_r
    return nbad


@dataclass(frozen=True)
class Kernels:
    """The native path's compiled kernels (numba, nogil: the groups' threads run them in
    parallel)."""

    inputs: Callable
    log: Callable


@functools.cache
def kernels() -> Kernels:
    """:func:`_inputs` and :func:`_log` compiled, once per process (needs numba, as the
    callback does)."""
    import numba

    jit = numba.njit(nogil=True, cache=False, error_model="numpy")
    # compiled on their first call: from the main thread, signals wait for it (held_calls)
    return Kernels(signals.held_calls(jit(_inputs)), signals.held_calls(jit(_log)))
