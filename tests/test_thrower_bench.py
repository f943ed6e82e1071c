"""thrower.bench: the bench config, what it measures (no timing asserted), and the
convergence study against an independent integrator (RK4)."""

import numpy as np
import pytest

from robokit.errors import InputError
from thrower import ThrowTask, bench


@pytest.mark.parametrize("kw,words", [
    ({"batch": 0}, ["batch", "1..1000000"]),
    ({"batch": 2.5}, ["batch", "integer"]),
    ({"repeats": 0}, ["repeats", "1..1000"]),
    ({"repeats": True}, ["repeats"]),
    ({"seed": -1}, ["seed", ">= 0"]),
])
def test_bad_bench_config(kw, words):
    with pytest.raises(InputError) as exc:
        bench.BenchConfig(**kw)
    assert all(w in str(exc.value) for w in words), str(exc.value)
    with pytest.raises(InputError):
        bench.run(ThrowTask(physics="fast"), **kw)


def test_unknown_bench_setting():
    with pytest.raises(InputError, match="unknown bench setting 'batches'"):
        bench.run(ThrowTask(physics="fast"), batches=3)


@pytest.mark.parametrize("physics,substeps", [("fast", [3]), ("accurate", [4, 2])])
def test_bench_measures_the_same_physics(physics, substeps):
    r = bench.run(ThrowTask(physics=physics, threads=1), bench.BenchConfig(batch=4, repeats=1))
    assert r["physics"] == physics and r["substeps"] == substeps
    assert r["physics_steps"] == 99 * sum(substeps)
    for k in ("rewards_per_s", "bare_per_s", "loop_per_s", "ratio_bare", "ratio_loop"):
        assert np.isfinite(r[k]) and r[k] > 0, k


def test_convergence_study_against_rk4():
    groups = {"best": bench.issue9_throws()["best throw"],
              "random": np.random.default_rng(3).normal(0, 100, (2, 10))}
    ref = {"physics": "fast", "substeps": 16, "integrator": "mjINT_RK4"}
    rows = bench.convergence([{}, ref, {"physics": "fast"}], groups=groups, batch_for_cost=4,
                             repeats=1, threads=1)
    default, itself, fast = rows
    assert itself["best"]["position_mm"] == 0.0 and itself["random"]["reward"] == 0.0
    # the default (implicitfast, Richardson) agrees with an independent integrator (RK4)
    assert max(default[g]["position_mm"] for g in groups) < 5.0
    assert min(fast[g]["position_mm"] for g in groups) > 10.0
    assert default["cost"] == 1.0 and all(r["unstable"] == 0 for r in rows)
