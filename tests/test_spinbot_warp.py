"""spinbot.warp_backend: the MuJoCo Warp backend gives the CPU backend's logs to float32
precision, and the logs still obey their torques (run on Warp's CPU device here: slow, the
first run compiles MuJoCo Warp's kernels for minutes, cached in ~/.cache/warp)."""

import dataclasses
import sys

import numpy as np
import pytest

from robokit.errors import InputError
from spinbot.generation import GenerateConfig, generate_dataset


def test_without_the_extra_one_line(monkeypatch, capsys):
    from spinbot import cli, warp_backend

    monkeypatch.setitem(sys.modules, "mujoco_warp", None)  # import fails as if not installed
    with pytest.raises(InputError, match=r"pip install 'hw5-robot-learning\[gpu\]'"):
        warp_backend.load()
    status = cli.main(["generate", "--out", "x.npz", "--backend", "warp"])
    err = capsys.readouterr().err
    assert status == 2 and err.count("\n") == 1 and "[gpu]" in err, err


@pytest.fixture(scope="module")
def pair():
    """The same 4 x 600 samples (fmax 2 Hz) from both backends."""
    cfg = GenerateConfig(samples=600, trajectories=4, seed=2, fmax=2.0)
    return generate_dataset(cfg), generate_dataset(dataclasses.replace(cfg, backend="warp"))


@pytest.mark.slow
def test_warp_logs_match_the_cpu_run(pair):
    cpu, warp = pair
    np.testing.assert_array_equal(warp.t, cpu.t)
    np.testing.assert_array_equal(warp.q_des, cpu.q_des)
    for key in ("q", "qd", "qdd", "u"):
        a, b = getattr(cpu, key), getattr(warp, key)
        scale = np.abs(a).max(axis=0)
        assert np.all(np.abs(b - a).max(axis=0) <= 1e-4 * scale), key
    assert "Warp (float32)" in warp.meta["integrator"]


@pytest.mark.slow
def test_warp_logs_obey_their_torques(pair):
    from spinbot import identify, sensors
    from spinbot.bench import consistency

    _, warp = pair
    assert np.all(consistency(warp) < 2e-2)
    b, n = 4, 600
    log = {k: getattr(warp, k).reshape(b, n, 3).copy() for k in ("q", "qd", "qdd", "u")}
    sensors.apply(log, {}, np.random.default_rng(0), warp.meta["log_dt"], "savgol")
    pos = dataclasses.replace(warp, **{k: v.reshape(b * n, 3) for k, v in log.items()})
    f = identify.fit(pos, "rigid")  # from the positions alone
    np.testing.assert_allclose([f.m1, f.m2, f.g], [1.0, 1.5, 9.81], rtol=1e-2)


@pytest.mark.slow
def test_bench_reports_the_warp_backend_apart():
    from spinbot import bench

    w = bench.run_warp(samples=20, trajectories=2, repeats=1)
    assert w["device"] in ("cpu",) or w["device"].startswith("cuda")
    assert w["samples"] == 40 and w["generate_samples_per_s"] > 0 and w["compile_s"] > 0


@pytest.mark.slow
def test_the_cli_on_warp_prints_its_lines_and_nothing_of_warps(tmp_path):
    """Its result and its one note (no GPU here); no banner, no "Module ... load" lines."""
    import subprocess

    r = subprocess.run([sys.executable, "-m", "spinbot", "generate", "--out",
                        str(tmp_path / "g.npz"), "--backend", "warp", "--samples", "50",
                        "--no-progress"], capture_output=True, text=True, timeout=900)
    assert r.returncode == 0, r.stderr
    assert r.stdout.startswith("wrote 50 samples") and len(r.stdout.splitlines()) == 1, r
    assert all(line.startswith("spinbot: note: ") for line in r.stderr.splitlines()), r.stderr
