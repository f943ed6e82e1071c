"""The thrower command line: parse -> config -> library call -> run folder; errors in one line."""

import json

import pytest

from tests.conftest import run_cli


def test_cli_rollout_and_bad_input(tmp_path):
    r = run_cli("thrower", "rollout", "--json", check=True)
    out = json.loads(r.stdout)
    assert out["reward"] < 0 and len(out["ball_final"]) == 2
    for args, word in ((["rollout", "--theta", "1,2,3"], "10 values"),
                       (["rollout", "--theta", "1,2,3,4,5,6,7,8,9,nan"], "non-finite"),
                       (["train", "--out", str(tmp_path), "--method", "sgd"], "unknown method"),
                       (["train", "--out", str(tmp_path), "--alpha", "0"], "alpha"),
                       (["train", "--out", str(tmp_path), "--learn-sigma", "--sigma-min", "0"],
                        "sigma_min")):
        res = run_cli("thrower", *args)
        assert res.returncode == 2 and word in res.stderr and "Traceback" not in res.stderr


def test_cli_homework_small(tmp_path):
    out = tmp_path / "hw"
    run_cli("thrower", "homework", "--out", str(out), "--trials", "2", "--iterations", "3",
            "--episodes", "5", check=True)
    summary = json.loads((out / "summary.json").read_text())
    assert len(summary["configurations"]) >= 5
    for name in ("b_no_baseline.png", "c_baseline.png", "d_learning_rates.png",
                 "e_learned_sigma.png", "compare_methods.png", "curves.npz", "best_theta.json"):
        assert (out / name).stat().st_size > 0
    r = run_cli("thrower", "rollout", "--from", str(out), "--json", check=True)
    assert json.loads(r.stdout)["reward"] == pytest.approx(summary["best"]["return"], rel=1e-9)
