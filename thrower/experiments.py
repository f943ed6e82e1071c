"""The homework's experiments (5.3b-e) and the method comparison: run, summarize, plot.

Every sweep runs either here (all configurations side by side, one batched ``ThrowTask`` call
per iteration) or on Ray (``ray`` not ``False``: one task per trial of each configuration, each
with its own batched ``ThrowTask`` on one thread). A trial draws from its own
``SeedSequence`` whatever runs beside it and the rollouts are bit-identical for any batch split
and thread count, so both give the same numbers bit for bit.
"""

from __future__ import annotations

import contextlib
import dataclasses
import json
import time
from collections.abc import Iterator, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from scipy import stats

from robokit.atomic import atomic_path, os_reason, write_json
from robokit.config import option
from robokit.errors import InputError
from robokit.plotting import save, subplots
from thrower.search import SearchConfig, merge_trials, run_many, run_trials
from thrower.task import ThrowConfig, ThrowTask

#: ``ray`` argument meaning "run here, without Ray"
LOCAL = False


@dataclass(frozen=True)
class SweepConfig:
    """The protocol shared by every configuration of a sweep."""

    trials: int = option(10, help="independent trials per configuration")
    iterations: int = option(100, help="iterations per trial")
    episodes: int = option(25, help="episodes (rollouts) per iteration")
    seed: int = option(0, help="master seed (>= 0); trial i of every configuration uses "
                               "SeedSequence(seed).spawn(trials)[i] (common random numbers)")

    def __post_init__(self):
        SearchConfig(trials=self.trials, iterations=self.iterations, episodes=self.episodes,
                     seed=self.seed)  # the same checks and messages

    def search(self, **kw) -> SearchConfig:
        """A search configuration with this protocol (and sigma0 10, the homework's)."""
        return SearchConfig(trials=self.trials, iterations=self.iterations,
                            episodes=self.episodes, seed=self.seed, **{"sigma0": 10.0, **kw})

    @property
    def budget(self) -> int:
        """Episodes per trial."""
        return self.iterations * self.episodes


def homework_configs(sweep: SweepConfig | None = None) -> dict[str, SearchConfig]:
    """5.3b-e: the five configurations of the sweep (the same seed for all: common random
    numbers for the first iteration)."""
    s = sweep or SweepConfig()
    return {
        "b_alpha0.1_nobaseline": s.search(alpha=0.1, baseline="none"),
        "c_alpha0.1_baseline": s.search(alpha=0.1, baseline="mean"),
        "d_alpha0.2_baseline": s.search(alpha=0.2, baseline="mean"),
        "d_alpha0.4_baseline": s.search(alpha=0.4, baseline="mean"),
        "e_alpha0.4_learned_sigma": s.search(alpha=0.4, baseline="mean", learn_sigma=True,
                                             sigma_min=1.0),
    }


def compare_configs(sweep: SweepConfig | None = None) -> dict[str, SearchConfig]:
    """The comparison: learned sigma with its own step, the optimal baseline, the natural
    gradient, REPS and CMA-ES."""
    s = sweep or SweepConfig()
    return {  # e' first: it completes the 5.3e figure
        "e_alpha0.4_learned_sigma_slow": s.search(alpha=0.4, baseline="mean", learn_sigma=True,
                                                  alpha_sigma=0.01, sigma_min=1.0),
        "pg_alpha0.4_optimal_baseline": s.search(alpha=0.4, baseline="optimal"),
        "natural_alpha0.004": s.search(method="natural", alpha=0.004, baseline="mean"),
        "reps_eps1": s.search(method="reps", epsilon=1.0, sigma_min=0.1),
        "cmaes": s.search(method="cmaes"),
    }


# ---------------------------------------------------------------------------- running
_TASKS: dict[str, ThrowTask] = {}


def _worker_task(task_config: ThrowConfig) -> ThrowTask:
    """One compiled task per worker process and configuration (workers run many trials)."""
    key = repr(task_config)
    if key not in _TASKS:
        _TASKS.clear()
        _TASKS[key] = ThrowTask(task_config)
    return _TASKS[key]


def _ray_trial(unit: tuple[SearchConfig, int, ThrowConfig]) -> dict:
    """One Ray task: trial ``t`` of configuration ``cfg`` on its own batched ThrowTask."""
    cfg, t, task_config = unit
    task = _worker_task(task_config)
    return run_trials([(cfg, [t])], task.rewards, task.n_weights)[0]


def run_configs(configs: Mapping[str, SearchConfig], task: ThrowTask | ThrowConfig | None = None,
                *, ray: str | None | bool = LOCAL, progress: bool = False) -> dict[str, dict]:
    """Run every configuration; one :func:`thrower.search.merge_trials` result per key.

    ``ray``: ``False`` runs here; ``None`` uses a local Ray (or the running session, or
    ``RAY_ADDRESS``); a string joins that cluster. Results are the same bit for bit."""
    if ray is LOCAL:
        task = task if isinstance(task, ThrowTask) else ThrowTask(task)
        res = run_many(list(configs.values()), task.rewards, task.n_weights, progress=progress)
        return dict(zip(configs, res, strict=True))
    from robokit import cluster

    task_config = task.config if isinstance(task, ThrowTask) else (task or ThrowConfig())
    task_config = dataclasses.replace(task_config, threads=1)  # one CPU per task
    units = [(key, cfg, t) for key, cfg in configs.items() for t in range(cfg.trials)]
    failed = None
    with cluster.session(None if ray is True else ray):
        try:
            parts = cluster.map_ordered(
                _ray_trial, [(cfg, t, task_config) for _, cfg, t in units], num_cpus=1,
                desc="trials", progress=progress,
                name=lambda u: f"configuration {u[0].name!r} trial {u[1]}")
        except cluster.TaskFailed as exc:
            failed, parts = exc, exc.results
    out = {}
    for key, cfg in configs.items():
        mine = [p for (k, _, _), p in zip(units, parts, strict=True) if k == key]
        if all(p is not None for p in mine):  # a configuration is kept when all its trials are
            out[key] = merge_trials(cfg, mine)
    if failed is not None:
        raise SweepFailed(str(failed), out, [name for _, name, _ in failed.failed])
    return out


class SweepFailed(InputError):
    """Trials of a sweep failed on Ray after every retry. ``results``: the configurations whose
    trials all finished (kept); ``failed``: the failed configuration and trial names."""

    def __init__(self, message: str, results: dict[str, dict], failed: list[str]):
        super().__init__(message)
        self.results = results
        self.failed = failed
        self.doc: dict | None = None  # the summary written for what finished (homework)


def _warm(_: int, task_config: ThrowConfig | None = None) -> None:
    """Warm-up task: import MuJoCo and compile the task in a worker process."""
    _worker_task(dataclasses.replace(task_config or ThrowConfig(), threads=1))


@contextlib.contextmanager
def backend(ray: str | None | bool = LOCAL,
            task: ThrowTask | ThrowConfig | None = None) -> Iterator[float | None]:
    """Hold one Ray session (if ``ray`` is not ``False``) for several sweeps; yields its
    start-up time in seconds (None when running here), reported apart from the sweeps: Ray's
    start and every worker process importing MuJoCo and compiling the task."""
    if ray is LOCAL:
        yield None
        return
    import functools

    from robokit import cluster

    tc = task.config if isinstance(task, ThrowTask) else task
    with cluster.session(None if ray is True else ray,
                         warm=functools.partial(_warm, task_config=tc)) as s:
        yield s.startup_s


# ---------------------------------------------------------------------------- summaries
def confidence_band(mean_return: np.ndarray, level: float = 0.95):
    """Mean over trials and a Student-t interval per iteration; trials that diverged are left
    out from their divergence on. Returns mean, lo, hi, n (live trials)."""
    n = np.sum(np.isfinite(mean_return), axis=0)
    with np.errstate(invalid="ignore", divide="ignore"):
        mean = np.where(n > 0, np.nansum(mean_return, axis=0) / np.maximum(n, 1), np.nan)
        dev = np.where(np.isfinite(mean_return), mean_return - mean, 0.0)
        sd = np.sqrt(np.sum(dev**2, axis=0) / np.maximum(n - 1, 1))
        half = stats.t.ppf(0.5 + level / 2, np.maximum(n - 1, 1)) * sd / np.sqrt(np.maximum(n, 1))
    half = np.where(n > 1, half, np.nan)
    return mean, mean - half, mean + half, n


def _num(x) -> float | None:
    return float(x) if np.isfinite(x) else None


def summarize(results: dict[str, dict]) -> dict:
    """Per configuration: final mean return and 95% CI, divergences, the best episode.
    Strict JSON: a value that does not exist is null, with ``why`` saying so."""
    out = {}
    for key, r in results.items():
        mean, lo, hi, n = confidence_band(r["mean_return"])
        last = r["mean_return"][:, -1]
        s = {
            "name": r["name"],
            "config": r["config"],
            "final_mean_return": _num(mean[-1]),
            "final_ci95": [float(lo[-1]), float(hi[-1])] if np.isfinite(lo[-1]) else None,
            "final_per_trial": [_num(x) for x in last],
            "diverged_trials": int(np.sum(r["diverged_at"] >= 0)),
            "diverged_at": [int(x) for x in r["diverged_at"]],
            "initial_mean_return": _num(mean[0]),
            "best_return": _num(r["best_return"]),
            "best_theta": r["best_theta"].tolist() if np.isfinite(r["best_return"]) else None,
        }
        why = []
        if s["final_mean_return"] is None:
            why.append("final_mean_return is null: every trial diverged before the last iteration")
        elif s["final_ci95"] is None:
            why.append("final_ci95 is null: fewer than two trials reached the last iteration")
        if s["best_return"] is None:
            why.append("best_return is null: no episode had a finite return")
        if why:
            s["why"] = "; ".join(why)
        out[key] = s
    return out


def best_of(summary: dict) -> dict:
    """The best episode over the configurations of a summary (null if none was finite)."""
    finite = {k: s for k, s in summary.items() if s["best_return"] is not None}
    if not finite:
        return {"configuration": None, "return": None, "theta": None,
                "why": "no configuration had an episode with a finite return"}
    key = max(finite, key=lambda k: finite[k]["best_return"])
    return {"configuration": key, "return": finite[key]["best_return"],
            "theta": finite[key]["best_theta"]}


def plot_curves(results: dict[str, dict], keys: list[str], path: Path, title: str) -> str:
    fig, axes = subplots(1, 2, figsize=(13, 4.5))
    for ax, scale in zip(axes, ("linear", "symlog"), strict=True):
        for key in keys:
            r = results[key]
            mean, lo, hi, n = confidence_band(r["mean_return"])
            it = np.arange(len(mean))
            div = int(np.sum(r["diverged_at"] >= 0))
            label = r["name"] + (f" ({div} diverged)" if div else "")
            line, = ax.plot(it, mean, lw=1.6, label=label)
            ax.fill_between(it, lo, hi, color=line.get_color(), alpha=0.2)
            for t, d in enumerate(r["diverged_at"]):
                if d >= 0:
                    ax.plot(d, np.nanmin(r["mean_return"][t, : max(d, 1)]), "x",
                            color=line.get_color(), ms=7)
        ax.set_yscale(scale, **({"linthresh": 10.0} if scale == "symlog" else {}))
        ax.set_xlabel("iteration")
        ax.set_ylabel("average return (mean over trials, 95% CI)")
        ax.grid(alpha=0.3)
        ax.set_title(f"{title} [{scale}]", fontsize=9)
    axes[1].legend(fontsize=7, loc="lower right")
    return save(fig, path)


FIGURES = {
    "b_no_baseline.png": (["b_alpha0.1_nobaseline"], "5.3b alpha 0.1, no baseline"),
    "c_baseline.png": (["b_alpha0.1_nobaseline", "c_alpha0.1_baseline"],
                       "5.3c alpha 0.1 with and without baseline"),
    "d_learning_rates.png": (["c_alpha0.1_baseline", "d_alpha0.2_baseline",
                              "d_alpha0.4_baseline"], "5.3d learning rates, with baseline"),
    "e_learned_sigma.png": (["d_alpha0.4_baseline", "e_alpha0.4_learned_sigma",
                             "e_alpha0.4_learned_sigma_slow"],
                            "5.3e learned sigma vs fixed sigma, alpha 0.4"),
}
COMPARE_FIGURE = "compare_methods.png"
CURVES = "curves.npz"
CURVE_ARRAYS = ("mean_return", "mu", "sigma", "diverged_at")


def save_curves(results: dict[str, dict], path: Path) -> None:
    """``KEY__mean_return``, ``KEY__mu``, ``KEY__sigma``, ``KEY__diverged_at`` per configuration."""
    arrays = {f"{key}__{name}": r[name] for key, r in results.items() for name in CURVE_ARRAYS}
    with atomic_path(path) as tmp, open(tmp, "wb") as fh:
        np.savez_compressed(fh, **arrays)


def load_curves(path: Path) -> dict[str, dict[str, np.ndarray]]:
    """What :func:`save_curves` wrote: {configuration: {array name: array}}."""
    path = Path(path)
    if not path.is_file():
        raise InputError(f"{path}: no such file (a curves.npz of `thrower train` or `homework`)")
    try:
        with np.load(path) as z:
            out: dict[str, dict[str, np.ndarray]] = {}
            for name in z.files:
                key, sep, arr = name.rpartition("__")
                if not sep or arr not in CURVE_ARRAYS:
                    raise InputError(f"{path}: unexpected array {name!r}; not a thrower curves file")
                out.setdefault(key, {})[arr] = z[name]
    except (OSError, ValueError) as exc:
        raise InputError(f"{path}: not a thrower curves file ({exc})") from None
    return out


def load_theta(path: Path, n_weights: int = 10) -> np.ndarray:
    """The weights in a ``best_theta.json``, or in the one of a run folder."""
    path = Path(path)
    if path.is_dir():
        path = path / "best_theta.json"
    if not path.is_file():
        raise InputError(f"{path}: no such file (a best_theta.json, or a run folder with one)")
    try:
        raw = json.loads(path.read_text(encoding="utf-8"))["theta"]
    except OSError as exc:
        raise InputError(f"cannot read {path}: {os_reason(exc)}") from None
    except (KeyError, ValueError, TypeError, UnicodeDecodeError) as exc:
        raise InputError(f"{path}: not a theta file ({type(exc).__name__})") from None
    if raw is None:
        raise InputError(f"{path}: holds no best throw (every trial of that run diverged)")
    try:
        theta = np.asarray(raw, dtype=float)
    except (ValueError, TypeError):
        raise InputError(f"{path}: theta must be {n_weights} finite numbers") from None
    if theta.shape != (n_weights,) or not np.all(np.isfinite(theta)):
        raise InputError(f"{path}: theta must be {n_weights} finite numbers, got shape "
                         f"{theta.shape}")
    return theta


def iteration_thetas(run: Path, iterations: Sequence[int]) -> tuple[list[np.ndarray], list[str]]:
    """The mean throw (mu of trial 0) at these iterations of a run folder's best configuration
    (the summary's, else the first), with labels; iterations where it diverged are skipped."""
    run = Path(run)
    if not run.is_dir():
        raise InputError(f"{run}: not a run folder (`thrower train` or `homework` output)")
    curves = load_curves(run / CURVES)
    key = sorted(curves)[0]
    summary_path = run / "summary.json"
    if summary_path.is_file():
        try:
            best = json.loads(summary_path.read_text(encoding="utf-8")).get("best", {})
        except ValueError:
            best = {}
        if isinstance(best, dict) and best.get("configuration") in curves:
            key = best["configuration"]
    mu = curves[key]["mu"]  # (trials, iterations + 1, n_weights)
    thetas, labels = [], []
    for it in iterations:
        if not 0 <= it < mu.shape[1]:
            raise InputError(f"iteration {it} outside 0..{mu.shape[1] - 1}")
        th = mu[0, it]
        if np.all(np.isfinite(th)):
            thetas.append(th)
            labels.append(f"{key}: mean throw at iteration {it} (trial 0)")
    return thetas, labels


# ---------------------------------------------------------------------------- commands
def _figures(results: dict[str, dict], out: Path) -> list[str]:
    names = []
    for name, (keys, title) in FIGURES.items():
        have = [k for k in keys if k in results]
        if have:
            plot_curves(results, have, out / name, title)
            names.append(name)
    cmp_keys = [k for k in ("c_alpha0.1_baseline", "d_alpha0.4_baseline",
                            "e_alpha0.4_learned_sigma", *compare_configs()) if k in results]
    if any(k in results for k in compare_configs()):
        plot_curves(results, cmp_keys, out / COMPARE_FIGURE, "all methods")
        names.append(COMPARE_FIGURE)
    return names


def homework(out: Path, task: ThrowTask | ThrowConfig | None = None,
             sweep: SweepConfig | None = None, *, parts: Sequence[str] = ("homework", "compare"),
             ray: str | None | bool = LOCAL, progress: bool = False) -> dict:
    """Run 5.3b-e (``"homework"``) and/or the comparison (``"compare"``); write curves.npz,
    summary.json, best_theta.json and the figures into the folder ``out``."""
    out = Path(out)
    sweep = sweep or SweepConfig()
    unknown = set(parts) - {"homework", "compare"}
    if unknown or not parts:
        raise InputError(f"parts must be some of 'homework', 'compare', got {list(parts)}")
    if not isinstance(task, ThrowTask):
        task = ThrowTask(task)
    groups = {"homework": homework_configs(sweep), "compare": compare_configs(sweep)}
    timing: dict[str, Any] = {}
    results: dict[str, dict] = {}
    failure: SweepFailed | None = None
    with backend(ray, task) as startup:
        if startup is not None:
            timing["ray_startup"] = startup
        for part in ("homework", "compare"):
            if part in parts:
                t0 = time.perf_counter()
                try:
                    results.update(run_configs(groups[part], task, ray=ray, progress=progress))
                except SweepFailed as exc:  # keep what finished; the rest is named below
                    results.update(exc.results)
                    failure = exc if failure is None else SweepFailed(
                        f"{failure}; {exc}", results, failure.failed + exc.failed)
                timing[f"{part}_sweep"] = time.perf_counter() - t0
                timing[f"rollouts_{part}"] = int(sum(c.trials * c.iterations * c.episodes
                                                     for c in groups[part].values()))
    figures = _figures(results, out)
    save_curves(results, out / CURVES)
    summary = summarize(results)
    doc = {
        "protocol": {**dataclasses.asdict(sweep), "sigma0": 10.0, "mu0": 0.0},
        "task": {"substeps": task.params.substeps, "timestep": task.params.timestep,
                 "gravity_compensation": task.params.gravity_compensation,
                 "kp": task.params.kp, "kd": task.params.kd, "measure": task.config.measure},
        "backend": "local" if ray is LOCAL else "ray",
        "timing_s": timing,
        "note": "homework_sweep: the five configurations of 5.3b-e; compare_sweep: learned "
                "sigma with alpha_sigma 0.01, baselines, natural gradient, REPS, CMA-ES; on Ray "
                "the start-up (ray_startup) is not part of the sweeps' times",
        "configurations": summary,
        "best": best_of(summary),
        "figures": figures,
    }
    if failure is not None:
        doc["failed"] = {"trials": failure.failed, "why": str(failure),
                         "note": "configurations with a failed trial are left out; the others "
                                 "are complete"}
    write_json(out / "summary.json", doc)
    write_json(out / "best_theta.json", {"theta": doc["best"]["theta"],
                                          "return": doc["best"]["return"],
                                          "configuration": doc["best"]["configuration"],
                                          **({"why": doc["best"]["why"]} if "why" in doc["best"]
                                             else {})})
    if failure is not None:
        failure.results = results
        failure.doc = doc
        raise failure
    return doc


def train(out: Path, cfg: SearchConfig, task: ThrowTask | ThrowConfig | None = None, *,
          ray: str | None | bool = LOCAL, progress: bool = False) -> dict:
    """One configuration (all its trials): curves.npz, curve.png, summary.json, best_theta.json
    into the folder ``out``; returns the summary."""
    out = Path(out)
    with backend(ray, task) as startup:
        t0 = time.perf_counter()
        results = run_configs({"run": cfg}, task, ray=ray, progress=progress)
        seconds = time.perf_counter() - t0
    save_curves(results, out / CURVES)
    plot_curves(results, ["run"], out / "curve.png", cfg.name)
    summary = summarize(results)["run"]
    summary.update(seconds=seconds, figure="curve.png", backend="local" if ray is LOCAL else "ray")
    if startup is not None:
        summary["ray_startup_s"] = startup
    best = best_of({"run": summary})
    summary["best"] = best
    write_json(out / "summary.json", summary)
    write_json(out / "best_theta.json", {"theta": best["theta"], "return": best["return"],
                                          **({"why": best["why"]} if "why" in best else {})})
    return summary
