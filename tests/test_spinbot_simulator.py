"""spinbot.simulator: the batched physics logs samples that obey the rigid-body model."""

import mujoco
import numpy as np
import pytest

from spinbot.controller import loop_margins
from spinbot.dynamics import inverse_dynamics
from spinbot.generation import GenerateConfig, generate_dataset
from spinbot.model import build_model, joint_ranges, read_params
from spinbot.simulator import Simulator, Unstable, check_trajectories
from spinbot.trajectories import FAMILIES


@pytest.mark.parametrize("family", FAMILIES)
def test_logged_u_is_inverse_dynamics(family):
    ds = generate_dataset(GenerateConfig(samples=1500, trajectories=3, trajectory=family, seed=4))
    p = read_params(build_model())
    u = inverse_dynamics(ds.q, ds.qd, ds.qdd, p)
    np.testing.assert_allclose(u, ds.u, rtol=1e-8, atol=1e-8 * np.abs(ds.u).max())
    rng = joint_ranges(build_model())
    assert np.all(ds.q >= rng[:, 0]) and np.all(ds.q <= rng[:, 1])
    assert np.allclose(np.diff(ds.t[:1500]), 0.002)


def test_logged_u_with_damping_and_rotor():
    ov = dict(damping=(0.5, 0.2, 0.3), rotor_inertia=0.05, m1=0.6, g=9.0)
    ds = generate_dataset(GenerateConfig(samples=1000, trajectories=2, overrides=ov))
    p = read_params(build_model(**ov))
    np.testing.assert_allclose(inverse_dynamics(ds.q, ds.qd, ds.qdd, p), ds.u, rtol=1e-8,
                               atol=1e-8 * np.abs(ds.u).max())


@pytest.fixture(scope="module")
def clean():
    """Noise-free data of issue 9's measurement: 4 trajectories of 5000 samples, seed 2."""
    return generate_dataset(GenerateConfig(samples=5000, trajectories=4, seed=2))


def _per_trajectory(ds):
    for tr in ds.trajectories():
        yield ds.select(ds.traj == tr)


def test_logged_motion_obeys_logged_accelerations(clean):
    """Central differences of the logged q match the logged qdd: the motion is the one the
    logged torques produce (a 500 Hz hold alone leaves about half a sample, ~6e-3)."""
    dt = clean.meta["log_dt"]
    num, den = np.zeros(3), np.zeros(3)
    for tr in _per_trajectory(clean):
        cd = (tr.q[2:] - 2 * tr.q[1:-1] + tr.q[:-2]) / dt**2
        num += np.sum((cd - tr.qdd[1:-1]) ** 2, axis=0)
        den += np.sum(tr.qdd[1:-1] ** 2, axis=0)
    rms = np.sqrt(num / den)
    assert np.all(rms < 2e-2), rms
    assert np.all(rms > 1e-4), rms  # the hold is real: a continuous law would differ less


def test_logged_q_is_converged():
    cfg = dict(samples=2000, trajectories=2, seed=5, trajectory="random")
    one = generate_dataset(GenerateConfig(**cfg))
    fine = generate_dataset(GenerateConfig(**cfg, substeps=10))
    assert np.abs(one.q - fine.q).max() < 1e-5
    np.testing.assert_allclose(one.u, fine.u, atol=1e-5 * np.abs(one.u).max())


def test_logged_qdd_is_mujocos_acceleration_at_the_sample(clean):
    m = build_model(scene=False)
    d = mujoco.MjData(m)
    for i in np.random.default_rng(0).integers(0, len(clean), 50):
        d.qpos[:], d.qvel[:], d.ctrl[:] = clean.q[i], clean.qd[i], clean.u[i]
        mujoco.mj_forward(m, d)
        np.testing.assert_allclose(clean.qdd[i], d.qacc, rtol=1e-9, atol=1e-9)


def test_identification_from_positions_recovers_the_model():
    from spinbot import identify

    ds = generate_dataset(GenerateConfig(samples=5000, trajectories=4, seed=2,
                                         differentiate="savgol"))
    f = identify.fit(ds, "rigid")
    np.testing.assert_allclose([f.m1, f.m2, f.g], [1.0, 1.5, 9.81], rtol=1e-2)


def test_identification_from_logged_accelerations_is_exact(clean):
    from spinbot import identify

    f = identify.fit(clean, "rigid")
    np.testing.assert_allclose([f.m1, f.m2, f.g], [1.0, 1.5, 9.81], rtol=1e-6)


def test_torque_mujoco_would_refuse_stops_the_run():
    sim = Simulator(build_model(scene=False), nsim=3)
    sim.reset(np.tile([0.0, 0.0, 0.5], (3, 1)), np.zeros((3, 3)))
    q_des = np.tile([0.0, 0.0, 0.5], (3, 40, 1))
    q_des[1, 30:, 0] = 1e12  # trajectory 1 asks for the impossible at sample 30
    with pytest.raises(Unstable) as exc:
        sim.run(q_des, np.zeros_like(q_des))
    assert (exc.value.row, exc.value.sample, exc.value.joint) == (1, 30, 0)


@pytest.mark.parametrize("field,sample", [("q", 7), ("qdd", 3)])
def test_non_finite_or_runaway_logs_are_caught(field, sample):
    rng = joint_ranges(build_model())
    log = {k: np.zeros((2, 10, 3)) for k in ("q", "qd", "qdd", "u")}
    log["q"][...] = rng.mean(axis=1)
    check_trajectories(log, rng, 0.002)
    log[field][1, sample, 2] = np.nan if field == "qdd" else 1e9
    with pytest.raises(Unstable) as exc:
        check_trajectories(log, rng, 0.002)
    assert (exc.value.row, exc.value.sample) == (1, sample)


@pytest.mark.parametrize("b,stable", [(1.9, True), (2.1, False)])
def test_sampled_loop_stability_limit_is_real(b, stable):
    """The digital PD diverges past kd T / I = 2 (joint q1: I = m1 + m2 = 2.5 kg), as
    spinbot.controller's analysis says; the simulator itself applies no such check."""
    kd1, kp1 = b * 2.5 / 0.002, 1.0 * 2.5 / 0.002**2  # kd T / I = b, kp T^2 / I = 1
    m = build_model(scene=False, kd=(kd1, 7, 77), kp=(kp1, 30, 1000))
    p = read_params(m)
    assert (loop_margins(m, p)[0].radius < 1) == stable
    sim = Simulator(m, nsim=1)
    sim.reset(np.array([[0.01, 0.0, 0.5]]), np.zeros((1, 3)))
    q_des = np.tile([0.0, 0.0, 0.5], (1, 400, 1))
    if stable:
        log = sim.run(q_des, np.zeros_like(q_des))
        assert abs(log["q"][0, -1, 0]) < 1e-3 * 0.01
    else:
        with pytest.raises(Unstable):
            sim.run(q_des, np.zeros_like(q_des))
