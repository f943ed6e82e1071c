"""spinbot.bench: the measurements run and refuse what cannot be measured (no timing asserted)."""

import pytest

from robokit.errors import InputError
from spinbot import bench


def test_bench_reports_every_rate():
    r = bench.run(samples=50, trajectories=3, threads=1, repeats=1, loop_samples=50)
    for key in ("generate_samples_per_s", "bare_steps_per_s", "python_loop_samples_per_s",
                "old_physics_rollout_samples_per_s"):
        assert r[key] > 0
    assert r["generate_over_bare"] == pytest.approx(
        r["generate_samples_per_s"] / r["bare_steps_per_s"])
    assert len(r["rounds"]) == 1 and len(r["load_average"]) == 3
    assert r["wall_ratio_range"][0] == pytest.approx(r["rounds"][0]["wall_ratio"])
    assert "warp" not in r  # the Warp backend only when asked for


@pytest.mark.parametrize("kw", [dict(repeats=0), dict(samples=0), dict(threads=-1),
                                dict(trajectories=1.5), dict(warp_trajectories=0)])
def test_bench_refuses_bad_sizes(kw):
    with pytest.raises(InputError):
        bench.run(**kw)


def test_convergence_study_rows():
    rows = bench.convergence(samples=300, trajectories=1, substeps=(1,), finer=3)
    assert rows[0]["reference_substeps"] == 3
    assert max(rows[0]["max_abs_dq"]) < 1e-5
    assert all(v < 2e-2 for v in rows[0]["central_difference_rms"])
