"""Ray Tune over the policy-search settings at a fixed budget of episodes per trial.

Searched (random search, Ray Tune's ``BasicVariantGenerator`` seeded by ``seed``):

* ``pg`` with a learned sigma: alpha (log-uniform 0.02..1), alpha_sigma (log-uniform
  0.001..0.3; small is nearly a fixed sigma), sigma0 (uniform 2..20), episodes per iteration
  (10, 15, 25, 40, 50);
* ``cmaes``: sigma0 (uniform 2..20) and the population = episodes per iteration
  (8, 10, 15, 25, 40, 50).

(Ray Tune samples every key for every setting; a setting uses the keys of its method.)

Every sampled setting runs ``trials`` trials of ``budget // episodes`` iterations (so every
setting spends the same episodes), seeds as in every sweep (``SeedSequence(seed).spawn``);
its score is the homework's measure, the mean over trials of the last iteration's average
return. The homework's own configurations run beside them at the same budget, trials and seed
(the reference rows), so the table says what the search gained. One Tune trial is one Ray task
with its own batched ``ThrowTask`` on one thread.
"""

from __future__ import annotations

import contextlib
import dataclasses
import math
import os
import tempfile
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from robokit.config import option
from robokit.errors import InputError
from thrower.search import METHODS, SearchConfig, run_many
from thrower.task import ThrowConfig, ThrowTask

TUNED = ("pg", "cmaes")
PG_EPISODES = (10, 15, 25, 40, 50)
CMAES_POPULATIONS = (8, 10, 15, 25, 40, 50)


@dataclass(frozen=True)
class TuneConfig:
    """The hyperparameter search."""

    budget: int = option(2500, unit="episodes",
                         help="episodes per trial of every setting (iterations = budget // "
                              "episodes); the homework's is 100 x 25 = 2500")
    samples: int = option(12, help="settings sampled per method (Ray Tune's num_samples)")
    methods: str = option(",".join(TUNED), metavar="M1,M2",
                          help="methods to tune, comma-separated: pg (alpha, alpha_sigma, "
                               "sigma0, episodes) and/or cmaes (sigma0, population)")
    trials: int = option(3, help="independent trials per setting; the score is their mean")
    seed: int = option(0, help="master seed (>= 0) of the sampling and of every setting's trials")

    def __post_init__(self):
        for name in ("budget", "samples", "trials"):
            v = getattr(self, name)
            if not (isinstance(v, int) and not isinstance(v, bool) and v >= 1):
                raise InputError(f"{name} must be an integer >= 1, got {v!r}")
        if self.budget < 2 * max(PG_EPISODES + CMAES_POPULATIONS):
            raise InputError(f"budget must be >= {2 * max(PG_EPISODES + CMAES_POPULATIONS)} "
                             f"episodes (two iterations of the largest population), got "
                             f"{self.budget}")
        ms = self.method_list
        if not isinstance(self.methods, str) or not ms or len(set(ms)) != len(ms) or any(
                m not in TUNED for m in ms):
            raise InputError(f"methods must be some of {', '.join(TUNED)}, comma-separated, "
                             f"each once; got {self.methods!r}")
        SearchConfig(trials=self.trials, seed=self.seed)  # the same checks and messages

    @property
    def method_list(self) -> list[str]:
        if not isinstance(self.methods, str):
            return []
        return [m.strip() for m in self.methods.split(",") if m.strip()]

    @property
    def total_episodes(self) -> int:
        """Episodes of the whole search (sampled settings and the reference rows)."""
        return self.budget * self.trials * (self.samples * len(self.method_list) + len(REFERENCES))


#: the homework's configurations, rerun at the tune's budget as the reference rows
REFERENCES = {
    "homework d: pg alpha 0.4, fixed sigma 10": dict(method="pg", alpha=0.4, baseline="mean"),
    "homework e': pg alpha 0.4, alpha_sigma 0.01": dict(method="pg", alpha=0.4, baseline="mean",
                                                        learn_sigma=True, alpha_sigma=0.01,
                                                        sigma_min=1.0),
    "comparison: REPS epsilon 1": dict(method="reps", epsilon=1.0),
    "comparison: CMA-ES population 25": dict(method="cmaes"),
}


def search_config(params: dict, cfg: TuneConfig, label: str = "") -> SearchConfig:
    """The SearchConfig of one sampled setting (``params`` as Ray Tune samples them)."""
    method = params["method"]
    if method not in METHODS:
        raise InputError(f"unknown method {method!r}")
    episodes = int(params["population"] if method == "cmaes" else params["pg_episodes"])
    kw = dict(method=method, sigma0=float(params.get("sigma0", 10.0)), episodes=episodes,
              iterations=cfg.budget // episodes, trials=cfg.trials, seed=cfg.seed, label=label)
    if method == "pg":
        kw.update(alpha=float(params["alpha"]), baseline="mean", learn_sigma=True,
                  alpha_sigma=float(params["alpha_sigma"]),
                  sigma_min=min(1.0, float(params.get("sigma0", 10.0))))
    return SearchConfig(**kw)


def score(result: dict, task: ThrowTask) -> dict:
    """The metrics of one setting: the homework's final mean return (mean over trials of the
    last iteration's average return), the return of each trial's final mean throw, divergences."""
    last = result["mean_return"][:, -1]
    mu = result["mu"][:, -1]
    live = np.all(np.isfinite(mu), axis=1)
    throw = task.rewards(mu[live]) if live.any() else np.zeros(0)
    finite = np.isfinite(last)
    return {
        "final_mean_return": float(np.mean(last[finite])) if finite.any() else -math.inf,
        "final_mean_return_trials": [float(x) if np.isfinite(x) else None for x in last],
        "mean_throw_return": float(np.mean(throw)) if throw.size and np.all(np.isfinite(throw))
        else -math.inf,
        "diverged_trials": int(np.sum(result["diverged_at"] >= 0)),
        "best_return": float(result["best_return"]),
    }


def _param_space(cfg: TuneConfig) -> dict:
    from ray import tune

    return {
        "method": tune.grid_search(cfg.method_list),
        "alpha": tune.loguniform(0.02, 1.0),
        "alpha_sigma": tune.loguniform(1e-3, 0.3),
        "sigma0": tune.uniform(2.0, 20.0),
        "pg_episodes": tune.choice(list(PG_EPISODES)),
        "population": tune.choice(list(CMAES_POPULATIONS)),
    }


def _trainable(params: dict, cfg: TuneConfig, task_config: ThrowConfig) -> None:
    from ray import tune

    from thrower.experiments import _worker_task

    task = _worker_task(task_config)
    scfg = search_config(params, cfg)
    (res,) = run_many([scfg], task.rewards, task.n_weights)
    tune.report({**score(res, task), "iterations": scfg.iterations})


@contextlib.contextmanager
def _quiet_tune():
    """Ray Tune's console table and loggers off; results stay in memory."""
    keys = {"TUNE_DISABLE_AUTO_CALLBACK_LOGGERS": "1", "RAY_AIR_NEW_OUTPUT": "0",
            "TUNE_DISABLE_STRICT_METRIC_CHECKING": "1", "RAY_TRAIN_V2_ENABLED": "0"}
    old = {k: os.environ.get(k) for k in keys}
    os.environ.update(keys)
    try:
        yield
    finally:
        for k, v in old.items():
            if v is None:
                os.environ.pop(k, None)
            else:
                os.environ[k] = v


def run(cfg: TuneConfig, task: ThrowTask | ThrowConfig | None = None, *,
        ray: str | None | bool = None, progress: bool = False) -> dict:
    """Run the search on Ray (``ray`` as for :func:`thrower.experiments.run_configs`; ``False``
    is not allowed: Tune needs Ray). Returns rows (sorted best first) and the references."""
    from robokit import cluster
    from thrower.experiments import run_configs

    if ray is False:
        raise InputError("thrower tune runs on Ray: give --ray (no value: a local Ray)")
    task_config = task.config if isinstance(task, ThrowTask) else (task or ThrowConfig())
    task_config = dataclasses.replace(task_config, threads=1)
    with cluster.session(None if ray is True else ray) as s, _quiet_tune():
        from ray import tune
        from ray.tune.search import BasicVariantGenerator

        with tempfile.TemporaryDirectory(prefix="thrower-tune-") as storage:
            tuner = tune.Tuner(
                tune.with_parameters(_trainable, cfg=cfg, task_config=task_config),
                param_space=_param_space(cfg),
                tune_config=tune.TuneConfig(
                    metric="final_mean_return", mode="max", num_samples=cfg.samples,
                    search_alg=BasicVariantGenerator(random_state=cfg.seed)),
                run_config=tune.RunConfig(storage_path=storage, name="thrower", verbose=0,
                                          failure_config=tune.FailureConfig(
                                              max_failures=cluster.MAX_RETRIES)))
            grid = tuner.fit()
            rows = []
            for i in range(len(grid)):
                r = grid[i]
                if r.error is not None:
                    raise InputError(f"tune setting {r.config} failed after "
                                     f"{cluster.MAX_RETRIES + 1} attempts: {r.error}")
                p = r.config
                scfg = search_config(p, cfg)
                rows.append({"method": p["method"],
                             "alpha": scfg.alpha if scfg.method == "pg" else None,
                             "alpha_sigma": scfg.alpha_sigma if scfg.method == "pg" else None,
                             "sigma0": scfg.sigma0, "episodes": scfg.episodes,
                             "iterations": scfg.iterations,
                             **{k: r.metrics[k] for k in ("final_mean_return",
                                                          "final_mean_return_trials",
                                                          "mean_throw_return", "diverged_trials",
                                                          "best_return")}})
        refs_cfg = {name: SearchConfig(**{"sigma0": 10.0, **kw}, episodes=25,
                                       iterations=cfg.budget // 25, trials=cfg.trials,
                                       seed=cfg.seed, label=name)
                    for name, kw in REFERENCES.items()}
        ref_task = ThrowTask(task_config)
        ref_res = run_configs(refs_cfg, ref_task, ray=ray, progress=progress)
        refs = [{"configuration": name, "method": c.method, "sigma0": c.sigma0,
                 "episodes": c.episodes, "iterations": c.iterations,
                 **score(ref_res[name], ref_task)} for name, c in refs_cfg.items()]
        startup = s.startup_s
    rows.sort(key=lambda r: (-r["final_mean_return"], r["method"], r["sigma0"]))
    return {"config": dataclasses.asdict(cfg), "rows": rows, "references": refs,
            "best": rows[0] if rows else None, "ray_startup_s": startup,
            "total_episodes": cfg.total_episodes}


def _fmt(v, spec: str) -> str:
    if v is None:
        return "—"
    if isinstance(v, float) and not math.isfinite(v):
        return "diverged"
    return format(v, spec)


TABLE_COLUMNS = ("rank", "method", "alpha", "alpha_sigma", "sigma0", "episodes", "iterations",
                 "final_mean_return", "mean_throw_return", "diverged_trials")


def table(result: dict) -> str:
    """The settings (best first) and the reference rows as a Markdown table."""
    head = "| " + " | ".join(TABLE_COLUMNS) + " |\n|" + " --- |" * len(TABLE_COLUMNS) + "\n"
    lines = []
    for i, r in enumerate(result["rows"], 1):
        lines.append(f"| {i} | {r['method']} | {_fmt(r['alpha'], '.3g')} | "
                     f"{_fmt(r['alpha_sigma'], '.3g')} | {r['sigma0']:.3g} | {r['episodes']} | "
                     f"{r['iterations']} | {_fmt(r['final_mean_return'], '.4g')} | "
                     f"{_fmt(r['mean_throw_return'], '.4g')} | {r['diverged_trials']} |")
    for r in result["references"]:
        lines.append(f"| ref | {r['configuration']} | | | {r['sigma0']:.3g} | {r['episodes']} | "
                     f"{r['iterations']} | {_fmt(r['final_mean_return'], '.4g')} | "
                     f"{_fmt(r['mean_throw_return'], '.4g')} | {r['diverged_trials']} |")
    return head + "\n".join(lines) + "\n"


def write(out: Path, result: dict) -> list[str]:
    """tune.json, tune.csv, tune.md and tune.png into the folder ``out``."""
    import csv
    import io

    from robokit.atomic import atomic_open, write_json
    from robokit.plotting import save, subplots

    out = Path(out)
    write_json(out / "tune.json", result)
    buf = io.StringIO()
    w = csv.writer(buf)
    w.writerow(TABLE_COLUMNS)
    for i, r in enumerate(result["rows"], 1):
        w.writerow([i] + [r[k] if r[k] is not None else "" for k in TABLE_COLUMNS[1:]])
    for r in result["references"]:
        w.writerow(["ref", r["configuration"], "", "", r["sigma0"], r["episodes"],
                    r["iterations"], r["final_mean_return"], r["mean_throw_return"],
                    r["diverged_trials"]])
    with atomic_open(out / "tune.csv", "w", encoding="utf-8", newline="") as fh:
        fh.write(buf.getvalue())
    with atomic_open(out / "tune.md", "w", encoding="utf-8") as fh:
        fh.write(table(result))

    fig, axes = subplots(1, 2, figsize=(12, 4.5))
    marker = {"pg": "o", "cmaes": "s"}
    for ax, x in zip(axes, ("sigma0", "episodes"), strict=True):
        for m in TUNED:
            rows = [r for r in result["rows"] if r["method"] == m
                    and math.isfinite(r["final_mean_return"])]
            if rows:
                ax.scatter([r[x] for r in rows], [-r["final_mean_return"] for r in rows],
                           marker=marker[m], label=f"{m} (sampled)", alpha=0.8)
        for r in result["references"]:
            if math.isfinite(r["final_mean_return"]):
                ax.scatter([r[x]], [-r["final_mean_return"]], marker="*", s=120,
                           label=r["configuration"])
        ax.set_yscale("log")
        ax.set_xlabel(x + (" (population for cmaes)" if x == "episodes" else ""))
        ax.set_ylabel("-(final mean return), lower is better")
        ax.grid(alpha=0.3)
    axes[0].set_title(f"thrower tune: {result['config']['budget']} episodes per trial, "
                      f"{result['config']['trials']} trials per setting", fontsize=9)
    axes[1].legend(fontsize=7)
    save(fig, out / "tune.png")
    return [str(out / n) for n in ("tune.json", "tune.csv", "tune.md", "tune.png")]
