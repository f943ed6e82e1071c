"""The thrower's part of the one-page report (5.3a-f, 5.4a): its results layout and section
builder.

``LAYOUT`` is the one place that names the files ``make demo`` writes for this domain
(relative to the results folder), ``COMMANDS`` the command that writes each; ``KEYS`` the
configurations of ``thrower homework`` that the questions discuss. ``section(page)`` writes
into the report's page (``robolearn.report.page.Page``; this domain does not import
robolearn). The method table headlines each method's final mean policy (theta = mu, no
exploration) with its 95% interval over trials, the average return of the final iteration's
exploratory samples beside it; the best single episode is no headline.
"""

from __future__ import annotations

import math

LAYOUT = {
    "homework": "thrower/homework/summary.json",
    "homework_figures": "thrower/homework",
    "best_throw": "thrower/best_throw.txt",
    "best_video": "thrower/best_throw.mp4",
    "learning_video": "thrower/learning.mp4",
    "bench": "thrower/bench.txt",
    "exploration": "thrower/exploration/exploration.json",
    "exploration_figures": "thrower/exploration",
}
COMMANDS = {
    "homework": "thrower homework --out results/thrower/homework",
    "exploration": "thrower explore --out results/thrower/exploration",
}
#: the homework's configurations by question (keys of thrower homework's summary)
KEYS = {"b": "b_alpha0.1_nobaseline", "c": "c_alpha0.1_baseline", "d2": "d_alpha0.2_baseline",
        "d4": "d_alpha0.4_baseline", "e": "e_alpha0.4_learned_sigma",
        "e_slow": "e_alpha0.4_learned_sigma_slow"}

GRADIENT = """d/dmu_d    log N = (theta_d - mu_d) / sigma_d^2
d/dsigma_d log N = ((theta_d - mu_d)^2 - sigma_d^2) / sigma_d^3

g = 1/N sum_i grad log N(theta_i) (R_i - b)"""
NATURAL = ("The Fisher information of the diagonal Gaussian is F = diag(1/sigma^2) for mu and "
           "diag(2/sigma^2) for sigma, so the natural gradient F^-1 g is g_mu sigma^2 and "
           "g_sigma sigma^2 / 2: invariant to the parameterization, with a step that follows "
           "the exploration scale. With sigma fixed at 10 it is the vanilla gradient times 100, "
           "so natural alpha 0.004 is vanilla alpha 0.4 by construction; it differs only where F "
           "changes during learning, i.e. with a learned sigma.")
NATURAL_EASY = ("Is it always easy to use? No. Here F is known in closed form because the search "
                "distribution is a diagonal Gaussian; in general (a full covariance, a policy in "
                "action space, a neural network) the Fisher matrix must be estimated from "
                "samples, is d x d to store and invert (O(d^3)), and the estimate is often "
                "ill-conditioned or singular, so it needs damping or regularization (F + "
                "lambda I, conjugate gradients on Fisher-vector products, a trust region). And "
                "it still needs a step size: the natural direction fixes the metric, not how far "
                "to go (natural alpha, or a KL bound as in REPS / TRPO).")


def _interval(ci) -> str:
    return f"[{_g(ci[0])}, {_g(ci[1])}]" if ci else "—"


def _g(x, digits: int = 4) -> str:
    if x is None:
        return "—"
    return f"{float(x):.{digits}g}" if math.isfinite(float(x)) else str(float(x))


def method_rows(configs: dict) -> list[list[str]]:
    """The method table: mean policy (headline) with its interval, exploratory average beside it."""
    rows = []
    for key, s in configs.items():
        mp, ex = s.get("mean_policy"), s.get("exploratory")
        ex_ret, ex_ci = ((ex["return"], ex["ci95"]) if ex else
                         (s["final_mean_return"], s["final_ci95"]))
        rows.append([s["name"], _g(mp["return"]) if mp else "—", _interval(mp["ci95"]) if mp
                     else "—", _g(ex_ret), _interval(ex_ci),
                     f"{s['diverged_trials']} of {s['config']['trials']}"])
    return rows


def _mean(s: dict | None) -> float | None:
    """The final mean policy's return (theta = mu) at the reference physics, where recorded."""
    return s["mean_policy"]["return"] if s is not None and "mean_policy" in s else None


def _exploratory(s: dict | None) -> float | None:
    if s is None:
        return None
    return s["exploratory"]["return"] if "exploratory" in s else s["final_mean_return"]


def _width(s: dict | None) -> float | None:
    ci = (s or {}).get("exploratory", {}).get("ci95") or (s or {}).get("final_ci95")
    return ci[1] - ci[0] if ci else None


def _table(page, hw: dict) -> None:
    proto, configs = hw["protocol"], hw["configurations"]
    page.p(f"Protocol of this run: {proto['trials']} trials x {proto['iterations']} iterations x "
           f"{proto['episodes']} episodes, mu_0 = {page.g(proto['mu0'])}, sigma = "
           f"{page.g(proto['sigma0'])}, master seed {proto['seed']}. Per method: the return of "
           "the final mean policy (theta = mu, no exploration), mean over trials with a 95% "
           "Student-t interval, and beside it the average return of the final iteration's "
           "exploratory samples (the homework's learning-curve measure):")
    if not all("mean_policy" in s for s in configs.values()):
        page.missing("this run's summary has no mean-policy returns (`mean_policy`, written by "
                     f"newer versions of `{COMMANDS['homework']}`): the table shows the "
                     "exploratory averages only; rerun it for the headline.")
    physics = sorted({s["mean_policy"].get("physics") for s in configs.values()
                      if "mean_policy" in s} - {None})
    page.table(["method", "final mean policy return"
                + (f" ({', '.join(physics)} physics)" if physics else ""), "95% CI",
                "exploratory average (final iteration)", "95% CI", "diverged"],
               method_rows(configs))


def _answer(page, figs: dict, q: str, title: str, text: str, figure: str) -> None:
    page.h3(f"{q} {title}")
    page.p(text)
    if figure in figs:
        page.figs([figs[figure]], f"{q} {title}")


def _questions_bc(page, configs: dict, figs: dict) -> None:
    b, c = configs.get(KEYS["b"]), configs.get(KEYS["c"])
    g = page.g
    _answer(page, figs, "5.3b", "Policy gradient without a baseline",
            f"Exploratory average at the end {g(_exploratory(b))} (95% CI width "
            f"{g(_width(b), 3)}; {b['diverged_trials']} trials diverged). Every sample's term is "
            f"weighted by its raw return, {g(b['initial_mean_return'], 3)} on average at the "
            "start, so the gradient estimate carries noise of that size: the updates are large "
            "and erratic." if b else f"`{KEYS['b']}` is not in this run.", "b_no_baseline.png")
    if not (b and c):
        _answer(page, figs, "5.3c", "With the mean return as baseline",
                f"`{KEYS['c']}` or `{KEYS['b']}` is not in this run.", "c_baseline.png")
        return
    wb, wc = _width(b), _width(c)
    narrower = wb is not None and wc is not None and wc < wb
    ahead = (_exploratory(c) or -math.inf) > (_exploratory(b) or -math.inf)
    _answer(page, figs, "5.3c", "With the mean return as baseline",
            f"Exploratory average {g(_exploratory(c))} (CI width {g(wc, 3)}) against "
            f"{g(_exploratory(b))} (width {g(wb, 3)}) without. Subtracting the mean return keeps "
            "the estimate unbiased and removes the common offset of the returns, which lowers its "
            "variance. In this run the interval is " + ("narrower" if narrower else "not narrower")
            + " and the mean " + ("ahead." if ahead else "not ahead (yet)."), "c_baseline.png")


def _questions_de(page, configs: dict, figs: dict) -> None:
    g = page.g
    rates = [(configs[k]["config"]["alpha"], _exploratory(configs[k]))
             for k in (KEYS["c"], KEYS["d2"], KEYS["d4"]) if k in configs]
    done = [r for r in rates if r[1] is not None]
    best = max(done, key=lambda r: r[1]) if done else None
    _answer(page, figs, "5.3d", "Learning rates",
            "Exploratory average at the end with the mean baseline: "
            + ", ".join(f"alpha {g(a)}: {g(v)}" for a, v in rates) + "."
            + (f" The best here is alpha {g(best[0])}." if best else "")
            + " Larger steps move faster until the noise of the estimate dominates; with sigma "
            "fixed the exploration noise sets the plateau.", "d_learning_rates.png")
    e, slow, d4 = configs.get(KEYS["e"]), configs.get(KEYS["e_slow"]), configs.get(KEYS["d4"])
    text = (f"Learning sigma with the same step as mu: {e['diverged_trials']} of "
            f"{e['config']['trials']} trials diverged (exploratory average "
            f"{g(_exploratory(e))}). " if e else f"`{KEYS['e']}` is not in this run. ")
    if e and e["diverged_trials"]:
        text += ("The sigma gradient scales with the returns, so one step can shrink or blow up "
                 "sigma and the search diverges (detected and reported, not a crash). ")
    if slow:
        text += (f"With its own smaller step (alpha_sigma {g(slow['config']['alpha_sigma'])}): "
                 f"{slow['diverged_trials']} diverged, exploratory average "
                 f"{g(_exploratory(slow))} against {g(_exploratory(d4))} with sigma fixed.")
    _answer(page, figs, "5.3e", "Learning sigma too", text, "e_learned_sigma.png")


def _question_f(page, configs: dict, figs: dict) -> None:
    page.h3("5.3f Natural gradient")
    page.p(NATURAL)
    page.p(NATURAL_EASY)
    natural = {k: s for k, s in configs.items() if s["config"]["method"] == "natural"}
    if not natural:
        page.missing(f"no natural-gradient run in this summary: `{COMMANDS['homework']}` with the "
                     "comparison (without `--no-compare`) runs it.")
        return
    rows = [[s["name"], page.g(_mean(s)), page.g(_exploratory(s)), s["diverged_trials"]]
            for s in natural.values()]
    page.table(["natural-gradient run", "final mean policy (reference physics)",
                "exploratory average (final iteration)", "diverged"], rows)
    if "f_natural_gradient.png" in figs:
        page.figs([figs["f_natural_gradient.png"]], "5.3f natural vs vanilla gradient")
    d4 = configs.get(KEYS["d4"])
    fixed = [s for s in natural.values() if not s["config"]["learn_sigma"]]
    if fixed and d4 and _exploratory(fixed[0]) is not None and _exploratory(d4) is not None:
        same = math.isclose(_exploratory(fixed[0]), _exploratory(d4), rel_tol=1e-9)
        page.p(f"At fixed sigma: {page.g(_exploratory(fixed[0]))} against vanilla alpha 0.4's "
               f"{page.g(_exploratory(d4))}: " + ("identical, as they must be." if same else
                                                  "they differ (they should not: a bug)."))
    if not any(s["config"]["learn_sigma"] for s in natural.values()):
        page.missing("no natural-gradient run with a learned sigma in this summary, the case "
                     "where it differs from the vanilla gradient; a newer `thrower homework` "
                     "runs it.")


def _extras(page, hw: dict, figs: dict) -> None:
    if "compare_methods.png" in figs:
        page.figs([figs["compare_methods.png"]], "all methods compared")
    best = hw["best"]
    n = hw["protocol"]["trials"] * hw["protocol"]["iterations"] * hw["protocol"]["episodes"]
    page.p(f"The single best episode of the run (the maximum over {n} samples per "
           f"configuration, no measure of a method): R = {page.g(best['return'])} "
           f"({best['configuration']}).")
    bt = page.text(LAYOUT["best_throw"])
    if bt:
        page.pre(bt)
    for key, label in (("best_video", "video of the best throw"),
                       ("learning_video", "video: throws over the iterations")):
        if page.exists(LAYOUT[key]):
            page.link(LAYOUT[key], label)
    bench = page.text(LAYOUT["bench"])
    if bench:
        page.h3("Speed (thrower bench)")
        page.pre(bench)
    t = hw["timing_s"]
    parts = [f"{name} sweep {page.g(t[f'{name}_sweep'], 3)} s ({t[f'rollouts_{name}']} rollouts)"
             for name in ("homework", "compare") if f"{name}_sweep" in t]
    page.p("Timing: " + "; ".join(parts) + ".")


def _policy_search(page) -> None:
    page.h2("5.3 Ball throwing: DMPs and episodic policy search", "q5-3")
    page.h3("5.3a Gradient of the log density")
    page.p("For the search distribution N(theta | mu, diag sigma^2):")
    page.pre(GRADIENT)
    page.p("(tested against finite differences); b = 0 without a baseline, the mean return with "
           "one.")
    hw = page.need(LAYOUT["homework"], COMMANDS["homework"], "5.3b-f")
    if hw is None:
        for q in ("5.3b Policy gradient without a baseline", "5.3c With the mean return as "
                  "baseline", "5.3d Learning rates", "5.3e Learning sigma too"):
            page.h3(q)
            page.missing(f"needs `{LAYOUT['homework']}`: `{COMMANDS['homework']}` writes it.")
        page.h3("5.3f Natural gradient")
        page.p(NATURAL)
        page.p(NATURAL_EASY)
        return
    configs = hw["configurations"]
    figs = {f.rsplit("/", 1)[1]: f for f in page.figures(LAYOUT["homework_figures"])}
    _table(page, hw)
    _questions_bc(page, configs, figs)
    _questions_de(page, configs, figs)
    _question_f(page, configs, figs)
    _extras(page, hw, figs)


EXPLORATION = ("Parameter-space exploration perturbs theta once per episode: each rollout is a "
               "smooth trajectory the policy can represent, the return is a function of theta "
               "alone, and the update credits each return to the weights that produced it. "
               "Action-space exploration adds noise at every control step: the trajectories it "
               "tries are mostly ones that no weight vector produces, so the update (here: the "
               "reward-weighted trajectory, projected back onto the DMP by least squares) can "
               "keep only the part of the noise that lies in the DMP's span.")


def _exploration(page) -> None:
    page.h2("5.4 Exploration", "q5-4")
    page.h3("5.4a Parameter space vs action space")
    page.p(EXPLORATION)
    ex = page.need(LAYOUT["exploration"], COMMANDS["exploration"], "5.4a")
    if ex is None:
        return
    g = page.g
    par, act = ex["final_mean_return_parameter"], ex["final_mean_return_action"]
    page.p(f"Same REPS update (KL bound {g(ex['epsilon'])}), {ex['trials']} trials x "
           f"{ex['episodes']} episodes per iteration, {ex['iterations']} iterations; action "
           f"noise {g(ex['action_noise_rad'], 3)} rad per step, matched to sigma = "
           f"{g(ex['sigma'])} in RMS. Final average return: parameter space {g(par)}, action "
           f"space {g(act)}: parameter space "
           + ("learned faster." if par > act else "did not learn faster in this run."))
    m = ex.get("measurements")
    if m is None:
        page.missing("this exploration.json has no measurements at mu = 0 (written by newer "
                     f"versions of `{COMMANDS['exploration']}`): rerun it for the explanation.")
    else:
        _exploration_measurements(page, m)
    page.figs(page.figures(LAYOUT["exploration_figures"]), "5.4a parameter vs action space")


def _exploration_measurements(page, m: dict) -> None:
    g = page.g
    spread, std = m["landing_spread_mm"], m["return_std"]
    more = spread["action"] > spread["parameter"]
    page.table(["at mu = 0, " + f"{m['episodes']} episodes each", "parameter space",
                "action space"],
               [["landing spread (RMS distance from the mean landing point) [mm]",
                 g(spread["parameter"], 3), g(spread["action"], 3)],
                ["std of the returns", g(std["parameter"], 4), g(std["action"], 4)],
                ["noise energy in the span of the DMP weights", "100%",
                 f"{g(100 * m['action_energy_in_span'], 3)}%"]])
    page.p("Action noise spreads the landing point " + ("more" if more else "less")
           + " than parameter noise "
           f"({g(spread['action'], 3)} against {g(spread['parameter'], 3)} mm). But only "
           f"{g(100 * m['action_energy_in_span'], 2)}% of its energy lies in the span of the "
           f"{m['n_weights']} DMP weights: the rest varies the returns without a direction any "
           "weight can take, so it cannot be credited to anything the policy can learn, and the "
           "projection onto the DMP discards it.")


def section(page) -> None:
    _policy_search(page)
    _exploration(page)


def glance(page) -> list[list[str]]:
    rows = []
    hw = page.json(LAYOUT["homework"])
    if hw:
        conf = hw["configurations"]
        mp = {k: s["mean_policy"]["return"] for k, s in conf.items()
              if s.get("mean_policy") and s["mean_policy"]["return"] is not None}
        scores, what = (mp, "best final mean policy") if mp else (
            {k: s["final_mean_return"] for k, s in conf.items()
             if s["final_mean_return"] is not None}, "best final exploratory average")
        if scores:
            k = max(scores, key=scores.get)
            rows.append(["5.3", what, f"{page.g(scores[k])} ({conf[k]['name']})"])
    ex = page.json(LAYOUT["exploration"])
    if ex:
        rows.append(["5.4a", "final average return", f"parameter space "
                     f"{page.g(ex['final_mean_return_parameter'])}, action space "
                     f"{page.g(ex['final_mean_return_action'])}"])
    return rows


def seeds(page) -> list[str]:
    hw = page.json(LAYOUT["homework"])
    return [f"thrower homework master seed {hw['protocol']['seed']}"] if hw else []
