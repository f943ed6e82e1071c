"""How learning results are reported: the final mean policy at converged physics with a 95 %
interval over trials (the headline), the exploratory average beside it, curves and figures.

The headline of a configuration is the return of each trial's final mean policy (theta = mu,
no exploration noise) evaluated at the reference physics (:func:`evaluate_reference`), the
mean over trials with a Student-t 95 % interval (``scipy.stats.t``). The average return of the
last iteration's exploratory samples is reported beside it and labelled as such. The best
single episode (a maximum over many noisy samples) is kept in the summary for ``--from``, never
as a headline.
"""

from __future__ import annotations

import dataclasses
import json
from collections.abc import Mapping, Sequence
from pathlib import Path

import numpy as np
from scipy import stats

from robokit.atomic import atomic_path, os_reason
from robokit.errors import InputError
from robokit.plotting import save, subplots
from thrower.physics import REFERENCE_SUBSTEPS as _REFERENCE_SUBSTEPS
from thrower.search import SearchResult, adapts_sigma
from thrower.task import ThrowConfig, ThrowTask

#: the reference physics of the mean-policy headline: the task's ``physics='reference'``, MuJoCo's
#: RK4 at 32 substeps per 0.01 s control step in one simulation (RK4 at 32 and 64 substeps agree
#: to 2e-7 mm in the landing point and 1e-10 in the reward, tested)
REFERENCE_SUBSTEPS = _REFERENCE_SUBSTEPS
REFERENCE_PHYSICS = "reference"


def reference_task(task_config: ThrowConfig | None = None) -> ThrowTask:
    """The task at the reference physics (``physics='reference'``), with the other task
    settings of ``task_config``. The one place the headline's physics is chosen."""
    tc = dataclasses.replace(task_config or ThrowConfig(), physics=REFERENCE_PHYSICS,
                             substeps=None)
    return ThrowTask(tc)


def evaluate_reference(thetas: np.ndarray, task_config: ThrowConfig | None = None) -> np.ndarray:
    """Returns (B,) of the throws (B, n_weights) at the reference physics (-inf if unstable)."""
    return reference_task(task_config).rewards(np.atleast_2d(thetas))


def t_interval(x: np.ndarray, level: float = 0.95) -> tuple[float, list[float] | None, int]:
    """Mean of the finite values of x, its Student-t interval (None below two values) and n."""
    x = np.asarray(x, dtype=float)
    x = x[np.isfinite(x)]
    if x.size == 0:
        return float("nan"), None, 0
    mean = float(np.mean(x))
    if x.size < 2:
        return mean, None, 1
    lo, hi = stats.t.interval(level, x.size - 1, loc=mean, scale=stats.sem(x))
    if not np.isfinite(lo):  # every value equal: no spread
        lo = hi = mean
    return mean, [float(lo), float(hi)], int(x.size)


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
    return float(x) if x is not None and np.isfinite(x) else None


def mean_policy_returns(results: Mapping[str, SearchResult],
                        task_config: ThrowConfig | None = None) -> dict[str, np.ndarray]:
    """Every trial's final mean policy at the reference physics, per configuration, (trials,)
    with NaN where the trial diverged; one batched call for all of them."""
    live = {k: np.all(np.isfinite(r.final_mu), axis=1) for k, r in results.items()}
    thetas = [r.final_mu[live[k]] for k, r in results.items()]
    flat = np.concatenate(thetas) if thetas else np.zeros((0, 0))
    values = evaluate_reference(flat, task_config) if len(flat) else np.zeros(0)
    out, off = {}, 0
    for k, r in results.items():
        v = np.full(r.final_mu.shape[0], np.nan)
        n = int(live[k].sum())
        v[live[k]] = values[off : off + n]
        out[k], off = v, off + n
    return out


def summarize(results: Mapping[str, SearchResult],
              mean_policy: Mapping[str, np.ndarray] | None = None) -> dict:
    """Per configuration: the mean-policy headline (when ``mean_policy`` is given), the
    exploratory average of the last iteration, divergences and the best episode. Strict JSON:
    a value that does not exist is null, with ``why`` saying so."""
    out = {}
    for key, r in results.items():
        last = r.mean_return[:, -1]
        ex_mean, ex_ci, _ = t_interval(last)
        mean, _, _, _ = confidence_band(r.mean_return)
        s = {
            "name": r.name,
            "config": dataclasses.asdict(r.config),
            "adapts_exploration": adapts_sigma(r.config),
            "exploratory": {"return": _num(ex_mean), "ci95": ex_ci,
                            "note": "average return of the last iteration's exploratory "
                                    "samples, mean over trials"},
            "final_mean_return": _num(ex_mean),
            "final_ci95": ex_ci,
            "final_per_trial": [_num(x) for x in last],
            "final_sigma": _num(float(np.nanmean(r.sigma[:, -1]))) if np.isfinite(
                r.sigma[:, -1]).any() else None,
            "diverged_trials": int(np.sum(r.diverged_at >= 0)),
            "diverged_at": [int(x) for x in r.diverged_at],
            "initial_mean_return": _num(mean[0]),
            "best_return": _num(r.best_return),
            "best_theta": r.best_theta.tolist() if np.isfinite(r.best_return) else None,
        }
        why = []
        if mean_policy is not None:
            mp = mean_policy[key]
            mp_mean, mp_ci, n = t_interval(mp)
            s["mean_policy"] = {"return": _num(mp_mean), "ci95": mp_ci,
                                "physics": REFERENCE_PHYSICS, "trials": n,
                                "per_trial": [_num(x) for x in mp],
                                "final_mu": [x.tolist() if np.all(np.isfinite(x)) else None
                                             for x in r.final_mu]}
            if n == 0:
                why.append("mean_policy is null: every trial diverged")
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


def _g(x, spec: str = ".4g") -> str:
    return "—" if x is None else format(x, spec)


def _with_ci(d: dict) -> str:
    ci = d.get("ci95")
    return _g(d.get("return")) + (f" [{_g(ci[0])}, {_g(ci[1])}]" if ci else "")


def methods_table(configurations: dict, keys: Sequence[str] | None = None) -> str:
    """The comparison as a Markdown table, ranked by the final mean policy's return: mean
    policy at the reference physics with its 95 % interval, the exploratory average beside it,
    whether the configuration adapts its exploration, its step size, divergences."""
    from thrower.search import STEP_SIZE

    keys = [k for k in (keys or configurations) if k in configurations]
    score = {k: (configurations[k].get("mean_policy") or {}).get("return") for k in keys}
    keys.sort(key=lambda k: -score[k] if score[k] is not None else float("inf"))
    lines = ["| rank | configuration | final mean policy, reference physics [95% CI] | "
             "exploratory average, last iteration [95% CI] | adapts exploration | step size | "
             "final sigma (mean) | diverged |", "|" + " --- |" * 8]
    for i, k in enumerate(keys, 1):
        s = configurations[k]
        cfg = s["config"]
        step = STEP_SIZE.get(cfg["method"])
        lines.append(f"| {i} | {s['name']} | {_with_ci(s.get('mean_policy') or {})} | "
                     f"{_with_ci(s['exploratory'])} | {'yes' if s['adapts_exploration'] else 'no'}"
                     f" | {f'{step} {cfg[step]:g}' if step else 'none'} | "
                     f"{_g(s.get('final_sigma'), '.3g')} | {s['diverged_trials']} of "
                     f"{cfg['trials']} |")
    return "\n".join(lines) + "\n"


def best_of(summary: dict) -> dict:
    """The best episode over the configurations of a summary (null if none was finite): what
    ``--from`` replays, not a headline."""
    finite = {k: s for k, s in summary.items() if s["best_return"] is not None}
    if not finite:
        return {"configuration": None, "return": None, "theta": None,
                "why": "no configuration had an episode with a finite return"}
    key = max(finite, key=lambda k: finite[k]["best_return"])
    return {"configuration": key, "return": finite[key]["best_return"],
            "theta": finite[key]["best_theta"]}


def plot_curves(results: Mapping[str, SearchResult], keys: Sequence[str], path: Path,
                title: str) -> str:
    """Exploratory average return (mean over trials, 95 % band) against episodes per trial,
    linear and symlog; x marks a trial's divergence."""
    fig, axes = subplots(1, 2, figsize=(13, 4.8))
    for ax, scale in zip(axes, ("linear", "symlog"), strict=True):
        for key in keys:
            r = results[key]
            mean, lo, hi, _ = confidence_band(r.mean_return)
            ep = (np.arange(len(mean)) + 1) * r.config.episodes
            div = int(np.sum(r.diverged_at >= 0))
            label = r.name + (f" ({div} diverged)" if div else "")
            line, = ax.plot(ep, mean, lw=1.5, label=label)
            ax.fill_between(ep, lo, hi, color=line.get_color(), alpha=0.18)
            for t, d in enumerate(r.diverged_at):
                if d >= 0:
                    ax.plot((d + 1) * r.config.episodes,
                            np.nanmin(r.mean_return[t, : max(d, 1)]), "x",
                            color=line.get_color(), ms=7)
        ax.set_yscale(scale, **({"linthresh": 10.0} if scale == "symlog" else {}))
        ax.set_xlabel("episodes per trial")
        ax.set_ylabel("exploratory average return (mean over trials, 95% CI)")
        ax.grid(alpha=0.3)
        ax.set_title(f"{title} [{scale}]", fontsize=9)
    axes[1].legend(fontsize=6.5, loc="lower right")
    return save(fig, path)


CURVES = "curves.npz"
CURVE_ARRAYS = ("mean_return", "mu", "sigma", "diverged_at")


def save_curves(results: Mapping[str, SearchResult], path: Path) -> None:
    """``KEY__mean_return``, ``KEY__mu``, ``KEY__sigma``, ``KEY__diverged_at`` per configuration."""
    arrays = {f"{key}__{name}": getattr(r, name) for key, r in results.items()
              for name in CURVE_ARRAYS}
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
