import json

import numpy as np

from tests.conftest import run_cli


def test_generate_identify_roundtrip(tmp_path):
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
    r = run_cli("spinbot", "identify", str(course_data), check=True)
    assert "-0.0729739" in r.stdout and "1.64966" in r.stdout
    assert "negative" in r.stdout


def test_identify_with_test_file(tmp_path):
    a, b = tmp_path / "a.csv", tmp_path / "b.txt"
    run_cli("spinbot", "generate", "--out", str(a), "--samples", "200", check=True)
    run_cli("spinbot", "generate", "--out", str(b), "--samples", "200", "--seed", "1",
            "--trajectory", "chirp", check=True)
    r = run_cli("spinbot", "identify", str(a), "--test", str(b), "--model", "full", "--json",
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
    _bad(run_cli("spinbot", "identify", str(tmp_path / "missing.txt")), "missing.txt", "no such file")
    p = tmp_path / "rows.txt"
    p.write_text("1 2 3\n4 5 6\n")
    _bad(run_cli("spinbot", "identify", str(p)), "rows.txt", "expected 12")
    p = tmp_path / "nan.txt"
    p.write_text("\n".join(["1 2 3 4"] * 11 + ["1 inf 3 4"]) + "\n")
    _bad(run_cli("spinbot", "identify", str(p)), "nan.txt", "non-finite")
    p = tmp_path / "word.txt"
    p.write_text("\n".join(["1 2 3 4"] * 11 + ["1 two 3 4"]) + "\n")
    _bad(run_cli("spinbot", "identify", str(p)), "word.txt", "non-numeric")
    p = tmp_path / "few.txt"
    p.write_text("\n".join(["1 2"] * 12) + "\n")
    _bad(run_cli("spinbot", "identify", str(p)), "few.txt", "at least")


def test_generate_bad_inputs_leave_no_file(tmp_path):
    for args, word in ((["--m1", "0"], "m1"), (["--m2", "-2"], "m2"), (["--rate", "0"], "rate"),
                       (["--rate", "-5"], "rate"), (["--samples", "0"], "samples"),
                       (["--trajectory", "zigzag"], "zigzag")):
        out = tmp_path / "d.npz"
        _bad(run_cli("spinbot", "generate", "--out", str(out), *args), word)
        assert not out.exists()
    assert list(tmp_path.iterdir()) == []


def test_q3_range_reaching_zero_cli(tmp_path):
    out = tmp_path / "d.npz"
    _bad(run_cli("spinbot", "generate", "--out", str(out), "--q3-range=-0.1,0.8"), "reaches 0")
    assert not out.exists()
    run_cli("spinbot", "generate", "--out", str(out), "--q3-range", "0.3,0.9", check=True)
    from spinbot import dataset

    q3 = dataset.read(out).q[:, 2]
    assert q3.min() >= 0.3 and q3.max() <= 0.9


def test_help_has_units():
    r = run_cli("spinbot", "generate", "--help", check=True)
    assert "[kg]" in r.stdout and "[Hz]" in r.stdout and "default" in r.stdout
