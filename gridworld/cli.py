"""``gridworld``: value iteration, policy iteration and Q-learning on grid maps (homework 5.2).

States are given as ROW,COL counted from 1, as the homework does. Run
``gridworld COMMAND --help`` for each command's options and defaults.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from robokit import cli as hcli
from robokit.atomic import to_jsonable, write_json
from robokit.errors import InputError

PROG = "gridworld"
ARROW_TEXT = {0: "v", 1: ">", 2: "^", 3: "<", 4: "o"}


def _reward(text: str) -> tuple[str, float]:
    sym, _, val = text.partition("=")
    try:
        return sym.strip(), float(val)
    except ValueError:
        raise argparse.ArgumentTypeError(f"reward: expected SYMBOL=VALUE, got {text!r}") from None


def _add_model_args(p):
    p.add_argument("--map", type=Path, default=None, help="map file (default: the apartment)")
    p.add_argument("--stochastic", action="store_true",
                   help="noisy actions: intended move, perpendicular slips, or no move")
    p.add_argument("--p-intended", type=float, default=0.7, help="noisy model: P(intended move)")
    p.add_argument("--p-perpendicular", type=float, default=0.1,
                   help="noisy model: P(each perpendicular move)")
    p.add_argument("--p-stay", type=float, default=0.1, help="noisy model: P(no move)")
    p.add_argument("--reward", type=_reward, action="append", default=[], metavar="SYM=VALUE",
                   help="override a symbol's reward, e.g. C=-500 (repeatable)")
    p.add_argument("--tie-tol", type=float, default=1e-9,
                   help="relative tolerance under which actions count as tied")


def _add_solve_args(p):
    p.add_argument("--horizon", type=int, default=None,
                   help="finite horizon T (number of rewards collected)")
    p.add_argument("--gamma", type=float, default=None, help="discount factor in [0, 1)")
    p.add_argument("--method", choices=("value", "policy", "policy-iterative", "qlearning"),
                   default="value", help="solver (finite horizons: value only)")
    p.add_argument("--tol", type=float, default=1e-8, help="value iteration: Bellman residual tolerance")
    p.add_argument("--sweeps", type=int, default=3000, help="Q-learning: sweeps over all (s, a)")
    p.add_argument("--seed", type=int, default=0, help="Q-learning seed")
    p.add_argument("--steps-left", type=int, default=None,
                   help="finite horizon: show the policy with this many steps left (default T)")


def build_parser() -> argparse.ArgumentParser:
    p = hcli.Parser(prog=PROG, description=__doc__.splitlines()[0])
    sub = p.add_subparsers(dest="command", required=True, metavar="COMMAND")
    fmt = argparse.ArgumentDefaultsHelpFormatter
    s = sub.add_parser("solve", help="solve one MDP; print the policy and values",
                       formatter_class=fmt)
    _add_model_args(s)
    _add_solve_args(s)
    s.add_argument("--plot", type=Path, default=None, metavar="DIR", help="write figures here")
    s.add_argument("--json", action="store_true", help="print one JSON object")

    pl = sub.add_parser("plot", help="solve and write the figures (map, policy, values, mesh)",
                        formatter_class=fmt)
    _add_model_args(pl)
    _add_solve_args(pl)
    pl.add_argument("--out", type=Path, required=True, metavar="DIR", help="output folder")

    h = sub.add_parser("horizon", help="action in one state for every horizon 1..max",
                       formatter_class=fmt)
    _add_model_args(h)
    h.add_argument("--state", required=True, metavar="ROW,COL",
                   help="the state, rows and columns counted from 1 (as the homework)")
    h.add_argument("--max-horizon", type=int, default=30, help="largest T swept")
    h.add_argument("--json", action="store_true", help="print one JSON object")

    b = sub.add_parser("bench", help="finite-horizon value iteration on a large noisy map",
                       formatter_class=fmt)
    b.add_argument("--size", type=int, default=1000, help="map is SIZE x SIZE")
    b.add_argument("--horizon", type=int, default=15, help="T")
    b.add_argument("--repeats", type=int, default=3, help="best of this many runs")
    b.add_argument("--json", action="store_true", help="print JSON")
    return p


def _mdp(a):
    from gridworld import maps, mdp

    grid = maps.load_map(a.map)
    noise = mdp.Noise(a.p_intended, a.p_perpendicular, a.p_stay) if a.stochastic else None
    return mdp.build(grid, noise=noise, rewards=dict(a.reward))


def _solve(a) -> dict:
    from gridworld import answers, solvers
    from gridworld.mdp import ACTIONS

    if (a.horizon is None) == (a.gamma is None):
        raise InputError("give exactly one of --horizon (finite) and --gamma (discounted)")
    m = _mdp(a)
    settings = {"map": str(a.map) if a.map else "apartment", "stochastic": a.stochastic,
                "noise": vars(m.noise) if m.noise else None, "rewards_override": dict(a.reward),
                "method": a.method, "tie_rule": "stay, then lowest ID (down, right, up, left)"}
    out = {"settings": settings, "actions": list(ACTIONS)}
    shape = m.shape
    if a.horizon is not None:
        if a.horizon < 1:
            raise InputError(f"--horizon must be >= 1, got {a.horizon}")
        if a.method != "value":
            raise InputError(f"--method {a.method} is for discounted problems; finite horizons use value")
        res = solvers.finite_horizon(m, a.horizon, a.tie_tol)
        k = a.horizon if a.steps_left is None else a.steps_left
        v, pi = res.at(k)
        ties = res.n_optimal[k]
        settings.update(horizon=a.horizon, steps_left=k)
        out["finite"] = res
    else:
        if not (np.isfinite(a.gamma) and 0 <= a.gamma < 1):
            raise InputError(f"--gamma must be in [0, 1), got {a.gamma}")
        if a.method == "value":
            res = solvers.value_iteration(m, a.gamma, a.tol, tie_tol=a.tie_tol)
        elif a.method in ("policy", "policy-iterative"):
            res = solvers.policy_iteration(m, a.gamma, exact=a.method == "policy",
                                           tie_tol=a.tie_tol)
        else:
            res = solvers.q_learning(m, a.gamma, rng=np.random.default_rng(a.seed),
                                     sweeps=a.sweeps, tie_tol=a.tie_tol)
        v, pi, ties = res.values, res.policy, res.n_optimal
        settings.update(gamma=a.gamma, iterations=res.iterations, bellman_residual=res.residual,
                        seed=a.seed if a.method == "qlearning" else None)
    out.update(
        values=v.reshape(shape), policy=pi.reshape(shape).astype(int),
        ties=[[int(r) + 1, int(c) + 1] for r, c in np.argwhere(ties.reshape(shape) > 1)],
        action_counts=answers.action_counts(pi),
    )
    out["_grid"] = m.grid
    out["_ties"] = ties.reshape(shape)
    return out


def _print_solution(out: dict) -> None:
    st = out["settings"]
    desc = (f"T = {st['horizon']}, {st['steps_left']} steps left" if "horizon" in st
            else f"gamma = {st['gamma']}, {st['iterations']} iterations, residual "
                 f"{st['bellman_residual']:.2e}")
    print(f"{st['map']} ({'noisy' if st['stochastic'] else 'deterministic'}), {st['method']}: {desc}")
    print("policy (v down, > right, ^ up, < left, o stay; * = tie):")
    ties = out["_ties"]
    for r, row in enumerate(out["policy"]):
        print("  " + " ".join(ARROW_TEXT[int(x)] + ("*" if ties[r, c] > 1 else " ")
                              for c, x in enumerate(row)))
    print("values:")
    for row in out["values"]:
        print("  " + " ".join(f"{x:9.4g}" for x in row))
    print("action counts: " + ", ".join(f"{k} {v}" for k, v in out["action_counts"].items()))


def _public(out: dict) -> dict:
    return to_jsonable({k: v for k, v in out.items() if not k.startswith("_") and k != "finite"})


def _cmd_solve(a) -> int:
    out = _solve(a)
    if getattr(a, "plot", None) is not None:
        _write_plots(a.plot, out)
    if a.json:
        print(json.dumps(_public(out)))
    else:
        _print_solution(out)
    return 0


def _write_plots(folder: Path, out: dict) -> list[str]:
    from gridworld import plots

    st = out["settings"]
    label = (f"(T={st['horizon']}, {st['steps_left']} left)" if "horizon" in st
             else f"(gamma={st['gamma']}, {st['method']})")
    label += " noisy" if st["stochastic"] else ""
    paths = plots.write_all(folder, out["_grid"], np.asarray(out["values"]),
                            np.asarray(out["policy"]), out["_ties"], out.get("finite"), label)
    summary = _public(out)
    summary["figures"] = paths
    write_json(Path(folder) / "summary.json", summary)
    return paths


def _cmd_plot(a) -> int:
    out = _solve(a)
    for p in _write_plots(a.out, out):
        print(p)
    return 0


def _cmd_horizon(a) -> int:
    from gridworld import answers

    m = _mdp(a)
    try:
        r, c = (int(x) for x in a.state.split(","))
    except ValueError:
        raise InputError(f"--state must be ROW,COL (counted from 1), got {a.state!r}") from None
    rows, cols = m.shape
    if not (1 <= r <= rows and 1 <= c <= cols):
        raise InputError(f"state ({r},{c}) is outside the {rows} x {cols} map (rows and columns "
                         "count from 1)")
    if a.max_horizon < 1:
        raise InputError(f"--max-horizon must be >= 1, got {a.max_horizon}")
    res = answers.horizon_sweep(m, r - 1, c - 1, a.max_horizon)
    if a.json:
        print(json.dumps(res))
        return 0
    print(f"state ({r},{c}) = {str(m.grid[r - 1, c - 1])!r}: action with T steps left "
          "(T = rewards collected; with 1 step left no action matters)")
    for T, name, n in zip(res["horizons"], res["action_names"], res["n_optimal"], strict=True):
        print(f"  T = {T:3d}: {name}" + (f"  ({n} actions tie)" if n > 1 else ""))
    print("changes at T = " + (", ".join(map(str, res["changes_at"])) or "none"))
    return 0


def _cmd_bench(a) -> int:
    from gridworld import maps, mdp, solvers

    if a.size < 1 or a.horizon < 1:
        raise InputError("--size and --horizon must be >= 1")
    grid = maps.random_map(a.size, a.size, np.random.default_rng(0))
    t0 = time.perf_counter()
    m = mdp.build(grid, noise=mdp.Noise())
    t_build = time.perf_counter() - t0
    best = np.inf
    for _ in range(a.repeats):
        t0 = time.perf_counter()
        solvers.finite_horizon(m, a.horizon, keep_all=False)
        best = min(best, time.perf_counter() - t0)
    # bare baseline: the memory traffic of one backup, a single gather of V per outcome array
    v = m.rewards.copy()
    t0 = time.perf_counter()
    for _ in range(a.horizon - 1):
        v[m.targets].max(axis=0)
    t_bare = time.perf_counter() - t0
    nbytes = m.targets.nbytes + m.prob.nbytes + m.rewards.nbytes + m.outcome.nbytes
    r = {"size": a.size, "states": m.n_states, "horizon": a.horizon, "build_s": t_build,
         "solve_s": best, "bare_gather_s": t_bare, "solve_over_bare": best / t_bare,
         "backups_per_s": m.n_states * m.n_actions * (a.horizon - 1) / best,
         "transition_bytes": nbytes, "bytes_per_state_action": nbytes / (m.n_states * m.n_actions)}
    if a.json:
        print(json.dumps(r))
    else:
        print(f"gridworld bench: {a.size} x {a.size} noisy map, T = {a.horizon}")
        print(f"  build MDP        {t_build:8.3f} s")
        print(f"  finite-horizon   {best:8.3f} s (best of {a.repeats})")
        print(f"  bare gathers     {t_bare:8.3f} s  (ratio {best / t_bare:.2f})")
        print(f"  {r['backups_per_s']:.3g} state-action backups/s, transitions "
              f"{nbytes / 2**20:.1f} MiB ({r['bytes_per_state_action']:.1f} B per state-action)")
    return 0


def _main(argv: Sequence[str] | None) -> int:
    a = build_parser().parse_args(argv)
    return {"solve": _cmd_solve, "plot": _cmd_plot, "horizon": _cmd_horizon,
            "bench": _cmd_bench}[a.command](a)


def main(argv: Sequence[str] | None = None) -> int:
    return hcli.run(_main, argv, PROG)


if __name__ == "__main__":
    sys.exit(main())
