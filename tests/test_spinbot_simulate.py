import dataclasses

import numpy as np
import pytest

from robokit.errors import InputError
from spinbot.dynamics import inverse_dynamics
from spinbot.model import build_model, joint_ranges, read_params
from spinbot.simulate import GenerateConfig, generate, generate_dataset
from spinbot.trajectories import FAMILIES, make_excitation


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


def test_pd_tracks_desired_trajectory():
    cfg = GenerateConfig(samples=2000)
    ds = generate_dataset(cfg)
    m = build_model()
    lim = joint_ranges(m)
    w = lim[:, 1] - lim[:, 0]
    exc = make_excitation(cfg.trajectory, 1, 4.0, np.stack([lim[:, 0] + 0.15 * w,
                          lim[:, 1] - 0.15 * w], 1), np.random.default_rng(0), fmax=cfg.fmax)
    q_des, _ = exc.evaluate(ds.t)
    err = np.abs(ds.q - q_des[0]).max(axis=0)
    assert np.all(err < 0.1 * w), err  # tracking error well below the range


@pytest.mark.parametrize("family", FAMILIES)
def test_trajectory_velocity_is_derivative(family):
    lim = np.array([[-0.4, 0.4], [-1.0, 1.0], [0.2, 0.8]])
    exc = make_excitation(family, 2, 2.0, lim, np.random.default_rng(3))
    t = np.linspace(0.1, 1.9, 50)
    h = 1e-5
    qp, _ = exc.evaluate(t + h)
    qm, _ = exc.evaluate(t - h)
    _, qd = exc.evaluate(t)
    np.testing.assert_allclose((qp - qm) / (2 * h), qd, atol=2e-2 * np.abs(qd).max())
    q, _ = exc.evaluate(np.linspace(0, 2, 2001))
    assert np.all(q >= lim[:, 0] - 1e-6) and np.all(q <= lim[:, 1] + 1e-6)


def test_same_seed_same_data_any_threads():
    a = generate_dataset(GenerateConfig(samples=300, trajectories=5, seed=9, threads=1,
                                        noise={"u": 0.1}))
    b = generate_dataset(GenerateConfig(samples=300, trajectories=5, seed=9, threads=2,
                                        noise={"u": 0.1}))
    c = generate_dataset(GenerateConfig(samples=300, trajectories=5, seed=10, threads=2,
                                        noise={"u": 0.1}))
    assert np.array_equal(a.signals, b.signals)
    assert not np.array_equal(a.signals, c.signals)


def test_chunked_generation_matches_single_chunk(monkeypatch):
    cfg = GenerateConfig(samples=400, trajectories=6, seed=2)
    whole = generate_dataset(cfg)
    import spinbot.simulate as sim

    monkeypatch.setattr(sim, "CHUNK_SAMPLES", 500)  # one trajectory per chunk
    chunks = list(generate(cfg))
    assert len(chunks) == 6
    np.testing.assert_array_equal(np.concatenate([c.signals for c in chunks]), whole.signals)
    monkeypatch.setattr(sim, "CHUNK_SAMPLES", 150)  # and each trajectory in 3 pieces of time
    pieces = list(generate(cfg))
    np.testing.assert_array_equal(np.concatenate([c.signals for c in pieces]), whole.signals)


def test_noise_and_savgol():
    clean = generate_dataset(GenerateConfig(samples=1000, seed=1))
    noisy = generate_dataset(GenerateConfig(samples=1000, seed=1, noise={"q": 1e-4}))
    assert np.std(noisy.q - clean.q) == pytest.approx(1e-4, rel=0.1)
    diff = generate_dataset(GenerateConfig(samples=1000, seed=1, differentiate="savgol"))
    inner = slice(20, -20)
    np.testing.assert_allclose(diff.qd[inner], clean.qd[inner], atol=1e-2 * np.abs(clean.qd).max())
    assert np.abs(diff.qdd[inner] - clean.qdd[inner]).max() < 0.1 * np.abs(clean.qdd).max()


@pytest.mark.parametrize("kw", [dict(samples=0), dict(trajectory="zigzag"), dict(noise={"x": 1}),
                                dict(noise={"u": -1}), dict(differentiate="savgol", samples=5)])
def test_bad_config(kw):
    with pytest.raises(InputError):
        GenerateConfig(**kw)


def test_q3_range_reaching_zero_is_rejected():
    cfg = GenerateConfig(margin=0.0)
    import spinbot.simulate as sim

    m = build_model()
    m.jnt_range[m.joint("q3").id] = (-0.2, 0.8)
    with pytest.raises(InputError, match="reaches 0"):
        sim.trajectory_limits(m, cfg.margin)


def test_metadata_reproduces():
    ds = generate_dataset(GenerateConfig(samples=50, seed=3, overrides={"m2": 2.0}))
    meta = ds.meta
    assert meta["params"]["m2"] == pytest.approx(2.0)
    cfg = GenerateConfig(**meta["config"])
    again = generate_dataset(cfg)
    assert np.array_equal(again.signals, ds.signals)
    assert dataclasses.asdict(cfg)["seed"] == 3
