"""thrower.experiments and thrower.exploration: sweeps here and on Ray, summaries, run files."""

import json

import numpy as np
import pytest

from robokit.atomic import dumps
from robokit.errors import InputError
from thrower import experiments, exploration, summary
from thrower.search import METHODS, SearchConfig, run_many
from thrower.task import ThrowConfig, ThrowTask

SMALL = experiments.SweepConfig(trials=2, iterations=3, episodes=5)
KEYS = ("returns", "mean_return", "mu", "sigma", "diverged_at", "best_return", "best_theta")


@pytest.fixture(scope="module")
def task():
    return ThrowTask()


def same(a, b) -> bool:
    return all(np.array_equal(np.asarray(getattr(a, k)), np.asarray(getattr(b, k)), equal_nan=True)
               for k in KEYS)


@pytest.mark.ray
def test_the_homework_sweep_on_ray_equals_the_local_one_bit_for_bit(task, ray_session):
    configs = {**experiments.homework_configs(SMALL), **experiments.compare_configs(SMALL)}
    local = experiments.run_configs(configs, task)
    on_ray = experiments.run_configs(configs, task, ray=None)
    assert list(on_ray) == list(configs)
    for key in configs:
        assert same(local[key], on_ray[key]), key
    # and each equals its configuration run alone here (side by side changes nothing)
    (alone,) = run_many([configs["cmaes"]], task.rewards, task.n_weights)
    assert same(alone, local["cmaes"])
    assert {c.method for c in configs.values()} == set(METHODS)  # the whole family


def test_the_family_is_the_same_for_any_thread_count():
    configs = experiments.compare_configs(experiments.SweepConfig(trials=2, iterations=2,
                                                                  episodes=4))
    one = experiments.run_configs(configs, ThrowConfig(physics="fast", threads=1))
    two = experiments.run_configs(configs, ThrowConfig(physics="fast", threads=2))
    for key in configs:
        assert same(one[key], two[key]), key


@pytest.mark.ray
def test_exploration_on_ray_equals_the_local_one(task, ray_session):
    cfg = exploration.ExploreConfig(trials=2, iterations=3, episodes=8)
    a = exploration.compare(task, cfg)
    b = exploration.compare(task, cfg, ray=None)
    for k in ("parameter", "action"):
        assert a["curves"][k].shape == (2, 3) and np.all(np.isfinite(a["curves"][k]))
        assert np.array_equal(a["curves"][k], b["curves"][k])
    assert a["spread_at_start"] == b["spread_at_start"]
    # a trial does not depend on how many run: trial 0 of 2 is trial 0 of 1
    one = exploration.compare(task, exploration.ExploreConfig(trials=1, iterations=3, episodes=8))
    assert np.array_equal(one["curves"]["action"][0], a["curves"]["action"][0])


def test_matched_noise_is_small_and_positive(task):
    s = exploration.matched_noise(task, 10.0, np.random.default_rng(0))
    assert 0 < s < 1


def test_summaries_are_strict_json_and_say_why_a_value_is_missing():
    cfg = SearchConfig(trials=2, iterations=3, episodes=4)
    (r,) = run_many([cfg], lambda th: np.full(len(th), -np.inf), 10)  # every trial diverges
    s = experiments.summarize({"x": r})["x"]
    assert s["final_mean_return"] is None and s["best_return"] is None and s["best_theta"] is None
    assert "every trial diverged" in s["why"] and "no episode had a finite return" in s["why"]
    json.loads(dumps(s))  # strict: no NaN or Infinity
    best = experiments.best_of({"x": s})
    assert best["theta"] is None and "no configuration" in best["why"]


def test_t_interval_is_the_student_t_formula():
    x = np.array([-3.0, -1.0, -2.5, -0.5, np.nan])
    mean, ci, n = summary.t_interval(x)
    v = x[:4]
    half = 3.182446305284263 * np.std(v, ddof=1) / 2  # t(0.975, 3) s / sqrt(4)
    assert n == 4 and mean == pytest.approx(-1.75) and ci == pytest.approx([-1.75 - half, -1.75 + half])
    assert summary.t_interval(np.array([1.0])) == (1.0, None, 1)


def test_the_headline_is_the_final_mean_policy_at_the_reference_physics(task):
    cfg = SMALL.search(method="cmaes")
    res = experiments.run_configs({"c": cfg}, task)
    mp = experiments.mean_policy_returns(res)["c"]
    ref = experiments.reference_task()
    assert ref.config.physics == "reference" and ref.model.opt.integrator == 1  # RK4
    assert np.array_equal(mp, ref.rewards(res["c"].mu[:, -1]))
    s = experiments.summarize(res, {"c": mp})["c"]
    assert s["mean_policy"]["return"] == pytest.approx(float(np.mean(mp)))
    assert s["mean_policy"]["per_trial"] == mp.tolist()
    # the reference is converged: RK4 at twice its substeps gives the same throws
    import dataclasses

    fine = ThrowTask(dataclasses.replace(ThrowConfig(), physics="reference",
                                         substeps=2 * ref.params.substeps))
    a, b = ref.rollout(res["c"].mu[:, -1]), fine.rollout(res["c"].mu[:, -1])
    assert np.max(np.abs(a.ball_final - b.ball_final)) < 1e-6
    np.testing.assert_allclose(a.reward, b.reward, rtol=1e-8)


def test_curves_round_trip_and_iteration_thetas(tmp_path, task):
    cfg = SMALL.search(alpha=0.4)
    res = experiments.run_configs({"run": cfg}, task)
    experiments.save_curves(res, tmp_path / experiments.CURVES)
    back = experiments.load_curves(tmp_path / experiments.CURVES)
    for name in experiments.CURVE_ARRAYS:
        assert np.array_equal(back["run"][name], getattr(res["run"], name), equal_nan=True)
    thetas, labels = experiments.iteration_thetas(tmp_path, [0, 3])
    assert np.array_equal(thetas[0], np.zeros(10)) and np.array_equal(thetas[1], res["run"].mu[0, 3])
    with pytest.raises(InputError, match="outside 0..3"):
        experiments.iteration_thetas(tmp_path, [4])
    (tmp_path / "bad.npz").write_bytes(b"not a zip")
    with pytest.raises(InputError, match="not a thrower curves file"):
        experiments.load_curves(tmp_path / "bad.npz")


def test_load_theta_refuses_what_is_not_a_theta(tmp_path):
    p = tmp_path / "best_theta.json"
    for text, word in (("{}", "not a theta file"), ('{"theta": [1, 2]}', "10 finite numbers"),
                       ('{"theta": [null, 0, 0, 0, 0, 0, 0, 0, 0, 0]}', "10 finite numbers"),
                       ("[", "not a theta file")):
        p.write_text(text)
        with pytest.raises(InputError, match=word):
            experiments.load_theta(tmp_path)
    with pytest.raises(InputError, match="no such file"):
        experiments.load_theta(tmp_path / "missing.json")
    p.write_text(json.dumps({"theta": list(range(10))}))
    assert experiments.load_theta(p).tolist() == list(range(10))


def test_homework_writes_only_what_its_parts_make(tmp_path, task):
    doc = experiments.homework(tmp_path, task, SMALL, parts=("compare",))
    assert set(doc["configurations"]) == set(experiments.compare_configs())
    assert doc["figures"] == ["d_learning_rates.png", "e_learned_sigma.png",
                              "f_natural_gradient.png", "compare_methods.png"]
    for key, s in doc["configurations"].items():  # the headline and what stands beside it
        mp, ex = s["mean_policy"], s["exploratory"]
        assert mp["physics"] == "reference" and mp["trials"] == 2, key
        assert mp["ci95"][0] <= mp["return"] <= mp["ci95"][1]
        assert ex["ci95"][0] <= ex["return"] <= ex["ci95"][1]
        assert ex["return"] == s["final_mean_return"]
    assert sorted(p.name for p in tmp_path.iterdir()) == sorted(
        ["best_theta.json", "curves.npz", "methods.md", "summary.json", *doc["figures"]])
    md = (tmp_path / "methods.md").read_text()  # ranked by the mean policy, best first
    ranked = sorted(doc["configurations"].values(), key=lambda s: -s["mean_policy"]["return"])
    assert md.splitlines()[2].startswith(f"| 1 | {ranked[0]['name']} |")
    assert md.count("\n| ") == len(ranked) + 1
    assert doc["best"]["return"] == max(s["best_return"] for s in doc["configurations"].values())
    with pytest.raises(InputError, match="parts"):
        experiments.homework(tmp_path, task, SMALL, parts=("b",))


@pytest.mark.parametrize("kw,word", [(dict(trials=0), "trials"), (dict(seed=-1), "seed"),
                                     (dict(episodes=2.5), "episodes")])
def test_sweep_config_refuses_bad_values(kw, word):
    with pytest.raises(InputError, match=word):
        experiments.SweepConfig(**kw)


@pytest.mark.parametrize("kw,word", [(dict(sigma=0.0), "sigma"),
                                     (dict(sigma=1e9), r"sigma must be a finite number in \(0, 10000\]"),
                                     (dict(epsilon=-1.0), "epsilon"), (dict(trials=0), "trials")])
def test_explore_config_refuses_bad_values(kw, word):
    with pytest.raises(InputError, match=word):
        exploration.ExploreConfig(**kw)


def test_ray_tasks_get_one_thread_and_the_same_task(task):
    tc = ThrowConfig(measure="closest")
    t = experiments.worker_task(tc)
    assert t.config == tc and experiments.worker_task(tc) is t


def test_a_failed_trial_keeps_the_finished_configurations(tmp_path, monkeypatch):
    """A trial that still fails after Ray's retries: the sweep names it, and the configurations
    whose trials all finished are computed, summarized and written all the same."""
    import contextlib

    from robokit import cluster
    from thrower import experiments
    from thrower.search import SearchConfig

    configs = {"a": SearchConfig(trials=2, iterations=2, episodes=3, label="a"),
               "b": SearchConfig(trials=2, iterations=2, episodes=3, seed=1, label="b")}

    def fake_map(fn, items, **kw):  # run each unit here; the last one "fails"
        results = [fn(u) for u in items[:-1]] + [None]
        raise cluster.TaskFailed("configuration 'b' trial 1 failed after 3 retries",
                                 [(len(items) - 1, "configuration 'b' trial 1", "boom")], results)

    monkeypatch.setattr(cluster, "session", lambda *a, **k: contextlib.nullcontext())
    monkeypatch.setattr(cluster, "map_ordered", fake_map)
    with pytest.raises(experiments.SweepFailed) as info:
        experiments.run_configs(configs, ThrowConfig(physics="fast"), ray=True)
    assert list(info.value.results) == ["a"] and info.value.failed == ["configuration 'b' trial 1"]
    local = experiments.run_configs({"a": configs["a"]}, ThrowConfig(physics="fast"), ray=False)
    assert np.array_equal(info.value.results["a"].mean_return, local["a"].mean_return,
                          equal_nan=True)

    monkeypatch.setattr(experiments.protocol, "configs", lambda part, sweep=None: configs)
    monkeypatch.setattr(experiments, "backend",
                        lambda *a, **k: contextlib.nullcontext(None))
    with pytest.raises(experiments.SweepFailed) as info:
        experiments.homework(tmp_path, ThrowConfig(physics="fast"), parts=("homework",),
                             ray=True)
    doc = json.loads((tmp_path / "summary.json").read_text())
    assert list(doc["configurations"]) == ["a"]
    assert doc["failed"]["trials"] == ["configuration 'b' trial 1"]
    assert (tmp_path / "curves.npz").is_file() and info.value.doc is not None
