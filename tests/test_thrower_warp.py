"""thrower.warp_backend: the MuJoCo Warp backend, run on Warp's CPU device against the CPU
backend (issue 21): the same landing points within 1 mm (0.1 mm tested) and rewards within 1e-3
relative, the same release; it never runs (nor imports warp) unless asked, and says so in one
line where it cannot run. The comparisons compile Warp's kernels on first use (minutes on a 2-core machine,
cached in ~/.cache/warp afterwards): they are marked slow."""

import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from robokit.errors import InputError
from robokit.paths import model_path
from thrower import ThrowTask
from thrower.bench import accuracy_throws


def test_the_warp_backend_is_not_imported_unless_asked():
    code = ("import sys, numpy as np\n"
            "from thrower import ThrowTask\n"
            "ThrowTask(physics='fast', threads=1).rewards(np.zeros((2, 10)))\n"
            "from thrower import cli\n"
            "cli.build_parser()\n"
            "bad = [m for m in ('warp', 'mujoco_warp', 'thrower.warp_backend') if m in sys.modules]\n"
            "assert not bad, bad\n")
    subprocess.run([sys.executable, "-c", code], check=True, timeout=300)


def test_without_the_extra_it_says_so(monkeypatch):
    monkeypatch.setitem(sys.modules, "mujoco_warp", None)
    monkeypatch.setitem(sys.modules, "warp", None)
    task = ThrowTask(physics="fast", backend="warp")
    with pytest.raises(InputError, match=r"not installed.*\[gpu\]") as exc:
        task.rewards(np.zeros((1, 10)))
    assert "\n" not in str(exc.value)


def _no_cuda(monkeypatch):
    """This machine as one without a CUDA device, whatever it has."""
    import warp as wp

    monkeypatch.setattr(wp, "get_cuda_device_count", lambda: 0)


def test_without_a_cuda_device_it_says_so(monkeypatch):
    _no_cuda(monkeypatch)
    with pytest.raises(InputError, match="no CUDA device.*--warp-device cpu") as exc:
        ThrowTask(physics="fast", backend="warp").rewards(np.zeros((1, 10)))
    assert "\n" not in str(exc.value)


def test_cli_refuses_in_one_line(in_process, monkeypatch):
    _no_cuda(monkeypatch)
    rc, out, err = in_process("thrower", "rollout", "--backend", "warp", "--physics", "fast")
    assert rc == 2 and len(err.strip().splitlines()) == 1 and "CUDA" in err, err


def _homework_throws():
    """The homework's groups, a few of each: mean policies, perturbations, random throws."""
    g = accuracy_throws()
    return np.concatenate([g["mean policies"][[0, 3, 6, 7, 8]], g["near them"][::45],
                           g["sigma=100"][:4]])


@pytest.mark.slow
@pytest.mark.parametrize("physics", ["fast", "accurate"])
def test_warp_on_the_cpu_device_matches_the_cpu_backend(physics):
    th = _homework_throws()
    cpu = ThrowTask(physics=physics, threads=1).rollout(th)
    warp = ThrowTask(physics=physics, backend="warp", warp_device="cpu").rollout(th)
    assert not cpu.unstable.any() and not warp.unstable.any()
    landing = np.linalg.norm(warp.ball_final - cpu.ball_final, axis=1)
    # the bounds: 1 mm and 1e-3; measured 0.016 (fast) and 0.019 mm (accurate) at worst,
    # rewards 9e-5 and 1.8e-4 relative, the ball in the hand 0.012 mm (docs/thrower.md)
    assert landing.max() < 1e-4, landing
    np.testing.assert_allclose(warp.reward, cpu.reward, rtol=1e-3)
    # the release: held by the weld up to the release step, free flight after it, on both
    rel = ThrowTask().config.release_step
    np.testing.assert_allclose(warp.ball_pos, cpu.ball_pos, rtol=0, atol=1e-4)
    vx = warp.ball_vel[:, rel + 1:, 0]
    np.testing.assert_allclose(vx, vx[:, :1].repeat(vx.shape[1], 1), rtol=0, atol=1e-4)
    assert np.abs(np.diff(warp.ball_vel[:, rel - 3:rel, 0], axis=1)).max() > 1e-2  # swung


def _swinging(m):
    """A state mid-swing on a fresh MjData: the arm turning fast, the ball lagging in the weld,
    and no body velocities from any earlier evaluation."""
    import mujoco

    d = mujoco.MjData(m)
    mujoco.mj_resetDataKeyframe(m, d, 0)
    kp, kd = 1400.0, 74.83314773547883
    for k in range(3):
        t = k * m.opt.timestep
        d.ctrl[:] = kp * np.array([-np.pi + 10 * t * t, 5 * t]) + kd * np.array([20 * t, 5.0])
        mujoco.mj_step(m, d)
    fresh = mujoco.MjData(m)
    fresh.qpos[:], fresh.qvel[:], fresh.ctrl[:] = d.qpos, d.qvel, d.ctrl
    return fresh


@pytest.mark.slow
def test_the_welds_reference_acceleration_is_that_of_this_state():
    """The weld's aref holds -Jdot qvel of the hand (12 m/s^2 here). mujoco_warp 4.0.0 takes it
    from the previous evaluation's velocities (none, on a fresh Data); the backend's correction
    makes it this state's, as on the CPU. If the unpatched value ever agrees, upstream fixed it
    and the correction can go."""
    import mujoco
    import warp as wp

    from thrower import warp_backend

    _, mjw = warp_backend._import()
    m = mujoco.MjModel.from_xml_path(str(model_path("thrower", "scene.xml")))
    cpu = _swinging(m)
    mujoco.mj_forward(m, cpu)
    arefs = {}
    with wp.ScopedDevice("cpu"):
        mw = mjw.put_model(m)
        for fixed in (False, True):
            d = mjw.put_data(m, _swinging(m), nworld=1)
            if fixed:
                with warp_backend._constraints_at_this_state():
                    mjw.forward(mw, d)
            else:
                mjw.forward(mw, d)
            arefs[fixed] = d.efc.aref.numpy().ravel()[: cpu.nefc]
    scale = np.abs(cpu.efc_aref).max()
    assert np.abs(arefs[True] - cpu.efc_aref).max() < 1e-5 * scale, (arefs[True], cpu.efc_aref)
    assert np.abs(arefs[False] - cpu.efc_aref).max() > 1e-2 * scale  # the upstream lag


@pytest.mark.slow
def test_bench_reports_warp_beside_the_cpu():
    from thrower import bench

    r = bench.run(ThrowTask(physics="fast", threads=1, warp_device="cpu"), batch=3, repeats=1,
                  warp=True)
    w = r["warp"]
    assert w["device"] == "cpu" and w["rewards_per_s"] > 0 and w["first_call_s"] > 0
    assert w["landing_diff_mm"] < 0.1 and w["reward_diff_rel"] < 1e-3
    assert r["rewards_per_s"] > 0  # the CPU rows are still there


@pytest.mark.slow
def test_the_cli_on_warp_prints_its_result_and_nothing_of_warps():
    """No banner, no "CUDA driver not available", no "Module ... load on device" lines."""
    r = subprocess.run([sys.executable, "-m", "thrower", "rollout", "--backend", "warp",
                        "--warp-device", "cpu", "--physics", "fast"],
                       capture_output=True, text=True, timeout=900)
    assert r.returncode == 0, r.stderr
    assert r.stderr == "" and len(r.stdout.splitlines()) == 1 and "reward" in r.stdout, r


def _gpu_bench(tmp_path, python, env=None):
    root = Path(__file__).resolve().parents[1]
    out = tmp_path / "gpu"
    r = subprocess.run(["bash", str(root / "scripts" / "gpu-bench.sh"), python, str(out)],
                       capture_output=True, text=True, timeout=300, cwd=root,
                       env={**os.environ, **(env or {})})
    return r, out


def test_the_gpu_bench_script_refuses_without_the_extra(tmp_path):
    r, out = _gpu_bench(tmp_path, "/bin/false")  # a Python that cannot import warp
    assert r.returncode == 2 and r.stdout == "" and "[gpu]" in r.stderr, r
    assert len(r.stderr.splitlines()) == 1 and not out.exists()


def test_the_gpu_bench_script_refuses_without_a_cuda_device(tmp_path):
    # no CUDA device visible, on any machine (a GPU one included: the test never measures)
    r, out = _gpu_bench(tmp_path, sys.executable, {"CUDA_VISIBLE_DEVICES": ""})
    assert r.returncode == 2 and "no CUDA device" in r.stderr, r
    assert len(r.stderr.splitlines()) == 1 and not out.exists()
