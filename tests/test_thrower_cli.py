"""thrower.cli: the commands end to end, options declared once, the corpus of bad inputs."""

import dataclasses
import json
import subprocess
import sys

import numpy as np
import pytest

from thrower import cli, experiments
from thrower.exploration import ExploreConfig
from thrower.search import SearchConfig
from thrower.task import ThrowConfig
from thrower.tune import TuneConfig

SMALL = ["--trials", "2", "--iterations", "3", "--episodes", "5"]


@pytest.fixture
def thrower(in_process):
    """Run ``thrower ARGS`` in this process; returns (status, stdout, stderr)."""
    return lambda *args: in_process("thrower", *args)


def defaults(command: str) -> dict:
    parser = cli.build_parser()
    extra = ["--out", "x"] if command not in ("rollout", "render", "view", "bench") else []
    if command == "render":
        extra = ["--out", "x.mp4"]
    return vars(parser.parse_args([command, *extra]))


@pytest.mark.parametrize("command,classes", [
    ("train", (SearchConfig, ThrowConfig)), ("homework", (experiments.SweepConfig, ThrowConfig)),
    ("compare", (experiments.SweepConfig, ThrowConfig)), ("explore", (ExploreConfig, ThrowConfig)),
    ("tune", (TuneConfig, ThrowConfig)), ("rollout", (ThrowConfig,)),
])
def test_options_are_the_config_fields_with_their_defaults(command, classes):
    ns = defaults(command)
    for cls in classes:
        for f in dataclasses.fields(cls):
            if f.metadata.get("cli"):
                default = f.default if f.default is not dataclasses.MISSING else f.default_factory()
                assert ns[f.name] == default, (command, f.name)  # e.g. --sigma-min is 0.1
    assert defaults("train")["sigma_min"] == SearchConfig().sigma_min == 0.1


def test_help_has_units_and_choices(thrower):
    rc, out, _ = thrower("train", "--help")
    assert rc == 0
    for text in ("{pg,natural,reps,cmaes,power,pibb,cem,snes,pgpe}", "{none,mean,optimal}",
                 "[N m/rad]", "--ray [ADDRESS]",
                 "(default: 0.1)", "[nats]", "--no-learn-sigma"):
        assert text in out, text


def test_rollout_text_json_and_negative_weights(thrower):
    rc, out, _ = thrower("rollout", "--json")
    res = json.loads(out)
    assert rc == 0 and res["reward"] < 0 and len(res["ball_final"]) == 2
    rc, out, err = thrower("rollout", "--theta", "-1,0,0,0,0,0,0,0,0,0")
    assert rc == 0 and out.startswith("reward") and "from the target (2, 1)" in out, err


def test_train_writes_a_complete_run_folder(thrower, tmp_path):
    out = tmp_path / "run"
    rc, text, err = thrower("train", "--out", out, "--method", "reps", *SMALL, "--seed", "3")
    assert rc == 0, err
    assert sorted(p.name for p in out.iterdir()) == ["best_theta.json", "curve.png", "curves.npz",
                                                     "run.json", "summary.json"]
    run = json.loads((out / "run.json").read_text())
    assert run["command"][:2] == ["thrower", "train"]
    assert set(run["configs"]["search"]) == {f.name for f in dataclasses.fields(SearchConfig)}
    assert set(run["configs"]["task"]) == {f.name for f in dataclasses.fields(ThrowConfig)}
    assert run["configs"]["search"]["method"] == "reps" and run["configs"]["search"]["seed"] == 3
    assert run["versions"]["mujoco"] and "ray" in run["versions"]
    summary = json.loads((out / "summary.json").read_text())
    (res,) = experiments.run_configs({"r": SearchConfig(method="reps", trials=2, iterations=3,
                                                        episodes=5, seed=3)}, None).values()
    assert summary["best_return"] == res.best_return  # the CLI is the library call


def test_homework_small_and_the_best_throw(thrower, tmp_path):
    out = tmp_path / "hw"
    rc, text, err = thrower("homework", "--out", out, *SMALL)
    assert rc == 0, err
    summary = json.loads((out / "summary.json").read_text())
    assert len(summary["configurations"]) == 14 and "homework sweep: 150 rollouts" in text
    for name in ("b_no_baseline.png", "c_baseline.png", "d_learning_rates.png",
                 "e_learned_sigma.png", "compare_methods.png", "curves.npz", "best_theta.json"):
        assert (out / name).stat().st_size > 0
    rc, text, _ = thrower("rollout", "--from", out, "--json")
    assert json.loads(text)["reward"] == pytest.approx(summary["best"]["return"], rel=1e-9)
    rc, text, err = thrower("homework", "--out", out, *SMALL, "--no-compare")  # replaced whole
    assert rc == 0 and not (out / "compare_methods.png").exists()
    assert len(json.loads((out / "summary.json").read_text())["configurations"]) == 5


def test_compare_is_the_comparison_of_homework(thrower, tmp_path):
    rc, _, err = thrower("compare", "--out", tmp_path / "c", *SMALL)
    assert rc == 0, err
    c = json.loads((tmp_path / "c" / "summary.json").read_text())["configurations"]
    assert list(c) == list(experiments.compare_configs())
    with np.load(tmp_path / "c" / "curves.npz") as z:
        assert z["cmaes__mean_return"].shape == (2, 3)


def test_explore_small(thrower, tmp_path):
    rc, text, err = thrower("explore", "--out", tmp_path / "x", "--trials", "1",
                            "--iterations", "2", "--episodes", "6")
    assert rc == 0 and "parameter space" in text, err
    s = json.loads((tmp_path / "x" / "exploration.json").read_text())
    assert s["figure"] == "exploration.png" and s["trials"] == 1


@pytest.mark.parametrize("args,word", [
    (["rollout", "--theta", "1,2,3"], "expected 10 values, got 3"),
    (["rollout", "--theta", "1,2,3,4,5,6,7,8,9,nan"], "non-finite"),
    (["rollout", "--theta", "a,b"], "expected comma-separated numbers"),
    (["rollout", "--from", "nowhere.json"], "no such file"),
    (["rollout", "--threads", "-1"], "threads must be an integer >= 0"),
    (["rollout", "--substeps", "0"], "substeps"),
    (["rollout", "--measure", "best"], "invalid choice"),
    (["train", "--out", "o", "--method", "sgd"], "invalid choice: 'sgd'"),
    (["train", "--out", "o", "--baseline", "median"], "invalid choice: 'median'"),
    (["train", "--out", "o", "--alpha", "0"], "--alpha must be a finite number in (0, 1e+06], got 0"),
    (["train", "--out", "o", "--alpha", "1e300"], "got 1e+300"),
    (["train", "--out", "o", "--sigma-min", "100", "--sigma0", "1"],
     "sigma_min (100) must be <= sigma0 (1)"),
    (["train", "--out", "o", "--learn-sigma", "--sigma-min", "0"], "--sigma-min must be a finite number > 0"),
    (["train", "--out", "o", "--seed", "-1"], "seed must be an integer >= 0"),
    (["train", "--out", "o", "--episodes", "1.5"], "expected an integer"),
    (["train", "--out", "o", "--method", "cmaes", "--episodes", "1"], "at least 2 episodes"),
    (["homework", "--out", "o", "--trials", "0"], "trials must be an integer >= 1"),
    (["homework", "--out", "o", "--seed=-5"], "seed must be"),
    (["explore", "--out", "o", "--sigma", "1e9"], "--sigma must be a finite number in (0, 10000]"),
    (["tune", "--out", "o", "--methods", "pg,sgd"], "--methods must be some of pg, natural, reps, cmaes"),
    (["tune", "--out", "o", "--budget", "10"], "--budget must be an integer in [100, 1e+07]"),
    (["bench", "--repeats", "0"], "--repeats: must be an integer >= 1, got 0"),
    (["bench", "--batch", "0"], "--batch: must be an integer >= 1, got 0"),
    (["render", "--out", "v.gif", "--stride", "0"], "--stride: must be an integer >= 1"),
    (["render", "--out", "v.gif", "--width", "8"], "--width: must be an integer in [16, 16384]"),
    (["render", "--out", "v.mp4", "--grid"], "--grid needs --iterations"),
    (["render", "--out", "v.mp4", "--iterations", "1,x"], "comma-separated integers"),
])
def test_bad_input_is_one_line_and_leaves_nothing(thrower, args, word, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    rc, out, err = thrower(*args)
    assert rc == 2, (out, err)
    assert len(err.strip().splitlines()) == 1 and "Traceback" not in err
    assert word in err
    assert not list(tmp_path.iterdir())  # nothing written


def test_output_locations_are_checked_before_the_sweep(thrower, tmp_path, monkeypatch):
    calls = []
    monkeypatch.setattr(experiments, "run_configs", lambda *a, **k: calls.append(a))
    (tmp_path / "afile").write_text("x")
    (tmp_path / "full").mkdir()
    (tmp_path / "full" / "keep.txt").write_text("mine")
    for out, word in ((tmp_path / "afile" / "run", "a part of the path is a file"),
                      (tmp_path / "afile", "exists and is a file"),
                      (tmp_path / "full", "not empty and holds no run.json")):
        rc, _, err = thrower("homework", "--out", out, *SMALL)
        assert rc == 2 and word in err and len(err.strip().splitlines()) == 1, err
    assert not calls and (tmp_path / "full" / "keep.txt").read_text() == "mine"


def test_view_without_a_display_says_to_render(thrower, monkeypatch):
    monkeypatch.delenv("DISPLAY", raising=False)
    monkeypatch.delenv("WAYLAND_DISPLAY", raising=False)
    rc, out, err = thrower("view")
    assert rc == 2 and "no display" in err and "`thrower render`" in err
    assert len(err.strip().splitlines()) == 1


def test_a_bad_ray_address_is_one_line(thrower, tmp_path):
    # refused as the arguments are parsed, before any Ray (this process's included) is used
    rc, _, err = thrower("train", "--out", tmp_path / "o", "--ray", "nohost")
    assert rc == 2 and "expected 'auto', HOST:PORT" in err
    assert len(err.strip().splitlines()) == 1 and not list(tmp_path.iterdir())


def test_module_entry_point(tmp_path):
    r = subprocess.run([sys.executable, "-m", "thrower", "rollout", "--json"],
                       capture_output=True, text=True, timeout=120)
    assert r.returncode == 0 and json.loads(r.stdout)["measure"] == "final"
    assert r.stderr == ""


def test_bench_convergence_prints_the_readme_table(thrower, monkeypatch):
    """``thrower bench --convergence``: the table of models/thrower/README.md (here on two
    settings and three throws), or its rows as JSON."""
    from thrower import bench

    monkeypatch.setattr(bench, "CONVERGENCE_SETTINGS", [{"physics": "fast"}, {"physics": "accurate"}])
    small = {"mean policies": np.array([bench.MEAN_POLICIES["cmaes"]]),
             "sigma=100": np.random.default_rng(0).normal(0, 100, (2, 10))}
    monkeypatch.setattr(bench, "accuracy_throws", lambda: small)
    rc, out, err = thrower("bench", "--convergence", "--batch", "4", "--repeats", "1")
    assert rc == 0 and err == "", err
    lines = out.strip().splitlines()
    assert lines[0] == "| physics (substeps) | mean policies | sigma=100 | cost |"
    assert lines[2].startswith("| fast (3) |") and lines[2].endswith("| 1.00x |")
    assert lines[3].startswith("| accurate (4) |")
    rc, out, _ = thrower("bench", "--convergence", "--batch", "4", "--repeats", "1", "--json")
    rows = json.loads(out)
    assert rc == 0 and [r["setting"] for r in rows] == bench.CONVERGENCE_SETTINGS
    assert rows[1]["mean policies"]["position_mm"] < 2 < rows[0]["mean policies"]["position_mm"]
