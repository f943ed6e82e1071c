"""thrower.tune: Ray Tune over the search settings; its numbers are the local runs' numbers."""

import numpy as np
import pytest

from robokit.errors import InputError
from thrower import tune
from thrower.search import run_many
from thrower.task import ThrowTask

pytestmark = [pytest.mark.ray, pytest.mark.slow]


def test_tune_rows_are_the_settings_run_here(ray_session, tmp_path):
    cfg = tune.TuneConfig(budget=100, samples=1, trials=1, seed=4)
    res = tune.run(cfg)
    assert [r["method"] for r in sorted(res["rows"], key=lambda r: r["method"])] == ["cmaes", "pg"]
    assert len(res["references"]) == len(tune.REFERENCES)
    finals = [r["final_mean_return"] for r in res["rows"]]
    assert finals == sorted(finals, reverse=True) and res["best"] == res["rows"][0]
    task = ThrowTask()
    for row in res["rows"]:
        assert row["iterations"] == 100 // row["episodes"]
        assert 2.0 <= row["sigma0"] <= 20.0
        params = {"method": row["method"], "alpha": row["alpha"], "alpha_sigma": row["alpha_sigma"],
                  "sigma0": row["sigma0"], "pg_episodes": row["episodes"],
                  "population": row["episodes"]}
        (here,) = run_many([tune.search_config(params, cfg)], task.rewards, task.n_weights)
        assert tune.score(here, task)["final_mean_return"] == row["final_mean_return"]
    assert res["total_episodes"] == 100 * 1 * (2 + 4)
    again = tune.run(cfg)  # the same seed samples the same settings
    assert again["rows"] == res["rows"]
    files = tune.write(tmp_path, res)
    assert [p.rsplit("/", 1)[-1] for p in files] == ["tune.json", "tune.csv", "tune.md", "tune.png"]
    md = (tmp_path / "tune.md").read_text()
    assert md.count("\n| ref |") == 4 and md.count("\n| 1 |") == 1
    assert (tmp_path / "tune.csv").read_text().splitlines()[0].startswith("rank,method,alpha")


@pytest.mark.parametrize("kw,word", [
    (dict(budget=10), "budget must be >= 100"), (dict(samples=0), "samples"),
    (dict(methods="pg,pg"), "each once"), (dict(methods="reps"), "some of pg, cmaes"),
    (dict(trials=0), "trials"), (dict(seed=-1), "seed"),
])
def test_bad_tune_configs(kw, word):
    with pytest.raises(InputError, match=word):
        tune.TuneConfig(**kw)


def test_tune_needs_ray():
    with pytest.raises(InputError, match="runs on Ray"):
        tune.run(tune.TuneConfig(), ray=False)


def test_search_config_of_a_sample():
    cfg = tune.TuneConfig(budget=1000, trials=2, seed=1)
    s = tune.search_config({"method": "pg", "alpha": 0.3, "alpha_sigma": 0.02, "sigma0": 5.0,
                            "pg_episodes": 40, "population": 8}, cfg)
    assert (s.method, s.episodes, s.iterations, s.learn_sigma, s.trials, s.seed) == \
        ("pg", 40, 25, True, 2, 1)
    c = tune.search_config({"method": "cmaes", "alpha": 0.3, "alpha_sigma": 0.02, "sigma0": 5.0,
                            "pg_episodes": 40, "population": 8}, cfg)
    assert (c.method, c.episodes, c.iterations, c.sigma0) == ("cmaes", 8, 125, 5.0)
    assert np.isclose(s.sigma_min, 1.0)
