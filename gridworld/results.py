"""Gridworld's part of the one-page report (5.2a-e): its results layout and section builder.

``LAYOUT`` is the one place that names the run folders and files ``make demo`` writes for this
domain (relative to the results folder; ``scripts/demo-gridworld.sh`` reads it through
:func:`shell`), ``COMMANDS`` the command that writes each. ``section(page)`` writes into the
report's page (``robolearn.report.page.Page``; this domain does not import robolearn). Every
sentence that states a fact about a result is computed by :mod:`gridworld.answers` from the
run's own map, values and policies.
"""

from __future__ import annotations

import shlex

import numpy as np

from gridworld import answers as A
from gridworld.mdp import ACTIONS

LAYOUT = {
    "finite": "gridworld/a_finite_T15",
    "horizon": "gridworld/a_horizon_9_4.json",
    "discounted": "gridworld/c_gamma08",
    "noisy": "gridworld/d_noisy_T15",
    "policy_iteration": "gridworld/e_policy_iteration",
    "qlearning": "gridworld/e_qlearning",
    "bench": "gridworld/bench.txt",
}
#: the homework's state of interest (rows and columns from 1), as `gridworld horizon --state`
STATE = (9, 4)
COMMANDS = {
    "finite": "gridworld plot --horizon 15 --out {}",
    "horizon": "gridworld horizon --state 9,4 --json > {}",
    "discounted": "gridworld plot --gamma 0.8 --out {}",
    "noisy": "gridworld plot --horizon 15 --stochastic --out {}",
    "policy_iteration": "gridworld plot --gamma 0.8 --method policy --out {}",
    "qlearning": "gridworld plot --gamma 0.8 --method qlearning --seed 0 --out {}",
    "bench": "gridworld bench > {}",
}
ARROW = {"down": "v", "right": ">", "up": "^", "left": "<", "stay": "o"}


def shell(root: str) -> str:
    """``NAME=PATH`` lines of the layout below ``root`` (for the demo script's ``eval``)."""
    return "\n".join(f"{k}={shlex.quote(f'{root}/{v}')}" for k, v in LAYOUT.items())


def _summary(page, key: str, needed_by: str = ""):
    """A run folder's summary.json; None (with a note) when missing or written without the map
    rows (an older `gridworld`, or a map too large for whole grids in JSON)."""
    rel = f"{LAYOUT[key]}/summary.json"
    command = COMMANDS[key].format("results/" + LAYOUT[key])
    s = page.need(rel, command, needed_by)
    if s is not None and "grid" not in s:
        page.missing(f"`{rel}` holds no map rows (written by an older `gridworld`, or a map too "
                     f"large for whole grids in JSON): rerun `{command}`.")
        return None
    return s


def _figs(page, key: str, q: str, names: tuple[str, ...]) -> None:
    have = set(page.figures(LAYOUT[key]))
    paths = [f"{LAYOUT[key]}/{n}" for n in names if f"{LAYOUT[key]}/{n}" in have]
    page.figs(paths, [f"{q} {p.rsplit('/', 1)[1][:-4].replace('_', ' ')}" for p in paths])


def _where(mdp, states: list[int]) -> str:
    return ", ".join(A.cell(s, mdp) for s in states)


def _crossings(mdp, path: list[int]) -> str:
    parts = [f"the {name} at {_where(mdp, s)}" for name, s in A.crossed(mdp, path).items()
             if name != "toy"]
    return ", ".join(parts) if parts else "no cell with a reward or cost"


def _route_text(mdp, path: list[int]) -> str:
    end = A.cell(path[-1], mdp)
    sym = str(mdp.grid.ravel()[path[-1]])
    return (f"{len(path) - 1} moves to {end} ({A.SYMBOLS[sym]}), passing "
            f"{_crossings(mdp, path)}")


def _policy_text(summary: dict) -> str:
    return "\n".join(" ".join(ARROW[ACTIONS[a]] for a in row) for row in summary["policy"])


def _finite(page, a: dict) -> A.FiniteResult | None:
    """5.2a: the policy with T steps left, its values and route; returns the re-solved problem
    (every step left), checked against the run's values."""
    mdp = A.mdp_of(a)
    T = a["settings"]["horizon"]
    sol = A.finite_policies(mdp, T)
    v = np.asarray(a["values"], float).ravel()
    vmax, best = float(v.max()), int(np.argmax(v))
    page.p(f"Finite-horizon value iteration, {T} rewards to collect. The largest value is "
           f"{page.g(vmax, 6)} at {A.cell(best, mdp)}, the "
           f"{A.SYMBOLS[str(mdp.grid.ravel()[best])]}"
           + (f" = {T} x {page.g(mdp.rewards[best])}: the robot stays there and collects its "
              "reward every step" if np.isclose(vmax, T * mdp.rewards[best]) else "")
           + f". Action counts over the {v.size} cells: "
           + ", ".join(f"{k} {n}" for k, n in a["action_counts"].items()) + ".")
    if not np.allclose(sol.at(T)[0], v, rtol=1e-9, atol=1e-6):
        page.missing("re-solving this run's map does not give its values: the text below is "
                     "of the re-solved problem.")
    start = mdp.state(STATE[0] - 1, STATE[1] - 1)
    path = A.route(mdp, start, lambda k: sol.at(k)[1], T)
    routes = [A.route(mdp, s, lambda k: sol.at(k)[1], T) for s in range(mdp.n_states)]
    to_goal = [r for r in routes if len(r) > 1 and r[-1] == best]
    wet = sum("water" in A.crossed(mdp, r) for r in to_goal)
    page.p(f"From {A.cell(start, mdp)} with {T} steps left the route (every move succeeds) takes "
           f"{_route_text(mdp, path)}. Routes that cross water: {wet} of the {len(to_goal)} "
           f"that end at {A.cell(best, mdp)}.")
    return sol


def _horizon(page, hz: dict, mdp) -> None:
    names, hs = hz["action_names"], hz["horizons"]
    r, c = hz["state_1based"]
    rows = _runs(hs, names, hz["n_optimal"])
    page.p(f"The optimal action in state ({r},{c}) for T = {hs[0]}..{hs[-1]} steps left"
           f" (`gridworld horizon --state {r},{c}`):")
    page.table(["T (steps left)", "action", "optimal actions (ties)"], rows)
    if not hz["changes_at"]:
        page.p(f"It never changes: {names[0]} for every T up to {hs[-1]}.")
        return
    t = hz["changes_at"][0]
    text = (f"It first changes at T = {t}: {names[t - 2]} with {t - 1} steps left, "
            f"{names[t - 1]} with {t}"
            + (f" (further changes at T = {', '.join(map(str, hz['changes_at'][1:]))})"
               if len(hz["changes_at"]) > 1 else "") + ".")
    if mdp is not None:
        sol = A.finite_policies(mdp, t)
        path = A.route(mdp, mdp.state(r - 1, c - 1), lambda k: sol.at(k)[1], t)
        costs = _costs(mdp, path)
        here = A.SYMBOLS[str(mdp.grid[r - 1, c - 1])]
        text += (f" With {t} steps the route takes {_route_text(mdp, path)}: from that horizon "
                 "on, the rewards at its end " + (f"pay for the {' and the '.join(costs)} on the way"
                                                 if costs else f"are worth more than what the "
                                                 f"{here} cell gives") + ".")
    page.p(text)


def _runs(horizons, names, ties) -> list[list]:
    """Rows of consecutive horizons with the same action and tie count: 'T1-T2', action, ties."""
    rows: list[list] = []
    for t, n, k in zip(horizons, names, ties, strict=True):
        if rows and rows[-1][1] == n and rows[-1][2] == k:
            rows[-1][3] = t
        else:
            rows.append([t, n, k, t])
    return [[f"{a}" if a == b else f"{a}-{b}", n, k] for a, n, k, b in rows]


def _part_a(page) -> tuple[dict | None, A.FiniteResult | None]:
    page.h3("5.2a Finite horizon T = 15, deterministic actions")
    a = _summary(page, "finite", "5.2a and 5.2c")
    sol = None
    if a is not None:
        sol = _finite(page, a)
        _figs(page, "finite", "5.2a", ("policy.png", "values_mesh.png", "policy_steps.png"))
    hz = page.need(LAYOUT["horizon"], COMMANDS["horizon"].format("results/" + LAYOUT["horizon"]))
    if hz is not None:
        _horizon(page, hz, A.mdp_of(a) if a is not None else None)
    return a, sol


def _part_b(page, a: dict | None, c: dict | None) -> None:
    page.h3("5.2b The discounted objective: why gamma is needed")
    page.p("With a discount factor gamma in [0, 1) the objective is the expected discounted "
           "return J = E[sum_t gamma^t r(s_t)] over an infinite horizon. Without discounting "
           "(gamma = 1) a robot that reaches a rewarding cell and stays there collects its "
           "reward forever, so the return is unbounded and all such policies are worth "
           "infinity: no optimal policy is defined.")
    if c is None:
        return
    mdp, gamma = A.mdp_of(c), c["settings"]["gamma"]
    r_max = float(mdp.rewards.max())
    bound = A.discounted_bound(mdp, gamma)
    vmax = float(np.max(c["values"]))
    grow = (f" (the finite-horizon run shows the growth: {page.g(np.max(a['values']), 6)} after "
            f"{a['settings']['horizon']} steps)" if a is not None else "")
    page.p(f"On this map the largest reward is {page.g(r_max)} per step{grow}; with gamma = "
           f"{page.g(gamma)} it is bounded by r_max / (1 - gamma) = {page.g(r_max)} / "
           f"{page.g(1 - gamma)} = {page.g(bound, 6)}, and the run's largest value is "
           f"{page.g(vmax, 6)}" + (" (the bound itself: the robot stays there forever)."
                                  if np.isclose(vmax, bound) else ".")
           + " The discount also makes the Bellman backup a contraction, |BV - BU|_inf <= gamma "
           "|V - U|_inf, so value iteration converges geometrically to the unique fixed point: "
           f"here in {c['settings']['iterations']} iterations to a residual of "
           f"{page.g(c['settings']['bellman_residual'], 2)}.")


def _costs(mdp, path: list[int]) -> list[str]:
    """The names of the costly symbols (negative reward) a route crosses."""
    return [name for name, states in A.crossed(mdp, path).items() if mdp.rewards[states[0]] < 0]


def _short(mdp, path: list[int]) -> str:
    costs = _costs(mdp, path)
    return f"{len(path) - 1} moves" + (f", through the {' and the '.join(costs)}" if costs else "")


def _changes(page, a: dict, c: dict) -> None:
    mdp, gamma = A.mdp_of(c), c["settings"]["gamma"]
    if A.mdp_of(a).grid.tolist() != mdp.grid.tolist():
        page.missing("the finite-horizon and discounted runs are of different maps: rerun both "
                     "on one map to compare them.")
        return
    q = A.q_values(mdp, np.asarray(c["values"]), gamma)
    ch = A.changes(mdp, a["policy"], c["policy"], q)
    T, pol = a["settings"]["horizon"], np.ravel(c["policy"])
    sol = A.finite_policies(mdp, T)
    finite = {x.state: A.route(mdp, x.state, lambda k: sol.at(k)[1], T) for x in ch}
    disc = {x.state: A.route(mdp, x.state, lambda k: pol, mdp.n_states) for x in ch}
    page.p(f"Compared cell by cell with the T = {T} policy, the actions differ in {len(ch)} of "
           f"{mdp.n_states} cells (Q values of the gamma = {page.g(gamma)} problem; routes with "
           "every move succeeding):")
    page.table(["cell", "symbol", f"T = {T}", f"gamma = {page.g(gamma)}", "Q(T action)",
                "Q(gamma action)", f"route, T = {T}", "route, gamma"],
               [[A.cell(x.state, mdp), A.SYMBOLS[str(mdp.grid.ravel()[x.state])],
                 ACTIONS[x.before], ACTIONS[x.after], page.g(x.q_before, 5),
                 page.g(x.q_after, 5), _short(mdp, finite[x.state]), _short(mdp, disc[x.state])]
                for x in ch])
    start = mdp.state(STATE[0] - 1, STATE[1] - 1)
    if start not in disc:
        page.p(f"At {A.cell(start, mdp)} both act alike ({ACTIONS[pol[start]]}).")
        return
    x = next(x for x in ch if x.state == start)
    avoided = [n for n in _costs(mdp, finite[start]) if n not in _costs(mdp, disc[start])]
    page.p(f"At {A.cell(start, mdp)} the discounted robot goes {ACTIONS[x.after]} instead of "
           f"{ACTIONS[x.before]}: Q({ACTIONS[x.after]}) = {page.g(x.q_after, 5)} against "
           f"Q({ACTIONS[x.before]}) = {page.g(x.q_before, 5)}. Its route takes "
           f"{_route_text(mdp, disc[start])}; the T = {T} route takes "
           f"{_route_text(mdp, finite[start])}."
           + (f" The detour avoids the {' and the '.join(avoided)}: with gamma = {page.g(gamma)} "
              "the rewards beyond the short route are discounted too much to pay for "
              + ("them" if len(avoided) > 1 else "it") + ", and the longer way round is worth "
              "more." if avoided else ""))


def _part_c(page, a: dict | None, c: dict | None) -> None:
    page.h3("5.2c Discounted, gamma = 0.8: what changes")
    if c is None:
        return
    page.p(f"Value iteration converged in {c['settings']['iterations']} iterations (Bellman "
           f"residual {page.g(c['settings']['bellman_residual'], 2)}).")
    if a is not None:
        _changes(page, a, c)
    if not page.figures(LAYOUT["discounted"]):
        page.pre("policy (v down, > right, ^ up, < left, o stay):\n" + _policy_text(c))
    _figs(page, "discounted", "5.2c", ("policy.png", "values_mesh.png"))


def _reward_of(mdp, symbol: str) -> float | None:
    """The reward of a map symbol's cells (None: the map has none)."""
    on = mdp.grid.ravel() == symbol
    return float(mdp.rewards[on][0]) if on.any() else None


def _part_d(page, a: dict | None) -> None:
    page.h3("5.2d Noisy actions, T = 15")
    d = _summary(page, "noisy", "5.2d")
    if d is None:
        return
    mdp, g = A.mdp_of(d), page.g
    n, counts = mdp.noise, d["action_counts"]
    top = max(counts, key=counts.get)
    prof = A.stay_profile(mdp, np.asarray(d["policy"]))
    danger, dirt = _reward_of(mdp, "O"), _reward_of(mdp, "D")
    page.p(f"Every move succeeds with probability {g(n.intended)}, slips to each perpendicular "
           f"cell with {g(n.perpendicular)} and does not move with {g(n.stay)}; 'stay' is "
           f"deterministic. Action counts with {d['settings']['horizon']} steps left: "
           + ", ".join(f"{k} {v}" for k, v in sorted(counts.items(), key=lambda kv: -kv[1]))
           + f". The most common action is **{top}**"
           + (f" (with deterministic actions: {a['action_counts']['stay']} of "
              f"{sum(a['action_counts'].values())} cells)." if a is not None else "."))
    page.p(f"Why: 'stay' is the only action whose outcome is certain. Of the {prof['stay']} cells "
           f"that stay, {prof['stay_near_danger']} border a danger cell"
           + (f" (reward {g(danger)}: one slip costs more than anything the map offers)"
              if danger is not None else "")
           + f" and {prof['stay_on_dirt']} are dirt"
           + (f" (reward {g(dirt)}, collected every step for sure by staying)." if dirt is not None
              else "."))
    _figs(page, "noisy", "5.2d", ("policy.png",))
    _figs(page, "noisy", "5.2d", ("values.png",))  # alone: its per-cell numbers are read


def _part_e(page, c: dict | None) -> None:
    page.h3("5.2e Policy iteration; an unknown model")
    e = _summary(page, "policy_iteration", "5.2e")
    if e is not None:
        st = e["settings"]
        same = (f"; its policy differs from value iteration's in "
                f"{int(np.sum(np.asarray(e['policy']) != np.asarray(c['policy'])))} of "
                f"{np.size(e['policy'])} cells" if c is not None else "")
        page.p(f"Policy iteration (exact evaluation by a sparse linear solve) converged in "
               f"{st['iterations']} iterations, Bellman residual "
               f"{page.g(st['bellman_residual'], 2)}{same}. It needs few, expensive iterations (a "
               "linear solve each); value iteration many cheap ones.")
    page.p("Both rest on two assumptions: **a known model** (the transition probabilities "
           "P(s' | s, a) and the rewards r(s) enter every backup) and **discrete, tabular state "
           "and action spaces** (every state's value is stored and backed up, every action "
           "enumerated). Without the model, model-free reinforcement learning estimates Q from "
           "sampled transitions: Q-learning (`--method qlearning`); for large or continuous "
           "spaces, function approximation (fitted Q iteration, DQN, policy search).")
    q = _summary(page, "qlearning", "the Q-learning check of 5.2e")
    if q is not None and c is not None:
        agree = int(np.sum(np.asarray(q["policy"]) == np.asarray(c["policy"])))
        page.p(f"This run's Q-learning (seed {q['settings']['seed']}) agrees with value "
               f"iteration's greedy policy in {agree} of {np.size(c['policy'])} cells.")
    if q is not None:
        _figs(page, "qlearning", "5.2e Q-learning", ("policy.png",))


def section(page) -> None:
    page.h2("5.2 Gridworld planning", "q5-2")
    a, _ = _part_a(page)
    c = _summary(page, "discounted", "5.2b and 5.2c")
    _part_b(page, a, c)
    _part_c(page, a, c)
    _part_d(page, a)
    _part_e(page, c)
    bench = page.text(LAYOUT["bench"])
    if bench:
        page.h3("Speed (gridworld bench)")
        page.pre(bench)


def glance(page) -> list[list[str]]:
    rows = []
    hz = page.json(LAYOUT["horizon"])
    if hz:
        names, ch = hz["action_names"], hz["changes_at"]
        r, c = hz["state_1based"]
        rows.append(["5.2a", f"state ({r},{c})", f"{names[0]} until T = {ch[0] - 1}, then "
                     f"{names[ch[0] - 1]}" if ch else f"{names[0]} for every T"])
    d = page.json(f"{LAYOUT['noisy']}/summary.json")
    if d:
        counts = d["action_counts"]
        top = max(counts, key=counts.get)
        rows.append(["5.2d", "noisy, T = 15", f"most common action {top} ({counts[top]} of "
                     f"{sum(counts.values())} cells)"])
    return rows


def seeds(page) -> list[str]:
    q = page.json(f"{LAYOUT['qlearning']}/summary.json")
    return [f"gridworld Q-learning seed {q['settings']['seed']}"] if q else []
