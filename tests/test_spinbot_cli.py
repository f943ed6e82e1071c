import json

import numpy as np

from tests.conftest import run_cli, run_in_process


def spinbot(*args, check=False):
    """``spinbot ARGS`` in this process (the round trip below is the subprocess smoke test)."""
    return run_in_process("spinbot", *args, check=check)


def test_generate_identify_roundtrip(tmp_path):
    """The smoke test of the installed command, in a process of its own."""
    out = tmp_path / "data.npz"
    r = run_cli("spinbot", "generate", "--out", str(out), "--samples", "300", "--trajectories",
                "2", "--m2", "2.0", "--seed", "3", cwd=tmp_path, check=True)
    assert "wrote 600 samples" in r.stdout
    r = run_cli("spinbot", "identify", str(out), "--json", "--plot", str(tmp_path / "plots"),
                cwd=tmp_path, check=True)
    res = json.loads(r.stdout)
    for key in ("theta", "m1", "m2", "g", "stderr", "rmse", "model", "n_samples"):
        assert key in res
    assert res["m2"] == np.float64(2.0) or abs(res["m2"] - 2.0) < 1e-6
    assert res["n_samples"] == 600
    for j in (1, 2, 3):
        assert (tmp_path / "plots" / f"joint{j}.png").stat().st_size > 10_000
    summary = json.loads((tmp_path / "plots" / "summary.json").read_text())
    assert set(summary["models"]) >= {"rigid", "friction", "full"}


def test_identify_course_data_table(course_data):
    r = spinbot("identify", str(course_data), check=True)
    assert "-0.0729739" in r.stdout and "1.64966" in r.stdout
    assert "negative" in r.stdout


def test_identify_with_test_file(tmp_path):
    a, b = tmp_path / "a.csv", tmp_path / "b.txt"
    spinbot("generate", "--out", str(a), "--samples", "200", check=True)
    spinbot("generate", "--out", str(b), "--samples", "200", "--seed", "1",
            "--trajectory", "chirp", check=True)
    r = spinbot("identify", str(a), "--test", str(b), "--model", "full", "--json",
                check=True)
    res = json.loads(r.stdout)
    assert len(res["test_rmse"]) == 3 and res["model"] == "full"


def _bad(r, *words):
    assert r.returncode == 2, r
    assert "Traceback" not in r.stderr
    lines = [ln for ln in r.stderr.splitlines() if ln.strip()]
    assert len(lines) >= 1
    for w in words:
        assert w in r.stderr, (w, r.stderr)


def test_identify_bad_inputs(tmp_path):
    _bad(spinbot("identify", str(tmp_path / "missing.txt")), "missing.txt", "no such file")
    p = tmp_path / "rows.txt"
    p.write_text("1 2 3\n4 5 6\n")
    _bad(spinbot("identify", str(p)), "rows.txt", "expected 12")
    p = tmp_path / "nan.txt"
    p.write_text("\n".join(["1 2 3 4"] * 11 + ["1 inf 3 4"]) + "\n")
    _bad(spinbot("identify", str(p)), "nan.txt", "non-finite")
    p = tmp_path / "word.txt"
    p.write_text("\n".join(["1 2 3 4"] * 11 + ["1 two 3 4"]) + "\n")
    _bad(spinbot("identify", str(p)), "word.txt", "non-numeric")
    p = tmp_path / "few.txt"
    p.write_text("\n".join(["1 2"] * 12) + "\n")
    _bad(spinbot("identify", str(p)), "few.txt", "at least")


def test_generate_bad_inputs_leave_no_file(tmp_path):
    for args, word in ((["--m1", "0"], "m1"), (["--m2", "-2"], "m2"), (["--rate", "0"], "rate"),
                       (["--rate", "-5"], "rate"), (["--samples", "0"], "samples"),
                       (["--trajectory", "zigzag"], "zigzag")):
        out = tmp_path / "d.npz"
        _bad(spinbot("generate", "--out", str(out), *args), word)
        assert not out.exists()
    assert list(tmp_path.iterdir()) == []


def test_q3_range_reaching_zero_cli(tmp_path):
    out = tmp_path / "d.npz"
    _bad(spinbot("generate", "--out", str(out), "--q3-range=-0.1,0.8"), "reaches 0")
    assert not out.exists()
    spinbot("generate", "--out", str(out), "--q3-range", "0.3,0.9", check=True)
    from spinbot import dataset

    q3 = dataset.read(out).q[:, 2]
    assert q3.min() >= 0.3 and q3.max() <= 0.9


def test_help_has_units():
    r = spinbot("generate", "--help", check=True)
    assert "[kg]" in r.stdout and "[Hz]" in r.stdout and "default" in r.stdout


def test_identify_plot_is_a_run_folder_recording_every_option(tmp_path, monkeypatch):
    import sys

    from robokit.config import cli_fields
    from spinbot.identify import IdentifyConfig

    out = tmp_path / "run"
    args = ["identify", "--course", "--model", "rotor", "--plot", str(out)]
    monkeypatch.setattr(sys, "argv", ["spinbot", *args])  # what run.json records
    spinbot(*args, check=True)
    record = json.loads((out / "run.json").read_text())
    fields = {f.name for f in cli_fields(IdentifyConfig)}
    assert set(record["configs"]["identify"]) == fields
    assert record["configs"]["identify"]["model"] == "rotor"
    assert record["configs"]["input"]["course"] is True
    assert record["command"][-4:] == ["--model", "rotor", "--plot", str(out)]
    assert record["versions"]["mujoco"]
    summary = json.loads((out / "summary.json").read_text())
    assert summary["figures"] == ["joint1.png", "joint2.png", "joint3.png"]
    assert sorted(p.name for p in out.iterdir()) == [
        "joint1.png", "joint2.png", "joint3.png", "run.json", "summary.json"]


def test_identify_iv_and_differentiation(tmp_path):
    data = tmp_path / "d.npz"
    spinbot("generate", "--out", str(data), "--samples", "2000", "--trajectories", "3",
            "--noise", "q=5e-4", "--differentiate", "savgol", check=True)
    ls = json.loads(spinbot("identify", str(data), "--json", check=True).stdout)
    assert any("use --method iv" in v for v in ls["verdicts"])
    iv = json.loads(spinbot("identify", str(data), "--method", "iv", "--json",
                            check=True).stdout)
    assert iv["method"] == "iv" and iv["info"]["converged"]
    assert abs(iv["m2"] - 1.5) < abs(ls["m2"] - 1.5)
    r = spinbot("identify", "--course", "--differentiate", "savgol", check=True)
    assert "derived by Savitzky-Golay" in r.stdout
    _bad(spinbot("identify", "--course", "--method", "iv"), "q_des")


def test_degenerate_data_strict_json(tmp_path):
    p = tmp_path / "zeros.txt"
    p.write_text("\n".join(["0 0 0 0 0"] * 12) + "\n")
    r = spinbot("identify", str(p), "--json", check=True)
    assert "NaN" not in r.stdout and "Infinity" not in r.stdout
    res = json.loads(r.stdout)
    assert res["g"] is None and res["undefined"]["g"]
    assert not any(v.startswith("plausible") for v in res["verdicts"])
    r = spinbot("identify", str(p), check=True)
    assert "g = undefined" in r.stdout and "plausible" not in r.stdout
    big = tmp_path / "big.txt"
    big.write_text("\n".join(["1e300 2e300 3e300 4e300 5e300"] * 12) + "\n")
    _bad(spinbot("identify", str(big)), "rescale")


def test_sharded_generate_and_identify_cli(tmp_path):
    out = tmp_path / "ds"
    r = spinbot("generate", "--out", str(out), "--samples", "200", "--trajectories",
                "4", "--shards", "2", "--seed", "1", check=True)
    assert "2 Parquet shards" in r.stdout
    res = json.loads(spinbot("identify", str(out), "--json", check=True).stdout)
    assert res["n_samples"] == 800 and abs(res["m2"] - 1.5) < 1e-6
    assert res["test"] == "held-out shards: shard-00001.parquet"
    _bad(spinbot("generate", "--out", str(out), "--samples", "200",
                 "--trajectories", "4", "--shards", "2", "--seed", "1"), "--resume")
    r = spinbot("generate", "--out", str(out), "--samples", "200", "--trajectories",
                "4", "--shards", "2", "--seed", "1", "--resume", check=True)
    assert "0 made now, 2 already there" in r.stdout


def test_view_without_display_says_render(monkeypatch):
    monkeypatch.delenv("DISPLAY", raising=False)
    monkeypatch.delenv("WAYLAND_DISPLAY", raising=False)
    r = spinbot("view", "--course")
    _bad(r, "spinbot render")
    assert len(r.stderr.strip().splitlines()) == 1


def test_bench_refuses_zero_repeats():
    _bad(spinbot("bench", "--repeats", "0"), "repeats")


def test_every_option_is_declared_once_on_a_config():
    from robokit.config import cli_fields
    from spinbot.cli import BenchConfig, build_parser
    from spinbot.generation import GenerateConfig
    from spinbot.identify import IdentifyConfig
    from spinbot.model import ModelOverrides
    from spinbot.shards import ShardConfig

    sub = next(a for a in build_parser()._actions if a.dest == "command").choices
    io = {"help", "out", "path", "course", "test", "plot", "json", "ray", "progress", "index",
          "loop", "width", "height", "stride", "no_text"}
    for cmd, configs in (("generate", (GenerateConfig, ModelOverrides, ShardConfig)),
                         ("identify", (IdentifyConfig,)), ("bench", (BenchConfig,))):
        dests = {a.dest for a in sub[cmd]._actions} - io
        fields = {f.name for c in configs for f in cli_fields(c)}
        assert dests == fields, cmd


def test_view_plays_the_chosen_trajectory_at_its_sample_rate():
    from spinbot.generation import GenerateConfig, generate_dataset
    from spinbot.model import build_model
    from spinbot.render import view_frames

    model = build_model()
    ds = generate_dataset(GenerateConfig(samples=50, trajectories=3, seed=2))
    qpos, dt = view_frames(model, ds, trajectory=1)
    assert qpos.shape == (50, model.nq)
    assert abs(dt - 0.002) < 1e-12
    np.testing.assert_array_equal(qpos[:, :3], ds.q[ds.traj == 1])
    import pytest

    from robokit.errors import InputError

    with pytest.raises(InputError, match="trajectory 7 is not in the dataset"):
        view_frames(model, ds, trajectory=7)
