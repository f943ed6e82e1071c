"""`spinbot identify`'s statistics options, its not-converged status and the library's
boundary checks (in process)."""

import json

import pytest

from robokit.errors import InputError
from spinbot import identify


def test_course_prints_per_joint_standard_errors(in_process):
    rc, out, err = in_process("spinbot", "identify", "--course")
    assert rc == 0, err
    assert "residual std per joint [N, N m, N]: 0.2304, 12.38, 5.902 (weights ols" in out
    assert "g = 9.57396 +- 0.1 m/s^2" in out
    assert "2.3 standard errors below 9.81: inconsistent with it at the 95 % level" in out
    assert "term rotor" in out and "-> supported" in out.split("term rotor")[1].splitlines()[0]
    for term in ("viscous", "coulomb", "offset"):
        assert "-> not supported" in out.split(f"term {term}")[1].splitlines()[0], term


@pytest.mark.parametrize("args,key,value", [
    (("--weights", "joint"), "weights", "joint"),
    (("--se", "hac"), "se", "hac"),
    (("--se", "hac", "--hac-lags", "10"), "hac_lags", 10),
])
def test_statistics_options_reach_the_record(in_process, args, key, value):
    rc, out, err = in_process("spinbot", "identify", "--course", "--json", *args)
    assert rc == 0, err
    r = json.loads(out)
    assert r[key] == value
    assert r["g_stderr"] > 0.09


def test_bad_statistics_options_are_one_line(in_process):
    for args in (("--weights", "none"), ("--se", "bootstrap"), ("--hac-lags", "-1")):
        rc, out, err = in_process("spinbot", "identify", "--course", *args)
        assert rc == 2 and len(err.strip().splitlines()) == 1, (args, err)


def test_iv_not_converged_is_status_3(in_process, tmp_path):
    path = tmp_path / "d.npz"
    rc, _, err = in_process("spinbot", "generate", "--out", path, "--samples", "2000",
                            "--trajectories", "2", "--noise", "q=5e-4",
                            "--differentiate", "savgol")
    assert rc == 0, err
    rc, out, err = in_process("spinbot", "identify", path, "--method", "iv",
                              "--iv-iterations", "1")
    assert rc == 3
    assert "not converged" in out
    assert err.strip().splitlines() == [
        "spinbot: warning: IV did not converge in 1 iterations (status 3)"]
    rc, out, err = in_process("spinbot", "identify", path, "--method", "iv")
    assert rc == 0 and "converged" in out, err


@pytest.mark.parametrize("bad", ["abc", None, 3, {"q": 1}])
def test_library_entry_points_refuse_wrong_types(bad):
    with pytest.raises(InputError, match="Dataset"):
        identify.fit(bad)
    with pytest.raises(InputError, match="Dataset"):
        identify.fit_iv(bad)
    with pytest.raises(InputError, match="Dataset"):
        identify.identify(bad, identify.IdentifyConfig())
    with pytest.raises(InputError, match="Dataset"):
        identify.fit([bad])
