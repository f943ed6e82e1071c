"""End effectors mounted at E, and what identification makes of them."""

import subprocess
import sys

import pytest

from robokit.errors import InputError
from spinbot import identify
from spinbot.effectors import available
from spinbot.generation import GenerateConfig, generate_dataset
from spinbot.model import build_model, read_params


def test_effectors_available_and_mounted():
    assert {"gripper", "racket"} <= set(available())
    for name, mass in (("gripper", 0.4), ("racket", 0.25)):
        p = read_params(build_model(end_effector=name))
        assert p.m2 == pytest.approx(1.5 + mass)  # the subtree at E
        assert p.m1 == pytest.approx(1.0, rel=1e-9)
    with pytest.raises(InputError, match="choose one of"):
        build_model(end_effector="flamethrower")


def test_point_mass_gripper_adds_to_m2():
    ds = generate_dataset(GenerateConfig(samples=1000, trajectories=2,
                                         overrides={"end_effector": "gripper"}))
    f = identify.fit(ds, "rigid")
    assert f.m2 == pytest.approx(1.9, rel=1e-6)
    assert f.m1 == pytest.approx(1.0, rel=1e-6)
    assert f.rmse.max() < 1e-6


def test_racket_inertia_breaks_point_mass_and_rotor_term_absorbs_it():
    ds = generate_dataset(GenerateConfig(samples=1000, trajectories=2,
                                         overrides={"end_effector": "racket"}))
    rigid = identify.fit(ds, "rigid")
    assert rigid.rmse[1] > 1e-3  # joint 2 is no longer explained by point masses
    rotor = identify.fit(ds, "rotor")
    got = dict(zip(rotor.names, rotor.theta, strict=True))
    assert got["I2"] == pytest.approx(0.006, rel=1e-6)  # the racket's Izz about its COM
    assert got["m2"] == pytest.approx(1.75, rel=1e-6)
    assert rotor.rmse.max() < 1e-6
    train, test = identify.split_holdout(ds)
    support = {r["term"]: r["supported"] for r in identify.term_support(train, test)}
    assert support["rotor"]


@pytest.fixture
def spinbot_cli(tmp_path):
    """Run ``python -m spinbot ARGS`` in a temporary folder."""
    def run(*args):
        return subprocess.run([sys.executable, "-m", "spinbot", *args], cwd=tmp_path,
                              capture_output=True, text=True, timeout=600)
    return run


def test_cli_end_effector(spinbot_cli, tmp_path):
    r = spinbot_cli("generate", "--out", "r.npz", "--samples", "300", "--end-effector", "racket")
    assert r.returncode == 0, r.stderr
    assert (tmp_path / "r.npz").is_file()
    r = spinbot_cli("generate", "--out", "x.npz", "--end-effector", "hat")
    assert r.returncode == 2 and "choose one of" in r.stderr
