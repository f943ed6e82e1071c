"""gridworld.cli: the commands end to end, and the corpus of bad inputs (one line, status 2)."""

import json
import subprocess
import sys

import numpy as np
import pytest

from gridworld import cli
from robokit import memory


@pytest.fixture
def gridworld(in_process):
    """Run ``gridworld ARGS`` in this process; returns (status, stdout, stderr)."""
    return lambda *args: in_process("gridworld", *args)


@pytest.fixture
def small_map(tmp_path):
    p = tmp_path / "m.txt"
    p.write_text("# a small flat\n. . T\nO . D\n")
    return p


def test_solve_json(gridworld):
    rc, out, _ = gridworld("solve", "--horizon", "15", "--json")
    assert rc == 0
    out = json.loads(out)
    assert np.array(out["values"]).shape == (9, 10) and np.array(out["policy"]).shape == (9, 10)
    assert out["actions"] == ["down", "right", "up", "left", "stay"]
    assert out["settings"]["horizon"] == 15
    assert out["settings"]["config"]["solve"]["tie_tol"] == 1e-9  # every config field
    rc, out, _ = gridworld("solve", "--gamma", "0.8", "--stochastic", "--method", "policy",
                           "--json")
    out = json.loads(out)
    assert out["settings"]["gamma"] == 0.8 and out["settings"]["stochastic"]
    assert out["settings"]["converged"] is True


def test_solve_text_and_the_docs_answer(gridworld):
    rc, out, _ = gridworld("solve", "--horizon", "15", "--stochastic")
    assert rc == 0 and "policy (v down" in out and "values:" in out
    assert "action counts: down 20, right 17, up 11, left 19, stay 23" in out


def test_big_maps_are_summarized_and_written(gridworld, tmp_path):
    grid = np.full((70, 80), ".")
    grid[5, 7] = "T"
    p = tmp_path / "big.txt"
    p.write_text("\n".join("".join(r) for r in grid))
    rc, out, _ = gridworld("solve", "--map", p, "--horizon", "5", "--out", tmp_path / "s.npz")
    assert rc == 0 and len(out.splitlines()) < 10
    assert "max 5000 at (6,8)" in out and "summarized" in out
    with np.load(tmp_path / "s.npz") as z:
        assert z["values"].shape == (70, 80) and z["policy"].dtype == np.int8
        assert z["values"][5, 7] == 5000
        meta = json.loads(str(z["settings"]))
        assert meta["settings"]["horizon"] == 5 and meta["provenance"]["command"][1] == "solve"
        assert meta["provenance"]["versions"]["numpy"] == np.__version__
    rc, out, _ = gridworld("solve", "--map", p, "--horizon", "5", "--out", tmp_path / "s.json")
    obj = json.loads((tmp_path / "s.json").read_text())
    assert np.array(obj["values"]).shape == (70, 80)


def test_user_map_and_run_folders(gridworld, small_map, tmp_path):
    rc, out, _ = gridworld("solve", "--map", small_map, "--gamma", "0.9", "--plot",
                           tmp_path / "fig")
    assert rc == 0 and "policy" in out
    for name in ("map.png", "policy.png", "values.png", "values_mesh.png", "summary.json"):
        assert (tmp_path / "fig" / name).stat().st_size > 1000
    run = json.loads((tmp_path / "fig" / "run.json").read_text())
    assert run["configs"]["model"]["map"] == str(small_map)
    assert run["configs"]["solve"]["gamma"] == 0.9 and "versions" in run
    assert run["command"][:2] == ["gridworld", "solve"]
    rc, out, _ = gridworld("plot", "--horizon", "6", "--out", tmp_path / "fin")
    assert rc == 0 and (tmp_path / "fin" / "policy_steps.png").is_file()
    # a re-run into the same folder replaces it whole: no stale policy_steps.png
    rc, out, _ = gridworld("plot", "--gamma", "0.8", "--out", tmp_path / "fin")
    assert rc == 0 and not (tmp_path / "fin" / "policy_steps.png").exists()
    assert json.loads((tmp_path / "fin" / "summary.json").read_text())["settings"]["gamma"] == 0.8


def test_horizon(gridworld):
    rc, out, _ = gridworld("horizon", "--state", "9,4", "--json")
    out = json.loads(out)
    assert out["state_1based"] == [9, 4] and out["changes_at"] == [11]
    rc, out, _ = gridworld("horizon", "--state", "9,4")
    assert "changes at T = 11" in out


def test_bench_json(gridworld):
    rc, out, _ = gridworld("bench", "--size", "60", "--horizon", "4", "--repeats", "1", "--json")
    r = json.loads(out)
    assert rc == 0 and r["states"] == 3600 and r["solve_s"] > 0 and r["solve_peak_bytes"] > 0


def test_not_converged_is_reported(gridworld):
    rc, out, err = gridworld("solve", "--gamma", "0.9999999999", "--max-iter", "300", "--json")
    assert rc == cli.NOT_CONVERGED
    assert "warning: not converged" in err and "iteration cap (300)" in err
    s = json.loads(out)["settings"]
    assert s["converged"] is False and "iteration cap" in s["not_converged_reason"]


@pytest.mark.parametrize("args,word", [
    (["solve"], "exactly one"),
    (["solve", "--horizon", "3", "--gamma", "0.5"], "exactly one"),
    (["solve", "--gamma", "1.0"], "[0, 1)"),
    (["solve", "--gamma", "-0.1"], "[0, 1)"),
    (["solve", "--gamma", "nan"], "[0, 1)"),
    (["solve", "--horizon", "0"], ">= 1"),
    (["solve", "--horizon", "2.5"], "expected an integer"),
    (["solve", "--horizon", "5", "--method", "policy"], "for discounted problems"),
    (["solve", "--horizon", "5", "--steps-left", "6"], "1..5"),
    (["solve", "--horizon", "5", "--stochastic", "--p-stay", "0.3"], "sum to 1"),
    (["solve", "--horizon", "5", "--p-intended", "-0.5", "--p-stay", "1.3"],
     "--p-intended must be a finite number in [0, 1]"),
    (["solve", "--gamma", "0.5", "--tol=-1"], "--tol must be a finite number > 0"),
    (["solve", "--gamma", "0.5", "--tol", "nan"], "--tol"),
    (["solve", "--gamma", "0.5", "--method", "qlearning", "--sweeps=-5"], "--sweeps must be"),
    (["solve", "--gamma", "0.5", "--max-iter", "0"], "--max-iter must be"),
    (["solve", "--gamma", "0.5", "--tie-tol=-1e-9"], "--tie-tol must be"),
    (["solve", "--gamma", "0.5", "--tie-tol", "nan"], "--tie-tol must be"),
    (["solve", "--gamma", "0.5", "--seed=-1"], "--seed must be an integer >= 0"),
    (["solve", "--horizon", "15", "--reward", "T=1e308"], "largest reward magnitude"),
    (["solve", "--gamma", "0.99", "--reward", "O=-1e299"], "largest reward magnitude"),
    (["solve", "--horizon", "15", "--reward", "T=inf"], "finite number"),
    (["solve", "--horizon", "15", "--reward", "X=1"], "unknown symbol 'X'"),
    (["solve", "--horizon", "15", "--reward", "T"], "SYMBOL=VALUE"),
    (["solve", "--horizon", "15", "--method", "magic"], "invalid choice"),
    (["solve", "--horizon", "3", "--out", "x.txt"], ".npz or .json"),
    (["solve", "--gamma", "0.5", "--map", "/nonexistent/map.txt"], "no such map"),
    (["horizon", "--state", "10,1"], "outside"),
    (["horizon", "--state", "0,3"], "outside"),
    (["horizon", "--state", "9"], "ROW,COL"),
    (["horizon", "--max-horizon", "0"], "--max-horizon must be"),
    (["horizon", "--max-horizon", "100000000"], "needs about"),
    (["bench", "--repeats", "0"], "--repeats must be an integer >= 1"),
    (["bench", "--size", "0"], "--size must be"),
    (["bench", "--seed=-3"], "--seed must be"),
    (["bench", "--size", "1000000"], "needs about"),
    (["plot", "--horizon", "3"], "needs --out DIR"),
    (["random-map", "--rows", "0", "--out", "m.txt"], "--rows must be"),
    (["random-map"], "needs --out FILE"),
])
def test_bad_arguments(gridworld, args, word, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    rc, out, err = gridworld(*args)
    assert rc == 2, (out, err)
    assert len(err.strip().splitlines()) == 1 and "Traceback" not in err
    assert word in err
    assert not list(tmp_path.iterdir())  # nothing written


def test_bad_outputs_are_refused_before_the_work(gridworld, tmp_path, monkeypatch):
    (tmp_path / "afile").write_text("x")
    (tmp_path / "adir.npz").mkdir()
    grid = "\n".join(["." * 400] * 300)
    (tmp_path / "big.txt").write_text(grid)
    calls = []
    from gridworld import problem

    monkeypatch.setattr(problem, "check_values_fit", lambda *a: calls.append(a))
    for args, word in [
        (["--out", tmp_path / "afile" / "x.npz"], "not a folder"),
        (["--out", tmp_path / "adir.npz"], "is a folder"),
        (["--plot", tmp_path / "afile"], "is a file"),
        (["--map", tmp_path / "big.txt", "--out", tmp_path / "x.json"], "use --out FILE.npz"),
        (["--map", tmp_path / "big.txt", "--json"], "use --out FILE.npz"),
    ]:
        rc, out, err = gridworld("solve", "--horizon", "3", *args)
        assert rc == 2 and word in err and len(err.strip().splitlines()) == 1, err
    assert not calls  # refused before solving


def test_a_full_disk_is_one_line_and_leaves_nothing(gridworld, tmp_path, monkeypatch):
    import errno

    def full(*args, **kwargs):
        raise OSError(errno.ENOSPC, "No space left on device")

    monkeypatch.setattr(np, "savez", full)
    rc, out, err = gridworld("solve", "--horizon", "3", "--out", tmp_path / "s.npz")
    assert rc == 2 and "no space left on device" in err and len(err.strip().splitlines()) == 1
    assert not list(tmp_path.iterdir())


def test_work_that_cannot_fit_is_refused(gridworld, monkeypatch):
    monkeypatch.setattr(memory, "available_bytes", lambda: 5_000)
    rc, out, err = gridworld("solve", "--gamma", "0.8", "--method", "qlearning")
    assert rc == 2 and "Q-learning on 9 x 10 cells needs about" in err


def test_random_map_round_trip(gridworld, tmp_path):
    rc, out, _ = gridworld("random-map", "--rows", "7", "--cols", "11", "--seed", "5", "--out",
                           tmp_path / "r.txt")
    assert rc == 0 and out.strip() == str(tmp_path / "r.txt")
    from gridworld import maps

    np.testing.assert_array_equal(maps.load_map(tmp_path / "r.txt"),
                                  maps.random_map(7, 11, np.random.default_rng(5)))
    rc, out, _ = gridworld("solve", "--map", tmp_path / "r.txt", "--horizon", "3")
    assert rc == 0 and "(7 x 11, deterministic)" in out


def test_module_entry_point():
    r = subprocess.run([sys.executable, "-m", "gridworld", "solve", "--horizon", "2", "--json"],
                       capture_output=True, text=True, timeout=120)
    assert r.returncode == 0 and json.loads(r.stdout)["settings"]["horizon"] == 2
