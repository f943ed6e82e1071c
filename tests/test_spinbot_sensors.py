"""spinbot.sensors: noise of the requested size; Savitzky-Golay derivatives of positions."""

import argparse

import numpy as np
import pytest

from robokit.errors import InputError
from spinbot import sensors
from spinbot.generation import GenerateConfig, generate_dataset


def test_noise_and_savgol():
    clean = generate_dataset(GenerateConfig(samples=1000, seed=1))
    noisy = generate_dataset(GenerateConfig(samples=1000, seed=1, noise={"q": 1e-4}))
    assert np.std(noisy.q - clean.q) == pytest.approx(1e-4, rel=0.1)
    diff = generate_dataset(GenerateConfig(samples=1000, seed=1, differentiate="savgol"))
    inner = slice(20, -20)
    np.testing.assert_allclose(diff.qd[inner], clean.qd[inner], atol=1e-2 * np.abs(clean.qd).max())
    assert np.abs(diff.qdd[inner] - clean.qdd[inner]).max() < 0.1 * np.abs(clean.qdd).max()


def test_savgol_is_exact_on_cubics():
    t = np.arange(200) * 0.002
    q = (1 + 2 * t - 3 * t**2 + 0.5 * t**3)[None, :, None]
    qd, qdd = sensors.differentiate(q, 0.002, 21, 3)
    np.testing.assert_allclose(qd[0, :, 0], 2 - 6 * t + 1.5 * t**2, rtol=1e-9, atol=1e-9)
    np.testing.assert_allclose(qdd[0, :, 0], -6 + 3 * t, rtol=1e-8, atol=1e-8)


def test_parse_noise():
    assert sensors.parse_noise("0.1") == {k: 0.1 for k in sensors.NOISE_KEYS}
    assert sensors.parse_noise("q=1e-4,u=0.2") == {"q": 1e-4, "u": 0.2}
    for bad in ("x=1", "q=a", "abc"):
        with pytest.raises(argparse.ArgumentTypeError):
            sensors.parse_noise(bad)
    with pytest.raises(InputError, match="finite std"):
        sensors.check_noise({"q": float("nan")})
