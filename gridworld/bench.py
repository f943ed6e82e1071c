"""``gridworld bench``: the whole ``solve`` pipeline on a random noisy map, against bare bounds.

Timed steps (best of ``repeats``, the repeats interleaved so that machine load affects all
alike): parsing the map text, building the MDP, finite-horizon value iteration, the terminal
summary. Two bare bounds, run on the same map in the same process:

* bare gather: per step one gather of V per move, ``V[targets].max(axis=0)``, the memory
  traffic of a generic sparse backup with no arithmetic (the issue's reference);
* bare stencil: per step the maximum of the five shifted value grids, the memory traffic of
  the stencil form this solver uses, with no arithmetic.

Peak memory of the solve is measured with :mod:`tracemalloc` (numpy's arrays included) in a
separate, untimed run.
"""

from __future__ import annotations

import time
import tracemalloc

import numpy as np

from gridworld import maps, mdp, report, solvers
from gridworld.config import BenchConfig, ModelConfig, SolveConfig
from gridworld.problem import Solution
from robokit import memory


def bench_bytes(size: int, horizon: int) -> int:
    s = size * size
    return (s * (2 + 1 + 4 + 4 + 8)  # map text, codes, grid, its copy, rewards
            + solvers.finite_horizon_bytes(s, 1)
            + s * (20 + 5 * 8 + 8))  # gather bound: targets, gathered (5, S), max


def _seconds(fn) -> float:
    """Wall time of one call."""
    t0 = time.perf_counter()
    fn()
    return time.perf_counter() - t0


def run(cfg: BenchConfig) -> dict:
    """Time the pipeline and the bounds; returns a JSON-ready dict (seconds, bytes).

    Longer than most functions here on purpose: it is one timed pipeline read top to bottom
    (map, parse, model, solve, the bare bounds), each stage timed in the same run."""
    memory.check(bench_bytes(cfg.size, cfg.horizon), f"bench on a {cfg.size} x {cfg.size} map",
                 "choose a smaller --size")
    grid = maps.random_map(cfg.size, cfg.size, np.random.default_rng(cfg.seed))
    text = maps.map_text(grid)
    model, solve_cfg = ModelConfig(stochastic=True), SolveConfig(horizon=cfg.horizon)
    m = mdp.build(maps.parse_map(text), noise=model.noise)
    targets = m.targets  # the generic sparse form, for the gather bound only
    moves = mdp.PaddedGrid(m.shape, m.rewards.dtype)
    steps = cfg.horizon - 1

    def gather():
        v = m.rewards
        for _ in range(steps):
            v = v[targets].max(axis=0)

    def stencil():
        v = moves.inner
        v[...] = m.rewards.reshape(m.shape)
        out = np.empty(m.shape)
        for _ in range(steps):
            moves.fill_border()
            d, r, u, le = moves.moves()
            np.maximum(d, r, out=out)
            np.maximum(out, u, out=out)
            np.maximum(out, le, out=out)
            np.maximum(out, v, out=v)

    state = {}

    def solve():
        state["res"] = solvers.finite_horizon(m, cfg.horizon, keep_all=False)

    timed = {"parse": lambda: maps.parse_map(text),
             "build": lambda: mdp.build(grid, noise=model.noise),
             "solve": solve, "gather": gather, "stencil": stencil}
    t = {k: np.inf for k in timed}
    for _ in range(cfg.repeats):  # interleaved: machine load affects every step alike
        for k, fn in timed.items():
            t[k] = min(t[k], _seconds(fn))
    res = state["res"]
    v, pi = res.at(cfg.horizon)
    sol = Solution(model, solve_cfg, m, v.reshape(m.shape), pi.reshape(m.shape),
                   res.n_optimal[0].reshape(m.shape), steps_left=cfg.horizon)
    t["summary"] = min(_seconds(lambda: report.text(sol)) for _ in range(cfg.repeats))

    tracemalloc.start()
    try:
        solvers.finite_horizon(m, cfg.horizon, keep_all=False)
        peak = tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()
    s, a = m.n_states, m.n_actions
    pipeline = t["parse"] + t["build"] + t["solve"] + t["summary"]
    return {
        "size": cfg.size, "states": s, "horizon": cfg.horizon, "repeats": cfg.repeats,
        "seed": cfg.seed, "parse_s": t["parse"], "build_s": t["build"], "solve_s": t["solve"],
        "summary_s": t["summary"], "pipeline_s": pipeline,
        "bare_gather_s": t["gather"], "solve_over_gather": t["solve"] / t["gather"],
        "bare_stencil_s": t["stencil"], "solve_over_stencil": t["solve"] / t["stencil"],
        "backups_per_s": s * a * steps / t["solve"] if steps else None,
        "solve_peak_bytes": peak, "peak_bytes_per_state": peak / s,
        "gather_targets_bytes": targets.nbytes,
    }


def text(r: dict) -> str:
    fb = memory.fmt_bytes
    lines = [f"gridworld bench: {r['size']} x {r['size']} noisy map, T = {r['horizon']} "
             f"(best of {r['repeats']})",
             f"  parse map text   {r['parse_s']:8.3f} s",
             f"  build MDP        {r['build_s']:8.3f} s",
             f"  finite-horizon   {r['solve_s']:8.3f} s",
             f"  summary output   {r['summary_s']:8.3f} s",
             f"  whole pipeline   {r['pipeline_s']:8.3f} s (after start-up)",
             f"  bare gathers     {r['bare_gather_s']:8.3f} s  (solver / bare gather "
             f"{r['solve_over_gather']:.2f})",
             f"  bare stencil     {r['bare_stencil_s']:8.3f} s  (solver / bare stencil "
             f"{r['solve_over_stencil']:.2f})"]
    if r["backups_per_s"]:
        lines.append(f"  {r['backups_per_s']:.3g} state-action backups/s")
    lines.append(f"  solve peak memory {fb(r['solve_peak_bytes'])} "
                 f"({r['peak_bytes_per_state']:.1f} B per state; tracemalloc)")
    return "\n".join(lines)
