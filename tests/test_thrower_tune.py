"""thrower.tune: Ray Tune over the search settings; its numbers are the local runs' numbers."""

import numpy as np
import pytest

from robokit.errors import InputError
from thrower import protocol, tune
from thrower.search import METHODS, run_many
from thrower.summary import reference_task
from thrower.task import ThrowTask


@pytest.mark.ray
@pytest.mark.slow
def test_tune_rows_are_the_settings_run_here(ray_session, tmp_path):
    cfg = tune.TuneConfig(budget=100, samples=1, trials=1, seed=4, methods="pg,snes")
    res = tune.run(cfg, log=tmp_path / "tune.log")
    assert sorted(r["method"] for r in res["rows"]) == ["pg", "snes"]
    assert [r["key"] for r in res["references"]] == ["d_alpha0.4_baseline",
                                                     "e_alpha0.4_learned_sigma_slow", "snes"]
    scores = [r["mean_policy_return"] for r in res["rows"]]
    assert scores == sorted(scores, reverse=True) and res["best"] == res["rows"][0]
    task, ref = ThrowTask(), reference_task()
    for row in res["rows"]:
        assert row["iterations"] == 100 // row["episodes"]
        assert 2.0 <= row["sigma0"] <= 20.0
        params = {"method": row["method"], "sigma0": row["sigma0"],
                  f"{row['method']}_episodes": row["episodes"],
                  **{("nat_" if row["method"] == "natural" else "") + k: v
                     for k, v in row["settings"].items()}}
        (here,) = run_many([tune.search_config(params, cfg)], task.rewards, task.n_weights)
        s = tune.score(here, ref)
        assert s["mean_policy_return"] == row["mean_policy_return"]  # the local run's number
        assert s["mean_policy_return"] == pytest.approx(float(np.mean(ref.rewards(here.final_mu))))
    assert res["total_episodes"] == 100 * 1 * (2 + 3)
    again = tune.run(cfg)  # the same seed samples the same settings
    assert again["rows"] == res["rows"]
    files = tune.write(tmp_path, res)
    assert [p.rsplit("/", 1)[-1] for p in files] == ["tune.json", "tune.csv", "tune.md", "tune.png"]
    md = (tmp_path / "tune.md").read_text()
    assert md.count("\n| ref |") == 3 and md.count("\n| 1 |") == 1
    assert (tmp_path / "tune.csv").read_text().splitlines()[0].startswith("rank,method,settings")


def test_every_method_has_a_space_and_a_reference_row():
    assert set(tune.SPACES) == set(METHODS)
    cfg = tune.TuneConfig(methods=",".join(METHODS), samples=1, trials=1)
    assert {protocol.config(k).method for k in cfg.references} == set(METHODS)


@pytest.mark.parametrize("kw,word", [
    (dict(budget=10), "budget must be"), (dict(samples=0), "samples"),
    (dict(methods="pg,pg"), "each once"), (dict(methods="sgd"), "some of pg, natural"),
    (dict(trials=0), "trials"), (dict(seed=-1), "seed"),
    (dict(budget=10**14), "budget"), (dict(samples=10**11, trials=10**6), "samples"),
    (dict(samples=5000, trials=1000, budget=10**6), "episodes"),
])
def test_bad_tune_configs_are_refused_before_ray_starts(kw, word):
    with pytest.raises(InputError, match=word):
        tune.TuneConfig(**kw)


def test_tune_needs_ray():
    with pytest.raises(InputError, match="runs on Ray"):
        tune.run(tune.TuneConfig(), ray=False)


def test_an_interrupted_tune_is_an_interrupt_not_a_key_error():
    class Result:
        error, metrics, config = None, {}, {"method": "pg"}

    with pytest.raises(KeyboardInterrupt):
        tune._rows([Result()], tune.TuneConfig())


def test_search_config_of_a_sample():
    cfg = tune.TuneConfig(budget=1000, trials=2, seed=1)
    s = tune.search_config({"method": "pg", "alpha": 0.3, "alpha_sigma": 0.02, "sigma0": 5.0,
                            "pg_episodes": 40, "cmaes_episodes": 8}, cfg)
    assert (s.method, s.episodes, s.iterations, s.learn_sigma, s.trials, s.seed) == \
        ("pg", 40, 25, True, 2, 1)
    c = tune.search_config({"method": "cmaes", "alpha": 0.3, "sigma0": 5.0, "pg_episodes": 40,
                            "cmaes_episodes": 8}, cfg)
    assert (c.method, c.episodes, c.iterations, c.sigma0) == ("cmaes", 8, 125, 5.0)
    assert np.isclose(s.sigma_min, 1.0)
    n = tune.search_config({"method": "natural", "nat_alpha": 0.003, "nat_alpha_sigma": 1e-4,
                            "sigma0": 8.0, "natural_episodes": 25}, cfg)
    assert (n.alpha, n.alpha_sigma, n.learn_sigma) == (0.003, 1e-4, True)
    assert tune.settings(n) == {"alpha": 0.003, "alpha_sigma": 1e-4}
