"""The project's own corpus of bad inputs (issue: every failure is one clear line).

Table-driven: each row is a command line, the exit status it must end with, a phrase its one
line on stderr must contain, and the promise that it leaves nothing behind in the folder it ran
in (beyond the inputs the row set up). The commands run in-process through their ``main`` with
the file descriptors captured, so C-level output (MuJoCo) would be caught too. Faults that root
would not see through permissions (disk full, read-only file systems) are injected through the
code path.
"""

from __future__ import annotations

import errno
import importlib
import os

import numpy as np
import pytest

THETA0 = ",".join(["0"] * 10)


def _setup(tmp):
    """Inputs the rows refer to, made fresh for each row."""
    (tmp / "afile").write_text("not a folder\n")
    (tmp / "adir.npz").mkdir()
    (tmp / "adir.mp4").mkdir()
    (tmp / "garbage.txt").write_bytes(bytes(range(256)) * 8)
    (tmp / "garbage.json").write_bytes(b"\x00\xff{not json")
    np.savetxt(tmp / "zeros.txt", np.zeros((12, 100)))
    rng = np.random.default_rng(0)
    data = rng.normal(size=(12, 100))
    np.savetxt(tmp / "huge.txt", data * 1e300)
    (tmp / "short.txt").write_text("1 2 3\n4 5 6\n")
    (tmp / "map_bad.txt").write_text("###\n#?#\n###\n")


CASES = [
    # --- spinbot: file system
    ("spinbot generate --out afile/x.npz", 2, "not a folder"),
    ("spinbot generate --out adir.npz", 2, "is a folder"),
    ("spinbot generate --out x.unknown", 2, "format"),
    ("spinbot identify missing.txt", 2, "missing.txt"),
    ("spinbot identify adir.npz", 2, "adir.npz"),
    ("spinbot render --data missing.npz --out v.gif", 2, "missing.npz"),
    ("spinbot render --out adir.mp4", 2, "adir.mp4"),
    ("spinbot render --out v.avi", 2, ".mp4"),
    # --- spinbot: arguments
    ("spinbot generate --out x.npz --samples 1.5", 2, "--samples"),
    ("spinbot generate --out x.npz --samples 0", 2, "samples"),
    ("spinbot generate --out x.npz --seed -1", 2, "seed"),
    ("spinbot generate --out x.npz --threads -1", 2, "threads"),
    ("spinbot generate --out x.npz --trajectory zigzag", 2, "zigzag"),
    ("spinbot generate --out x.npz --noise q=-1", 2, "noise"),
    ("spinbot bench --repeats 0", 2, "repeats"),
    # --- spinbot: no garbage out
    ("spinbot generate --out x.npz --damping 1e12", 2, "damping"),
    ("spinbot generate --out x.npz --gravity 1e300", 2, "grav"),
    ("spinbot generate --out x.npz --m1 1e300", 2, "m1"),
    ("spinbot generate --out x.npz --q3-range 0.1,1e9", 2, "q3"),
    ("spinbot generate --out x.npz --fmax 1e6", 2, "fmax"),
    ("spinbot generate --out x.npz --samples 100000000000", 2, "GiB"),
    # --- spinbot: degenerate data
    ("spinbot identify garbage.txt", 2, "garbage.txt"),
    ("spinbot identify short.txt", 2, "short.txt"),
    ("spinbot identify huge.txt", 2, "rescale"),
    # --- gridworld
    ("gridworld solve --map missing.txt --horizon 3", 2, "missing.txt"),
    ("gridworld solve --map map_bad.txt --horizon 3", 2, "map_bad.txt"),
    ("gridworld solve --gamma 0.8 --tol=-1", 2, "tol"),
    ("gridworld solve --gamma 0.8 --method qlearning --sweeps=-5", 2, "sweeps"),
    ("gridworld solve --horizon 3 --tie-tol=-1", 2, "tie"),
    ("gridworld solve --horizon 3 --tie-tol nan", 2, "tie"),
    ("gridworld solve --horizon 3 --reward T=1e308", 2, "reward"),
    ("gridworld solve --gamma 0.8 --method qlearning --seed -1", 2, "seed"),
    ("gridworld solve --gamma 1.5", 2, "gamma"),
    ("gridworld horizon --max-horizon 100000000", 2, "GiB"),
    ("gridworld bench --size 1000000", 2, "memory"),
    ("gridworld bench --repeats 0", 2, "repeats"),
    ("gridworld plot --horizon 3 --out afile/x", 2, "not a folder"),
    # --- thrower
    ("thrower rollout --theta 1,2", 2, "10"),
    ("thrower rollout --theta nan,0,0,0,0,0,0,0,0,0", 2, "finite"),
    ("thrower rollout --from missing.json", 2, "missing.json"),
    ("thrower rollout --from garbage.json", 2, "garbage.json"),
    ("thrower rollout --substeps 0", 2, "substeps"),
    ("thrower train --out run --sigma-min 100 --sigma0 1", 2, "sigma"),
    ("thrower train --out run --alpha 1e300", 2, "alpha"),
    ("thrower train --out run --seed -1", 2, "seed"),
    ("thrower train --out run --method sgd", 2, "sgd"),
    ("thrower train --out run --threads -1", 2, "threads"),
    ("thrower train --out afile/run --iterations 2 --trials 1", 2, "not a folder"),
    ("thrower homework --out afile/run --iterations 2 --trials 1 --episodes 2", 2, "not a folder"),
    ("thrower bench --batch 0", 2, "batch"),
    ("thrower bench --repeats 0", 2, "repeats"),
    ("thrower render --out v.avi", 2, ".mp4"),
    # --- robolearn
    ("robolearn report missing_dir", 2, "missing_dir"),
]


def run_command(line: str, monkeypatch, capfd, tmp_path):
    prog, *argv = line.split()
    monkeypatch.chdir(tmp_path)
    main = importlib.import_module(f"{prog}.cli").main
    status = main(argv)
    out, err = capfd.readouterr()
    return status, out, err


@pytest.mark.parametrize("line, status, phrase", CASES, ids=[c[0] for c in CASES])
def test_bad_input_is_one_line_and_leaves_nothing(line, status, phrase, tmp_path, monkeypatch,
                                                  capfd):
    _setup(tmp_path)
    before = sorted(p.name for p in tmp_path.rglob("*"))
    try:
        got, out, err = run_command(line, monkeypatch, capfd, tmp_path)
    except SystemExit as exc:  # argparse ends with SystemExit in-process
        got = exc.code
        out, err = capfd.readouterr()
    lines = err.strip().splitlines()
    assert got == status, (got, out, err)
    assert len(lines) == 1, err
    assert phrase.lower() in lines[0].lower(), lines[0]
    assert "Traceback" not in err and "Warning" not in err
    assert lines[0].isprintable()
    after = sorted(p.name for p in tmp_path.rglob("*"))
    assert after == before, f"left behind: {sorted(set(after) - set(before))}"


def test_data_without_excitation_gets_a_verdict_not_numbers(monkeypatch, capfd, tmp_path):
    _setup(tmp_path)
    status, out, err = run_command("spinbot identify zeros.txt", monkeypatch, capfd, tmp_path)
    assert status == 0 and err == ""
    assert "not identifiable" in out and "plausible" not in out and "nan" not in out.lower()


def test_negative_dmp_weights_are_values(monkeypatch, capfd, tmp_path):
    status, out, err = run_command("thrower rollout --theta -1,0,0,0,0,0,0,0,0,0", monkeypatch,
                                   capfd, tmp_path)
    assert status == 0 and err == "" and "reward" in out


FAULTS = [
    ("spinbot generate --out x.npz", "x.npz"),
    ("spinbot generate --out x.txt", "x.txt"),
    ("spinbot generate --out d/ --shards 2 --trajectories 2", "d"),
    ("thrower train --out run --iterations 2 --trials 1 --episodes 4", "run"),
    ("gridworld plot --horizon 3 --out figs", "figs"),
]


@pytest.mark.parametrize("kind", [errno.ENOSPC, errno.EROFS])
@pytest.mark.parametrize("line, target", FAULTS, ids=[f[0] for f in FAULTS])
def test_disk_full_and_read_only_through_the_code_path(line, target, kind, tmp_path,
                                                       monkeypatch, capfd):
    """os.replace / os.rename (how every output lands) fail as on a full or read-only disk."""
    def fail(src, dst, *a, **k):
        raise OSError(kind, os.strerror(kind), str(dst))

    monkeypatch.setattr(os, "replace", fail)
    monkeypatch.setattr(os, "rename", fail)
    status, out, err = run_command(line, monkeypatch, capfd, tmp_path)
    lines = err.strip().splitlines()
    assert status == 2 and len(lines) == 1, err
    assert ("no space left" if kind == errno.ENOSPC else "read-only") in lines[0]
    assert sorted(p.name for p in tmp_path.iterdir()) == [], "something was left behind"
