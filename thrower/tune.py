"""Ray Tune over the settings of any method of the family at a fixed budget of episodes.

Searched (random search, Ray Tune's ``BasicVariantGenerator`` seeded by ``seed``), per method
(:data:`SPACES`; every method also samples sigma0 uniform in 2..20 and its episodes per
iteration from :data:`EPISODES`):

* ``pg``, ``natural``: alpha and alpha_sigma (log-uniform; a learned sigma, baseline mean);
* ``reps``: epsilon; ``power``: the temperature h and the best rollouts kept; ``pibb``: h;
* ``cem``: elite fraction, smoothing and extra noise; ``snes``: eta_mu;
  ``pgpe``: its two step sizes; ``cmaes``: sigma0 and the population only.

(Ray Tune samples every key for every setting; a setting uses the keys of its method.)

Every sampled setting runs ``trials`` trials of ``budget // episodes`` iterations (so every
setting spends the same episodes), seeds as in every sweep (``SeedSequence(seed).spawn``);
its score is the headline of :mod:`thrower.summary`: the mean over trials of the return of
each trial's final mean policy (theta = mu) at the reference physics; the exploratory average
of the last iteration is reported beside it. The comparison's configurations
(:data:`thrower.protocol.REFERENCES`) of the tuned methods run beside them at the same budget,
trials and seed (the reference rows), so the table says what the search gained. One Tune
trial is one Ray task with its own batched ``ThrowTask`` on one thread. Everything that can be
checked is checked before Ray starts; Ray Tune's own output goes to ``tune.log`` in the run
folder unless ``verbose``.
"""

from __future__ import annotations

import contextlib
import dataclasses
import logging
import math
import os
import tempfile
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from robokit.config import check_fields, option
from robokit.errors import InputError
from thrower import protocol
from thrower.search import METHODS, SearchConfig, SearchResult, run_many
from thrower.task import ThrowConfig, ThrowTask

TUNED = ("pg", "cmaes")
EPISODES = {"pgpe": (10, 20, 40, 50), "cmaes": (8, 10, 15, 25, 40, 50),
            "snes": (8, 10, 15, 25, 40, 50), "cem": (10, 15, 25, 40, 50)}
DEFAULT_EPISODES = (10, 15, 25, 40, 50)
#: the most episodes one search may spend in all (settings x trials x budget): 1e8 episodes are
#: about 4 days at the 300 rollouts/s of a 2-core machine
MAX_TOTAL_EPISODES = 10**8


def _spaces() -> dict[str, dict]:
    """The sampled keys per method: name -> (kind, low, high) or ('choice', values)."""
    return {
        "pg": {"alpha": ("log", 0.02, 1.0), "alpha_sigma": ("log", 1e-3, 0.3)},
        "natural": {"nat_alpha": ("log", 2e-4, 1e-2), "nat_alpha_sigma": ("log", 1e-5, 3e-3)},
        "reps": {"epsilon": ("log", 0.1, 3.0)},
        "power": {"temperature": ("log", 1.0, 30.0), "power_best": ("choice", (5, 10, 20, 50))},
        "pibb": {"temperature": ("log", 1.0, 30.0)},
        "cem": {"elite_fraction": ("uniform", 0.05, 0.5), "smoothing": ("uniform", 0.3, 1.0),
                "cem_noise": ("uniform", 0.0, 20.0)},
        "snes": {"eta_mu": ("log", 0.1, 2.0)},
        "pgpe": {"pgpe_alpha": ("log", 0.02, 1.0), "pgpe_alpha_sigma": ("log", 0.01, 0.5)},
        "cmaes": {},
    }


SPACES = _spaces()


def method_episodes(method: str) -> tuple[int, ...]:
    return EPISODES.get(method, DEFAULT_EPISODES)


@dataclass(frozen=True)
class TuneConfig:
    """The hyperparameter search."""

    budget: int = option(2500, unit="episodes", integer=True, low=100, high=10**7,
                         help="episodes per trial of every setting (iterations = budget // "
                              "episodes); the homework's is 100 x 25 = 2500")
    samples: int = option(12, integer=True, low=1, high=10**4,
                          help="settings sampled per method (Ray Tune's num_samples)")
    methods: str = option(",".join(TUNED), metavar="M1,M2",
                          help=f"methods to tune, comma-separated, any of {', '.join(METHODS)}")
    trials: int = option(3, integer=True, low=1, high=1000,
                         help="independent trials per setting; the score is their mean")
    seed: int = option(0, integer=True, low=0,
                       help="master seed (>= 0) of the sampling and of every setting's trials")

    def __post_init__(self):
        check_fields(self)
        ms = self.method_list
        if not isinstance(self.methods, str) or not ms or len(set(ms)) != len(ms) or any(
                m not in METHODS for m in ms):
            raise InputError(f"--methods must be some of {', '.join(METHODS)}, comma-separated, "
                             f"each once; got {self.methods!r}")
        need = 2 * max(max(method_episodes(m)) for m in ms)
        if self.budget < need:
            raise InputError(f"--budget must be >= {need} episodes (two iterations of the "
                             f"largest population), got {self.budget}")
        if self.total_episodes > MAX_TOTAL_EPISODES:
            raise InputError(f"this search would run {self.total_episodes:.3g} episodes "
                             f"(budget x trials x settings), more than {MAX_TOTAL_EPISODES:.0e} "
                             "(days of simulation): lower --budget, --samples or --trials")

    @property
    def method_list(self) -> list[str]:
        if not isinstance(self.methods, str):
            return []
        return [m.strip() for m in self.methods.split(",") if m.strip()]

    @property
    def references(self) -> list[str]:
        """The reference rows of the tuned methods (:data:`thrower.protocol.REFERENCES`)."""
        ms = set(self.method_list)
        return [k for k in protocol.REFERENCES if protocol.config(k).method in ms]

    @property
    def total_episodes(self) -> int:
        """Episodes of the whole search (sampled settings and the reference rows)."""
        return self.budget * self.trials * (self.samples * len(self.method_list)
                                            + len(self.references))


def search_config(params: dict, cfg: TuneConfig, label: str = "") -> SearchConfig:
    """The SearchConfig of one sampled setting (``params`` as Ray Tune samples them)."""
    method = params["method"]
    if method not in METHODS:
        raise InputError(f"unknown method {method!r}")
    episodes = int(params[f"{method}_episodes"])
    sigma0 = float(params.get("sigma0", 10.0))
    kw = dict(method=method, sigma0=sigma0, episodes=episodes,
              iterations=cfg.budget // episodes, trials=cfg.trials, seed=cfg.seed, label=label,
              sigma_min=min(1.0 if method in ("pg", "natural") else 0.1, sigma0))
    for key in SPACES[method]:
        kw[key.removeprefix("nat_")] = params[key]
    if method in ("pg", "natural"):
        kw.update(baseline="mean", learn_sigma=True)
    if method == "power":
        kw["power_best"] = int(kw["power_best"])
    return SearchConfig(**kw)


def settings(scfg: SearchConfig) -> dict:
    """The tuned fields of a setting, by name."""
    return {k.removeprefix("nat_"): getattr(scfg, k.removeprefix("nat_"))
            for k in SPACES[scfg.method]}


def score(result: SearchResult, reference: ThrowTask) -> dict:
    """The metrics of one setting: the mean over trials of each final mean policy's return at
    the reference physics (the score; -inf if a trial diverged), the exploratory average of
    the last iteration, divergences."""
    last = result.mean_return[:, -1]
    mu = result.final_mu
    live = np.all(np.isfinite(mu), axis=1)
    throw = reference.rewards(mu[live]) if live.any() else np.zeros(0)
    finite = np.isfinite(last)
    ok = throw.size == len(mu) and np.all(np.isfinite(throw))
    return {
        "mean_policy_return": float(np.mean(throw)) if ok else -math.inf,
        "mean_policy_trials": [float(x) for x in throw] if ok else None,
        "final_mean_return": float(np.mean(last[finite])) if finite.all() else -math.inf,
        "diverged_trials": int(np.sum(result.diverged_at >= 0)),
    }


METRICS = ("mean_policy_return", "mean_policy_trials", "final_mean_return", "diverged_trials")


def _param_space(cfg: TuneConfig) -> dict:
    from ray import tune

    kinds = {"log": tune.loguniform, "uniform": tune.uniform}
    space = {"method": tune.grid_search(cfg.method_list), "sigma0": tune.uniform(2.0, 20.0)}
    for m in cfg.method_list:
        space[f"{m}_episodes"] = tune.choice(list(method_episodes(m)))
        for key, spec in SPACES[m].items():
            space[key] = (tune.choice(list(spec[1])) if spec[0] == "choice"
                          else kinds[spec[0]](spec[1], spec[2]))
    return space


def _reference(task_config: ThrowConfig) -> ThrowTask:
    from thrower.summary import reference_task

    return reference_task(task_config)


def _trainable(params: dict, cfg: TuneConfig, task_config: ThrowConfig) -> None:
    from ray import tune

    from thrower.experiments import worker_task

    task = worker_task(task_config)
    scfg = search_config(params, cfg)
    (res,) = run_many([scfg], task.rewards, task.n_weights)
    tune.report({**score(res, _reference(task_config)), "iterations": scfg.iterations})


@contextlib.contextmanager
def _quiet_tune(log: Path | None, verbose: bool):
    """Ray Tune's console table, loggers and tracebacks off the terminal (into ``log`` when
    given) unless ``verbose``; results stay in memory."""
    keys = {"TUNE_DISABLE_AUTO_CALLBACK_LOGGERS": "1", "RAY_AIR_NEW_OUTPUT": "0",
            "TUNE_DISABLE_STRICT_METRIC_CHECKING": "1", "RAY_TRAIN_V2_ENABLED": "0"}
    old = {k: os.environ.get(k) for k in keys}
    os.environ.update(keys)
    loggers = [logging.getLogger(n) for n in ("ray", "ray.tune", "ray.train", "ray.air")]
    saved = [(lg.handlers[:], lg.propagate, lg.level) for lg in loggers]
    handler = None
    if not verbose:
        handler = logging.FileHandler(log, encoding="utf-8") if log else logging.NullHandler()
        for lg in loggers:
            lg.handlers, lg.propagate = [handler], False
    try:
        yield
    finally:
        for lg, (h, prop, lvl) in zip(loggers, saved, strict=True):
            lg.handlers, lg.propagate, lg.level = h, prop, lvl
        if handler is not None:
            handler.close()
        for k, v in old.items():
            if v is None:
                os.environ.pop(k, None)
            else:
                os.environ[k] = v


def _rows(grid, cfg: TuneConfig) -> list[dict]:
    """One row per Tune result; an interrupted search (a result without metrics and without
    an error: Ray Tune stopped it on Ctrl-C) is a KeyboardInterrupt, not a KeyError."""
    from robokit import cluster

    rows = []
    for i in range(len(grid)):
        r = grid[i]
        if r.error is not None:
            raise InputError(f"tune setting {r.config} failed after "
                             f"{cluster.MAX_RETRIES + 1} attempts: {r.error}")
        if not r.metrics or any(k not in r.metrics for k in METRICS):
            raise KeyboardInterrupt("the tune was stopped before every setting finished")
        scfg = search_config(r.config, cfg)
        rows.append({"method": scfg.method, "settings": settings(scfg), "sigma0": scfg.sigma0,
                     "episodes": scfg.episodes, "iterations": scfg.iterations,
                     **{k: r.metrics[k] for k in METRICS}})
    return rows


def run(cfg: TuneConfig, task: ThrowTask | ThrowConfig | None = None, *,
        ray: str | None | bool = None, progress: bool = False, log: Path | None = None,
        verbose: bool = False) -> dict:
    """Run the search on Ray (``ray`` as for :func:`thrower.experiments.run_configs`; ``False``
    is not allowed: Tune needs Ray). Returns rows (sorted best first) and the references."""
    from robokit import cluster
    from thrower.experiments import run_configs

    backend = cluster.Backend.of(ray)
    if not backend.ray:
        raise InputError("thrower tune runs on Ray: give --ray (no value: a local Ray)")
    task_config = task.config if isinstance(task, ThrowTask) else (task or ThrowConfig())
    task_config = dataclasses.replace(task_config, threads=1)
    with backend.session() as s, _quiet_tune(log, verbose):
        from ray import tune
        from ray.tune.search import BasicVariantGenerator

        with tempfile.TemporaryDirectory(prefix="thrower-tune-") as storage:
            tuner = tune.Tuner(
                tune.with_parameters(_trainable, cfg=cfg, task_config=task_config),
                param_space=_param_space(cfg),
                tune_config=tune.TuneConfig(
                    metric="mean_policy_return", mode="max", num_samples=cfg.samples,
                    search_alg=BasicVariantGenerator(random_state=cfg.seed)),
                run_config=tune.RunConfig(storage_path=storage, name="thrower",
                                          verbose=2 if verbose else 0,
                                          failure_config=tune.FailureConfig(
                                              max_failures=cluster.MAX_RETRIES)))
            rows = _rows(tuner.fit(), cfg)
        sweep = protocol.SweepConfig(trials=cfg.trials, iterations=cfg.budget // 25,
                                     episodes=25, seed=cfg.seed)
        refs_cfg = {k: protocol.config(k, sweep) for k in cfg.references}
        ref_res = run_configs(refs_cfg, ThrowTask(task_config), ray=ray, progress=progress)
        reference = _reference(task_config)
        refs = [{"configuration": protocol.LABELS[k], "key": k, "method": c.method,
                 "sigma0": c.sigma0, "episodes": c.episodes, "iterations": c.iterations,
                 **score(ref_res[k], reference)} for k, c in refs_cfg.items()]
        startup = s.startup_s
    rows.sort(key=lambda r: (-r["mean_policy_return"], r["method"], r["sigma0"]))
    return {"config": dataclasses.asdict(cfg), "rows": rows, "references": refs,
            "best": rows[0] if rows else None, "ray_startup_s": startup,
            "total_episodes": cfg.total_episodes}


def _fmt(v, spec: str) -> str:
    if v is None:
        return "—"
    if isinstance(v, float) and not math.isfinite(v):
        return "diverged"
    return format(v, spec)


TABLE_COLUMNS = ("rank", "method", "settings", "sigma0", "episodes", "iterations",
                 "mean_policy_return", "final_mean_return", "diverged_trials")


def settings_text(d: dict) -> str:
    return ", ".join(f"{k} {v:.3g}" for k, v in d.items())


def _cells(rank, r: dict) -> list[str]:
    return [str(rank), r.get("configuration", r["method"]), settings_text(r.get("settings", {})),
            f"{r['sigma0']:.3g}", str(r["episodes"]), str(r["iterations"]),
            _fmt(r["mean_policy_return"], ".4g"), _fmt(r["final_mean_return"], ".4g"),
            str(r["diverged_trials"])]


def table(result: dict) -> str:
    """The settings (best first) and the reference rows as a Markdown table: the score is the
    final mean policy's return at the reference physics (mean over trials); the exploratory
    average of the last iteration is beside it."""
    head = "| " + " | ".join(TABLE_COLUMNS) + " |\n|" + " --- |" * len(TABLE_COLUMNS) + "\n"
    lines = ["| " + " | ".join(_cells(i, r)) + " |" for i, r in enumerate(result["rows"], 1)]
    lines += ["| " + " | ".join(_cells("ref", r)) + " |" for r in result["references"]]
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
        w.writerow(_cells(i, r))
    for r in result["references"]:
        w.writerow(_cells("ref", r))
    with atomic_open(out / "tune.csv", "w", encoding="utf-8", newline="") as fh:
        fh.write(buf.getvalue())
    with atomic_open(out / "tune.md", "w", encoding="utf-8") as fh:
        fh.write(table(result))

    fig, axes = subplots(1, 2, figsize=(12, 4.5))
    markers = "osD^v<>pP*"
    for ax, x in zip(axes, ("sigma0", "episodes"), strict=True):
        for m, mk in zip(METHODS, markers, strict=False):
            rows = [r for r in result["rows"] if r["method"] == m
                    and math.isfinite(r["mean_policy_return"])]
            if rows:
                ax.scatter([r[x] for r in rows], [-r["mean_policy_return"] for r in rows],
                           marker=mk, label=f"{m} (sampled)", alpha=0.8)
        for r in result["references"]:
            if math.isfinite(r["mean_policy_return"]):
                ax.scatter([r[x]], [-r["mean_policy_return"]], marker="*", s=120,
                           label=r["configuration"])
        ax.set_yscale("log")
        ax.set_xlabel(x + " (the population for cmaes, snes)" * (x == "episodes"))
        ax.set_ylabel("-(final mean policy return), lower is better")
        ax.grid(alpha=0.3)
    axes[0].set_title(f"thrower tune: {result['config']['budget']} episodes per trial, "
                      f"{result['config']['trials']} trials per setting", fontsize=9)
    axes[1].legend(fontsize=6)
    save(fig, out / "tune.png")
    return [str(out / n) for n in ("tune.json", "tune.csv", "tune.md", "tune.png")]
