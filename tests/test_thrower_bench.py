"""thrower.bench: the bench config, what it measures (no timing asserted), and the
convergence study against an independent integrator (RK4)."""

import numpy as np
import pytest

from robokit.errors import InputError
from thrower import ThrowTask, bench


@pytest.mark.parametrize("kw,words", [
    ({"batch": 0}, ["--batch", "integer in [1, 1e+06]"]),
    ({"batch": 2.5}, ["batch", "integer"]),
    ({"repeats": 0}, ["--repeats", "[1, 1000]"]),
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


@pytest.mark.parametrize("physics,substeps,steps", [("fast", [3], 99 * 3),
                                                    ("accurate", [4, 2, 5, 2, 1],
                                                     46 * 6 + 4 * 5 + 49 * 3)])
def test_bench_measures_the_same_physics(physics, substeps, steps):
    r = bench.run(ThrowTask(physics=physics, threads=1), bench.BenchConfig(batch=4, repeats=1))
    assert r["physics"] == physics and r["substeps"] == substeps
    assert r["physics_steps"] == steps
    for k in ("rewards_per_s", "bare_per_s", "loop_per_s", "ratio_bare", "ratio_loop"):
        assert np.isfinite(r[k]) and r[k] > 0, k
    lo, hi = r["ratio_bare_rounds"]
    assert 0 < lo <= hi


def test_the_bare_baseline_replays_the_runs_rewards_makes():
    """Its controls, initial states and steps are rewards()'s own: replayed, the last recorded
    states are the ones rewards() ends each run with."""
    task = ThrowTask(threads=1)
    th = np.random.default_rng(1).normal(0, 10, (3, task.n_weights))
    bares = bench._bare_runs(task, th)
    assert len(bares) == len(task.legs)
    steps = [(g.stop - g.start) * g.run.substeps for g in task.legs]
    assert [ctrl.shape[1] for _, ctrl, _, _, _ in bares] == steps
    import mujoco

    q_des, qd_des = task.dmp.rollout(th)
    b, ctrl, q0, v0, out = bares[0]
    b.reset(keyframe=task._key, stage=mujoco.mjtStage.mjSTAGE_NONE)
    b.qpos[:], b.qvel[:] = q0, v0
    b.rollout(ctrl.shape[1], control=ctrl, control_spec=int(task._spec),
              record=("qpos", "qvel"), out=out)
    leg0 = task.simulate(q_des, qd_des, leg=0)
    np.testing.assert_array_equal(out["qpos"][:, -1], leg0.qpos[:, -1])
    np.testing.assert_array_equal(out["qvel"][:, -1], leg0.qvel[:, -1])


def test_accuracy_throws_are_the_issue_groups():
    g = bench.accuracy_throws()
    n = len(bench.MEAN_POLICIES)
    assert [len(v) for v in g.values()] == [n, 20 * n, 100]
    np.testing.assert_array_equal(g["mean policies"][-1], bench.MEAN_POLICIES["cmaes best (issue 9)"])
    near = g["near them"].reshape(n, 20, 10) - g["mean policies"][:, None]
    assert 8 < near.std() < 12  # sigma = 10 around each mean policy


def test_convergence_study_against_the_reference():
    groups = {"best": np.array([bench.MEAN_POLICIES["cmaes"]]),
              "random": np.random.default_rng(3).normal(0, 100, (2, 10))}
    rows = bench.convergence([{}, {"physics": "reference"}, {"physics": "fast"},
                              {"physics": "fast", "substeps": 6, "integrator": "mjINT_RK4"}],
                             groups=groups, batch_for_cost=4, repeats=1, threads=1)
    default, itself, fast, rk4 = rows
    assert itself["best"]["position_mm"] == 0.0 and itself["random"]["reward_rel"] == 0.0
    assert max(default[g]["position_mm"] for g in groups) < 2.0
    assert max(default[g]["reward_rel"] for g in groups) < 1e-2
    assert min(fast[g]["position_mm"] for g in groups) > 10.0
    assert max(rk4[g]["position_mm"] for g in groups) < 0.1  # another RK4 run: close
    assert default["cost"] == 1.0 and all(r["unstable"] == 0 for r in rows)
