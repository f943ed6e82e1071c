"""spinbot.generation: configuration, determinism, chunking, metadata."""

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
