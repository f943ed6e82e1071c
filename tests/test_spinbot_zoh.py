"""spinbot.zoh: the digital PD's zero-order hold inside MuJoCo's step (a native mjcb_control),
against the same law held by Python period by period: bit-identical logs, other models left
alone, a foreign callback respected, and the desired trajectories' compiled evaluation."""

import ctypes
import threading

import mujoco
import numpy as np
import pytest

from spinbot import zoh
from spinbot.generation import trajectory_limits
from spinbot.model import build_model
from spinbot.simulator import Simulator, Unstable
from spinbot.trajectories import make_excitation

DT = 0.002


def _desired(b, n, seed=1, family="sinusoids"):
    m = build_model(scene=False)
    exc = make_excitation(family, b, n * DT, trajectory_limits(m, 0.05),
                          np.random.default_rng(seed), fmax=2.0)
    return exc.evaluate(np.arange(n) * DT, DT)


def _run(native, b, n, threads, substeps, pieces=2, seed=1):
    q_des, qd_des = _desired(b, n, seed)
    sim = Simulator(build_model(scene=False), nsim=b, threads=threads, substeps=substeps,
                    native=native)
    sim.reset(q_des[:, 0], qd_des[:, 0])
    logs = []
    for part in np.array_split(np.arange(n), pieces):
        logs.append(sim.run(q_des[:, part], qd_des[:, part]))
    return {k: np.concatenate([lg[k] for lg in logs], axis=1) for k in logs[0]}


def test_the_callback_is_available_and_the_model_carries_its_userdata():
    assert zoh.available(), zoh.why_not()
    m = build_model()
    assert m.nuserdata == zoh.NUSERDATA
    assert Simulator(build_model(scene=False), nsim=1).native


@pytest.mark.parametrize("b,n,threads,substeps,pieces", [
    (7, 3001, 1, 1, 2), (50, 2000, 2, 1, 3), (5, 400, 1, 3, 2), (300, 700, 2, 1, 1),
])
def test_native_hold_is_bit_identical_to_the_python_hold(b, n, threads, substeps, pieces):
    """Any batch, threads, substeps and split into runs: the same q, qd, qdd and u."""
    native = _run(True, b, n, threads, substeps, pieces)
    python = _run(False, b, n, threads, substeps, pieces)
    for k in ("q", "qd", "qdd", "u"):
        np.testing.assert_array_equal(native[k], python[k], err_msg=k)


def test_the_held_torque_is_the_law_at_the_sample():
    """u_k = kp (q_des - q) + kd (qd_des - qd) + g at the sampled state, held: the logged
    acceleration obeys the logged torque (the analytic dynamics, to round-off)."""
    from spinbot.dynamics import inverse_dynamics
    from spinbot.model import read_params

    q_des, qd_des = _desired(3, 500)
    sim = Simulator(build_model(scene=False), nsim=3)
    sim.reset(q_des[:, 0], qd_des[:, 0])
    log = sim.run(q_des, qd_des)
    c = sim.controller
    np.testing.assert_allclose(log["u"], c.torque(log["q"], log["qd"], q_des, qd_des),
                               rtol=1e-12, atol=1e-9)
    tau = inverse_dynamics(log["q"], log["qd"], log["qdd"], read_params(sim.model))
    np.testing.assert_allclose(tau, log["u"], atol=1e-6)


def test_other_models_are_left_alone_while_it_is_installed():
    """A model without the userdata rows (any other simulation of the process), and a Spinbot
    whose userdata flag is not SAMPLE, step exactly as without the callback."""
    other = mujoco.MjModel.from_xml_string(
        '<mujoco><worldbody><body><joint name="j" type="hinge"/><geom type="capsule" size="0.1" '
        'fromto="0 0 0 0 0 1"/></body></worldbody><actuator><motor joint="j"/></actuator>'
        '</mujoco>')
    spin = build_model(scene=False)

    def trajectory(m):
        d = mujoco.MjData(m)
        d.ctrl[:] = 0.3
        d.qvel[:] = 0.1
        out = []
        for _ in range(200):
            mujoco.mj_step(m, d)
            out.append(np.concatenate([d.qpos, d.qvel, d.ctrl]))
        return np.array(out)

    before = [trajectory(m) for m in (other, spin)]
    with zoh.installed() as ok:
        assert ok
        during = [trajectory(m) for m in (other, spin)]
    for a, b in zip(before, during, strict=True):
        np.testing.assert_array_equal(a, b)


def test_installs_are_counted_and_a_foreign_callback_is_respected():
    assert mujoco.get_mjcb_control() is None
    errors = []

    def use():
        try:
            with zoh.installed() as ok:
                assert ok and mujoco.get_mjcb_control() is not None
                _run(True, 4, 300, 1, 1)
        except Exception as exc:  # noqa: BLE001 - reported below
            errors.append(exc)

    threads = [threading.Thread(target=use) for _ in range(3)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    assert not errors and mujoco.get_mjcb_control() is None
    # another program's callback: left installed, and the simulator holds the PD in Python
    calls = []
    foreign = ctypes.CFUNCTYPE(None, ctypes.c_void_p, ctypes.c_void_p)(
        lambda m, d: calls.append(1))
    mujoco.set_mjcb_control(foreign)
    try:
        with zoh.installed() as ok:
            assert not ok
        log = _run(True, 2, 50, 1, 1)  # through the Python hold: same numbers
        assert calls and mujoco.get_mjcb_control() is foreign
    finally:
        mujoco.set_mjcb_control(None)
    np.testing.assert_array_equal(log["u"], _run(True, 2, 50, 1, 1)["u"])


def test_a_refused_torque_in_the_native_hold_names_its_sample():
    sim = Simulator(build_model(scene=False), nsim=3)
    assert sim.native
    sim.reset(np.tile([0.0, 0.0, 0.5], (3, 1)), np.zeros((3, 3)))
    q_des = np.tile([0.0, 0.0, 0.5], (3, 900, 1))
    q_des[2, 700:, 0] = 1e12  # in the second rollout call of the run
    with pytest.raises(Unstable) as exc:
        sim.run(q_des, np.zeros_like(q_des))
    assert (exc.value.row, exc.value.sample, exc.value.joint) == (2, 700, 0)


@pytest.mark.parametrize("family", ["sinusoids", "random"])
def test_compiled_trajectories_match_the_closed_form_and_any_split(family):
    m = build_model(scene=False)
    exc = make_excitation(family, 4, 100.0, trajectory_limits(m, 0.05),
                          np.random.default_rng(3), fmax=2.0)
    t = np.arange(50_000) * DT
    q, qd = exc.evaluate(t, DT)
    q32, qd32 = exc.evaluate(t)  # no period: the float32 closed form
    np.testing.assert_allclose(q, q32, atol=1e-5)
    np.testing.assert_allclose(qd, qd32, atol=1e-4)
    # float64 closed form (sinusoids): the rotations stay within 1e-11
    if family == "sinusoids":
        ang = 2 * np.pi * (exc.freq[:, None] * t[None, :, None, None] + exc.phase[:, None]
                           / (2 * np.pi))
        exact = exc.center + exc.half * (exc.amp[:, None] * np.sin(ang)).sum(-1)
        assert np.abs(q - exact).max() < 1e-11
    part, _ = exc.evaluate(t[1234:4321], DT)  # the same numbers for a piece
    np.testing.assert_array_equal(part, q[:, 1234:4321])
    out = (np.empty_like(part), np.empty_like(part))
    got = exc.evaluate(t[1234:4321], DT, out=out)
    assert got[0] is out[0] and got[1] is out[1]
    np.testing.assert_array_equal(out[0], part)
