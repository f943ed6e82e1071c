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
Python instead) when another program's ``mjcb_control`` is installed.
"""

from __future__ import annotations

import contextlib
import ctypes
import threading
from collections.abc import Iterator

import mujoco
import numpy as np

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
_users = 0
_compiled: list = []  # [numba cfunc] once compiled
_failed: list[str] = []  # why the callback is unavailable, once known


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


def available() -> bool:
    """Whether the callback can be used here (numba imports and the offsets check out)."""
    if _compiled:
        return True
    if _failed:
        return False
    with _lock:
        if not _compiled and not _failed:
            try:
                _compiled.append(_compile())
            except (ImportError, RuntimeError, OSError) as exc:
                _failed.append(f"{type(exc).__name__}: {exc}")
    return bool(_compiled)


def why_not() -> str | None:
    """Why :func:`available` is False (None when it is True or not yet asked)."""
    return _failed[0] if _failed else None


@contextlib.contextmanager
def installed() -> Iterator[bool]:
    """Within the block the callback is MuJoCo's ``mjcb_control`` (True), or it could not be
    (False: unavailable, or another ``mjcb_control`` is installed, which is left as it is).
    Nested and concurrent blocks share one installation."""
    global _users
    if not available():
        yield False
        return
    cf = _compiled[0]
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
