"""The homework's experiments (5.3b-e) and the method comparison: run, summarize, plot.

Every sweep runs either here (all configurations side by side, one batched ``ThrowTask`` call
per iteration) or on Ray (``ray`` not :data:`LOCAL`: one task per trial of each configuration,
each with its own batched ``ThrowTask`` on one thread). A trial draws from its own
``SeedSequence`` whatever runs beside it and the rollouts are bit-identical for any batch split
and thread count, so both give the same numbers bit for bit. The configurations come from one
table, :mod:`thrower.protocol`; the reporting (mean policy at the reference physics, intervals,
figures) from :mod:`thrower.summary`.
"""

from __future__ import annotations

import contextlib
import dataclasses
import time
from collections.abc import Iterator, Mapping, Sequence
from pathlib import Path
from typing import Any

from robokit.atomic import atomic_open, write_json
from robokit.errors import InputError
from thrower import protocol
from thrower.protocol import COMPARE_FIGURE, FIGURES, SweepConfig
from thrower.search import SearchConfig, SearchResult, merge_trials, run_many, run_trials
from thrower.summary import (  # noqa: F401  (the public names of the experiments)
    CURVE_ARRAYS,
    CURVES,
    REFERENCE_PHYSICS,
    REFERENCE_SUBSTEPS,
    best_of,
    confidence_band,
    evaluate_reference,
    iteration_thetas,
    load_curves,
    load_theta,
    mean_policy_returns,
    methods_table,
    plot_curves,
    reference_task,
    save_curves,
    summarize,
)
from thrower.task import ThrowConfig, ThrowTask

#: ``ray`` argument meaning "run here, without Ray"; ``None``: a local Ray (or the running
#: session, or ``RAY_ADDRESS``); a string: join the Ray cluster at that address
LOCAL = False


def homework_configs(sweep: SweepConfig | None = None) -> dict[str, SearchConfig]:
    """5.3b-e (:data:`thrower.protocol.HOMEWORK`) with the sweep's protocol."""
    return protocol.configs("homework", sweep)


def compare_configs(sweep: SweepConfig | None = None) -> dict[str, SearchConfig]:
    """The method comparison (:data:`thrower.protocol.COMPARE`) with the sweep's protocol."""
    return protocol.configs("compare", sweep)


# ---------------------------------------------------------------------------- running
_TASKS: dict[str, ThrowTask] = {}


def worker_task(task_config: ThrowConfig) -> ThrowTask:
    """One compiled task per worker process and configuration (workers run many trials)."""
    key = repr(task_config)
    if key not in _TASKS:
        _TASKS.clear()
        _TASKS[key] = ThrowTask(task_config)
    return _TASKS[key]




def _ray_trial(unit: tuple[SearchConfig, int, ThrowConfig]):
    """One Ray task: trial ``t`` of configuration ``cfg`` on its own batched ThrowTask."""
    cfg, t, task_config = unit
    task = worker_task(task_config)
    return run_trials([(cfg, [t])], task.rewards, task.n_weights)[0]


def _local(ray) -> bool:
    """Whether ``ray`` (False, None, True, an address or a :class:`robokit.cluster.Backend`)
    means "run here"."""
    from robokit import cluster

    return not cluster.Backend.of(ray).ray


def _map_trials(units: list[tuple[SearchConfig, int, ThrowConfig]], ray, progress: bool
                ) -> tuple[list, Exception | None]:
    """The one place that maps trials onto Ray, through :class:`robokit.cluster.Backend`:
    (results in order, None where a trial failed; the failure)."""
    from robokit import cluster

    try:
        return cluster.Backend.of(ray).map(
            _ray_trial, units, num_cpus=1, desc="trials", progress=progress,
            name=lambda u: f"configuration {u[0].name!r} trial {u[1]}"), None
    except cluster.TaskFailed as exc:
        return exc.results, exc


def run_configs(configs: Mapping[str, SearchConfig], task: ThrowTask | ThrowConfig | None = None,
                *, ray: str | None | bool = LOCAL, progress: bool = False
                ) -> dict[str, SearchResult]:
    """Run every configuration; one :class:`thrower.search.SearchResult` per key.

    ``ray``: :data:`LOCAL` runs here; ``None`` uses a local Ray (or the running session, or
    ``RAY_ADDRESS``); a string joins that cluster. Results are the same bit for bit."""
    if _local(ray):
        task = task if isinstance(task, ThrowTask) else ThrowTask(task)
        res = run_many(list(configs.values()), task.rewards, task.n_weights, progress=progress)
        return dict(zip(configs, res, strict=True))
    task_config = task.config if isinstance(task, ThrowTask) else (task or ThrowConfig())
    task_config = dataclasses.replace(task_config, threads=1)  # one CPU per task
    keys = [key for key, cfg in configs.items() for _ in range(cfg.trials)]
    units = [(cfg, t, task_config) for cfg in configs.values() for t in range(cfg.trials)]
    parts, failed = _map_trials(units, ray, progress)
    out = {}
    for key, cfg in configs.items():
        mine = [p for k, p in zip(keys, parts, strict=True) if k == key]
        if all(p is not None for p in mine):  # a configuration is kept when all its trials are
            out[key] = merge_trials(cfg, mine)
    if failed is not None:
        raise SweepFailed(str(failed), out, [name for _, name, _ in failed.failed])
    return out


class SweepFailed(InputError):
    """Trials of a sweep failed on Ray after every retry. ``results``: the configurations whose
    trials all finished (kept); ``failed``: the failed configuration and trial names."""

    def __init__(self, message: str, results: dict[str, SearchResult], failed: list[str]):
        super().__init__(message)
        self.results = results
        self.failed = failed
        self.doc: dict | None = None  # the summary written for what finished (homework)


def _warm(_: int, task_config: ThrowConfig | None = None) -> None:
    """Warm-up task: import MuJoCo and compile the task in a worker process."""
    worker_task(dataclasses.replace(task_config or ThrowConfig(), threads=1))


@contextlib.contextmanager
def backend(ray: str | None | bool = LOCAL,
            task: ThrowTask | ThrowConfig | None = None) -> Iterator[float | None]:
    """Hold one Ray session (if ``ray`` is not :data:`LOCAL`) for several sweeps; yields its
    start-up time in seconds (None when running here), reported apart from the sweeps: Ray's
    start and every worker process importing MuJoCo and compiling the task."""
    if _local(ray):
        yield None
        return
    import functools

    from robokit import cluster

    tc = task.config if isinstance(task, ThrowTask) else task
    with cluster.Backend.of(ray).session(warm=functools.partial(_warm, task_config=tc)) as s:
        yield s.startup_s


# ---------------------------------------------------------------------------- commands
def _figures(results: Mapping[str, SearchResult], out: Path) -> list[str]:
    names = []
    for name, (keys, title) in FIGURES.items():
        have = [k for k in keys if k in results]
        if have and (name != "f_natural_gradient.png" or "natural_learned_sigma" in results):
            plot_curves(results, have, out / name, title)
            names.append(name)
    if any(k in results for k in protocol.COMPARE if k not in protocol.HOMEWORK):
        keys = [k for k in protocol.COMPARE_CURVES if k in results]
        plot_curves(results, keys, out / COMPARE_FIGURE,
                    "the episodic policy-search family at 2,500 episodes per trial"
                    if all(results[k].config.budget == 2500 for k in keys) else "all methods")
        names.append(COMPARE_FIGURE)
    return names


def _run_parts(parts: Sequence[str], sweep: SweepConfig, task: ThrowTask, ray, progress
               ) -> tuple[dict[str, SearchResult], dict[str, Any], SweepFailed | None]:
    """Run the parts' sweeps in one backend; keep what finished when trials fail."""
    timing: dict[str, Any] = {}
    results: dict[str, SearchResult] = {}
    failure: SweepFailed | None = None
    with backend(ray, task) as startup:
        if startup is not None:
            timing["ray_startup"] = startup
        for part in ("homework", "compare"):
            if part not in parts:
                continue
            group = {k: c for k, c in protocol.configs(part, sweep).items()
                     if k not in results}  # a configuration of both tables runs once
            t0 = time.perf_counter()
            try:
                results.update(run_configs(group, task, ray=ray, progress=progress))
            except SweepFailed as exc:  # keep what finished; the rest is named below
                results.update(exc.results)
                failure = exc if failure is None else SweepFailed(
                    f"{failure}; {exc}", results, failure.failed + exc.failed)
            timing[f"{part}_sweep"] = time.perf_counter() - t0
            timing[f"rollouts_{part}"] = int(sum(c.trials * c.iterations * c.episodes
                                                 for c in group.values()))
    return results, timing, failure


def _write_best(out: Path, best: dict) -> None:
    write_json(out / "best_theta.json", {
        "theta": best["theta"], "return": best["return"],
        **({"configuration": best["configuration"]} if "configuration" in best else {}),
        **({"why": best["why"]} if "why" in best else {}),
        "note": "the best single exploratory episode (for --from), not a headline"})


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
    results, timing, failure = _run_parts(parts, sweep, task, ray, progress)
    t0 = time.perf_counter()
    summary = summarize(results, mean_policy_returns(results, task.config))
    timing["mean_policy_evaluation"] = time.perf_counter() - t0
    figures = _figures(results, out)
    save_curves(results, out / CURVES)
    doc = {
        "protocol": {**dataclasses.asdict(sweep), "sigma0": protocol.SIGMA0, "mu0": 0.0},
        "task": {"substeps": task.params.substeps, "timestep": task.params.timestep,
                 "gravity_compensation": task.params.gravity_compensation,
                 "kp": task.params.kp, "kd": task.params.kd, "measure": task.config.measure},
        "reference_physics": {"integrator": "RK4", "substeps": REFERENCE_SUBSTEPS,
                              "note": "mean_policy returns are evaluated here (the task's "
                                      "physics='reference': one simulation, RK4 at this many "
                                      "substeps per 0.01 s control step)"},
        "backend": "local" if _local(ray) else "ray",
        "timing_s": timing,
        "note": "headline per configuration: mean_policy (the final mean policy theta = mu, no "
                "exploration noise, at the reference physics, mean over trials with a 95% t "
                "interval); exploratory: the last iteration's average sample return; best_return "
                "is the best single episode, kept for --from, not a headline. homework_sweep: "
                "5.3b-e; compare_sweep: the episodic policy-search family at the same budget; "
                "on Ray the start-up (ray_startup) is not part of the sweeps' times",
        "configurations": summary,
        "best": best_of(summary),
        "figures": figures,
    }
    if failure is not None:
        doc["failed"] = {"trials": failure.failed, "why": str(failure),
                         "note": "configurations with a failed trial are left out; the others "
                                 "are complete"}
    write_json(out / "summary.json", doc)
    _write_best(out, doc["best"])
    with atomic_open(out / "methods.md", "w", encoding="utf-8") as fh:
        fh.write(methods_table(summary))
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
    tc = task.config if isinstance(task, ThrowTask) else task
    with backend(ray, task) as startup:
        t0 = time.perf_counter()
        results = run_configs({"run": cfg}, task, ray=ray, progress=progress)
        seconds = time.perf_counter() - t0
    save_curves(results, out / CURVES)
    plot_curves(results, ["run"], out / "curve.png", cfg.name)
    summary = summarize(results, mean_policy_returns(results, tc))["run"]
    summary.update(seconds=seconds, figure="curve.png", backend="local" if _local(ray) else "ray")
    if startup is not None:
        summary["ray_startup_s"] = startup
    best = best_of({"run": summary})
    summary["best"] = best
    write_json(out / "summary.json", summary)
    _write_best(out, best)
    return summary
