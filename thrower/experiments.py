"""The homework's experiments (5.3b-e) and the method comparison: run, summarize, plot."""

from __future__ import annotations

import time
from pathlib import Path

import numpy as np
from scipy import stats

from robokit.atomic import atomic_path, write_json
from robokit.plotting import save, subplots
from thrower.search import SearchConfig, run_many
from thrower.task import ThrowTask


def homework_configs(trials: int = 10, iterations: int = 100, episodes: int = 25,
                     seed: int = 0) -> dict[str, SearchConfig]:
    """5.3b-e: the five configurations of the sweep (the same seed for all: common random
    numbers for the first iteration)."""
    kw = dict(trials=trials, iterations=iterations, episodes=episodes, seed=seed, sigma0=10.0)
    return {
        "b_alpha0.1_nobaseline": SearchConfig(alpha=0.1, baseline="none", **kw),
        "c_alpha0.1_baseline": SearchConfig(alpha=0.1, baseline="mean", **kw),
        "d_alpha0.2_baseline": SearchConfig(alpha=0.2, baseline="mean", **kw),
        "d_alpha0.4_baseline": SearchConfig(alpha=0.4, baseline="mean", **kw),
        "e_alpha0.4_learned_sigma": SearchConfig(alpha=0.4, baseline="mean", learn_sigma=True,
                                                 sigma_min=1.0, **kw),
    }


def compare_configs(trials: int = 10, iterations: int = 100, episodes: int = 25,
                    seed: int = 0) -> dict[str, SearchConfig]:
    kw = dict(trials=trials, iterations=iterations, episodes=episodes, seed=seed, sigma0=10.0)
    return {  # e' first: it completes the 5.3e figure
        "e_alpha0.4_learned_sigma_slow": SearchConfig(alpha=0.4, baseline="mean",
                                                      learn_sigma=True, alpha_sigma=0.01,
                                                      sigma_min=1.0, **kw),
        "pg_alpha0.4_optimal_baseline": SearchConfig(alpha=0.4, baseline="optimal", **kw),
        "natural_alpha0.004": SearchConfig(method="natural", alpha=0.004, baseline="mean", **kw),
        "reps_eps1": SearchConfig(method="reps", epsilon=1.0, sigma_min=0.1, **kw),
        "cmaes": SearchConfig(method="cmaes", **kw),
    }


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


def summarize(results: dict[str, dict]) -> dict:
    out = {}
    for key, r in results.items():
        mean, lo, hi, n = confidence_band(r["mean_return"])
        last = r["mean_return"][:, -1]
        out[key] = {
            "name": r["name"],
            "config": r["config"],
            "final_mean_return": float(mean[-1]) if np.isfinite(mean[-1]) else None,
            "final_ci95": [float(lo[-1]), float(hi[-1])] if np.isfinite(lo[-1]) else None,
            "final_per_trial": [float(x) if np.isfinite(x) else None for x in last],
            "diverged_trials": int(np.sum(r["diverged_at"] >= 0)),
            "diverged_at": [int(x) for x in r["diverged_at"]],
            "initial_mean_return": float(mean[0]),
            "best_return": r["best_return"],
            "best_theta": r["best_theta"].tolist(),
        }
    return out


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


def save_curves(results: dict[str, dict], path: Path) -> None:
    arrays = {}
    for key, r in results.items():
        arrays[f"{key}__mean_return"] = r["mean_return"]
        arrays[f"{key}__mu"] = r["mu"]
        arrays[f"{key}__sigma"] = r["sigma"]
        arrays[f"{key}__diverged_at"] = r["diverged_at"]
    with atomic_path(path) as tmp, open(tmp, "wb") as fh:
        np.savez_compressed(fh, **arrays)


def homework(out: Path, task: ThrowTask | None = None, *, trials=10, iterations=100, episodes=25,
             seed=0, compare=True, progress=False) -> dict:
    """Run 5.3b-e (and the comparison), write curves.npz, summary.json and figures to ``out``."""
    out = Path(out)
    task = task or ThrowTask()
    hw = homework_configs(trials, iterations, episodes, seed)
    cmp = compare_configs(trials, iterations, episodes, seed) if compare else {}
    t0 = time.perf_counter()
    res_hw = run_many(list(hw.values()), task.rewards, task.dmp.n_weights, progress=progress)
    t_hw = time.perf_counter() - t0
    results = dict(zip(hw, res_hw, strict=True))
    t_cmp = 0.0
    if cmp:
        t0 = time.perf_counter()
        res_cmp = run_many(list(cmp.values()), task.rewards, task.dmp.n_weights, progress=progress)
        t_cmp = time.perf_counter() - t0
        results.update(zip(cmp, res_cmp, strict=True))
    figures = [plot_curves(results, [k for k in keys if k in results], out / name, title)
               for name, (keys, title) in FIGURES.items()]
    if cmp:
        figures.append(plot_curves(results, ["c_alpha0.1_baseline", "d_alpha0.4_baseline",
                                              "e_alpha0.4_learned_sigma", *cmp], out /
                                   "compare_methods.png", "all methods"))
    save_curves(results, out / "curves.npz")
    summary = summarize(results)
    best_key = max(summary, key=lambda k: summary[k]["best_return"])
    doc = {
        "protocol": {"trials": trials, "iterations": iterations, "episodes": episodes,
                     "seed": seed, "sigma0": 10.0, "mu0": 0.0},
        "task": {"substeps": task.config.substeps, "gravity_compensation":
                 task.config.gravity_compensation, "kp": task.config.kp},
        "timing_s": {"homework_sweep": t_hw, "comparison": t_cmp,
                     "rollouts_homework": int(sum(c.trials * c.iterations * c.episodes
                                                  for c in hw.values()))},
        "note": "homework_sweep: the five configurations of 5.3b-e; comparison: learned sigma "
                "with alpha_sigma 0.01, baselines, natural gradient, REPS, CMA-ES",
        "configurations": summary,
        "best": {"configuration": best_key, "return": summary[best_key]["best_return"],
                 "theta": summary[best_key]["best_theta"]},
        "figures": figures,
    }
    write_json(out / "summary.json", doc)
    write_json(out / "best_theta.json", {"theta": doc["best"]["theta"],
                                          "return": doc["best"]["return"],
                                          "configuration": best_key})
    return doc
