"""spinbot.generation: configuration, determinism, chunking, metadata."""

import dataclasses

import numpy as np
import pytest

import spinbot.generation as gen
from robokit.errors import InputError
from spinbot.generation import GenerateConfig, generate, generate_dataset
from spinbot.model import ModelOverrides, build_model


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
    monkeypatch.setattr(gen, "CHUNK_SAMPLES", 500)  # one trajectory per chunk
    chunks = list(generate(cfg))
    assert len(chunks) == 6
    np.testing.assert_array_equal(np.concatenate([c.signals for c in chunks]), whole.signals)
    monkeypatch.setattr(gen, "CHUNK_SAMPLES", 150)  # and each trajectory in 3 pieces of time
    pieces = list(generate(cfg))
    np.testing.assert_array_equal(np.concatenate([c.signals for c in pieces]), whole.signals)
    np.testing.assert_array_equal(np.concatenate([c.desired for c in pieces]), whole.desired)


@pytest.mark.parametrize("kw", [dict(samples=0), dict(samples=1.5), dict(trajectory="zigzag"),
                                dict(noise={"x": 1}), dict(noise={"u": -1}), dict(seed=-1),
                                dict(differentiate="savgol", samples=5), dict(threads=-1),
                                dict(margin=0.5), dict(fmax=float("nan")),
                                dict(overrides={"hat": 1})])
def test_bad_config(kw):
    with pytest.raises(InputError):
        GenerateConfig(**kw)


def test_q3_range_reaching_zero_is_rejected():
    m = build_model()
    m.jnt_range[m.joint("q3").id] = (-0.2, 0.8)
    with pytest.raises(InputError, match="reaches 0"):
        gen.trajectory_limits(m, 0.0)


def test_metadata_reproduces():
    ds = generate_dataset(GenerateConfig(samples=50, seed=3, overrides={"m2": 2.0}))
    meta = ds.meta
    assert meta["params"]["m2"] == pytest.approx(2.0)
    assert meta["controller"]["kind"].startswith("digital PD") and meta["controller"]["rate_hz"] == 500
    cfg = GenerateConfig(**meta["config"])
    assert cfg.overrides == ModelOverrides(m2=2.0)
    again = generate_dataset(cfg)
    assert np.array_equal(again.signals, ds.signals)
    assert cfg.seed == 3


def _flags():
    """Every option a command line generated from the configs has."""
    from robokit.cli import Parser
    from robokit.config import add_options

    p = Parser(prog="x")
    add_options(p, GenerateConfig)
    add_options(p, ModelOverrides)
    return {s for a in p._actions for s in a.option_strings}


@pytest.mark.parametrize("kw,msg", [
    (dict(overrides=dict(damping=1e12)), "lower --damping"),
    (dict(overrides=dict(g=1e300)), "lower --gravity"),
    (dict(overrides=dict(m1=1e300)), "--m1"),
    (dict(overrides=dict(q3_range=(0.1, 1e9))), "--q3-range upper end"),
    (dict(fmax=1e6), "Nyquist"),
    (dict(fmax=100.0), "left its range"),
    (dict(overrides=dict(m2=0.3)), "unstable at inertia"),
    (dict(overrides=dict(kp=(1e9, 1e9, 1e9))), "lower --kp"),
    (dict(overrides=dict(rate=50)), "50 Hz digital PD is unstable"),
    (dict(samples=10**11), "GiB"),
])
def test_configurations_that_cannot_work_are_refused(kw, msg):
    kw = {"samples": 500, **kw}
    with pytest.raises(InputError, match=msg) as exc:
        generate_dataset(GenerateConfig(**kw))
    text = str(exc.value)
    assert "\n" not in text
    import re

    named = set(re.findall(r"--[a-z0-9-]+", text))
    assert named <= _flags(), named - _flags()  # advice names only options that exist


def test_configurations_near_the_limits_work():
    for ov in (dict(end_effector="racket"), dict(friction=(1.0, 0.5, 1.0)), dict(m2=1.0),
               dict(rate=1000)):
        ds = generate_dataset(GenerateConfig(samples=300, overrides=ov))
        assert np.all(np.isfinite(ds.signals))


def test_replay_reproduces_the_dataset_and_follows_other_models():
    from spinbot.generation import replay

    ds = generate_dataset(GenerateConfig(samples=400, trajectories=3, seed=8))
    again = replay(ds)
    np.testing.assert_allclose(again.signals, ds.signals, rtol=0, atol=1e-12)
    heavier = replay(ds, {"m2": 2.0})
    assert np.abs(heavier.q - ds.q).max() > 1e-3  # a different model moves differently
    np.testing.assert_array_equal(heavier.q_des, ds.q_des)
    part = ds.select(ds.traj != 1)  # trajectories of any subset, aligned sample for sample
    np.testing.assert_allclose(replay(part).signals, part.signals, rtol=0, atol=1e-12)
    bare = dataclasses.replace(ds, q_des=None, qd_des=None)
    with pytest.raises(InputError, match="no desired trajectory"):
        replay(bare)


@pytest.mark.parametrize("bad", [None, "abc", 5, {"samples": 10}])
def test_library_entry_points_refuse_wrong_types(bad):
    from spinbot.generation import replay

    with pytest.raises(InputError, match="GenerateConfig"):
        generate_dataset(bad)
    with pytest.raises(InputError, match="GenerateConfig"):
        next(generate(bad))
    with pytest.raises(InputError, match="Dataset"):
        replay(bad)


@pytest.mark.parametrize("kw,msg", [
    (dict(substeps=10**9), "--substeps must be an integer in \\[1, 1000\\]"),
    (dict(substeps=0), "--substeps"), (dict(samples=True), "--samples"),
    (dict(fmax=0.0), "--fmax"), (dict(margin=float("inf")), "--margin"),
    (dict(threads=1.5), "--threads"), (dict(backend="gpu"), "backend must be one of cpu, warp"),
])
def test_bounds_are_declared(kw, msg):
    with pytest.raises(InputError, match=msg):
        GenerateConfig(**kw)


def test_the_cpu_path_never_imports_warp(loaded_after):
    code = ("from spinbot.generation import GenerateConfig, generate_dataset; "
            "generate_dataset(GenerateConfig(samples=20))")
    assert loaded_after(code, ("warp", "mujoco_warp")) == []


@pytest.mark.parametrize("sig,status", [("SIGINT", 130), ("SIGTERM", 143)])
def test_long_generation_honours_signals(tmp_path, sig, status):
    """A signal inside a long simulation ends the command within a few MuJoCo calls, with
    its status and one line, and leaves nothing behind (issue 19)."""
    import signal
    import subprocess
    import sys
    import time

    out = tmp_path / "big.npz"
    cmd = [sys.executable, "-m", "spinbot", "generate", "--out", str(out), "--samples", "20000",
           "--trajectories", "64", "--substeps", "200"]  # about 2.6e8 RK4 steps: many minutes
    p = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    time.sleep(4.0)
    assert p.poll() is None, p.communicate()
    t0 = time.monotonic()
    p.send_signal(getattr(signal, sig))
    _, err = p.communicate(timeout=60)
    assert p.returncode == status, err
    assert time.monotonic() - t0 < 30
    assert err.count("\n") == 1, err
    assert list(tmp_path.iterdir()) == []
