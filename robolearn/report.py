"""One page that answers the homework: ``robolearn report RESULTS_DIR``.

Reads what ``make demo`` (scripts/demo*.sh) wrote into a results folder — the summaries
(``summary.json``, ``exploration.json``, ``a_horizon_9_4.json``), the text outputs, the
figures and the run records (``run.json``) — and writes ``report.html`` and ``report.md``
into it: every homework question (5.1a-g, 5.2a-e, 5.3a-f, 5.4a) with a short answer, the
numbers and figures of that run, the key tables and the run's provenance.

* The HTML is self-contained: inline CSS, no script, no network; figures are linked relative
  to the results folder (``embed=True`` puts them into the file as data URIs instead).
* A part whose results are missing (or unreadable) says so; the report is still written.
* Numbers come only from the files; the short answers that do not depend on a run (the
  derivations) are text.

The content is built once as a list of blocks (:class:`Block`) and rendered twice
(:func:`to_markdown`, :func:`to_html`).
"""

from __future__ import annotations

import base64
import dataclasses
import html
import json
import math
import re
import time
from collections.abc import Callable, Iterable
from pathlib import Path
from typing import Any

from robokit.config import option
from robokit.errors import InputError

QUESTIONS = ("5.1a", "5.1b", "5.1c", "5.1d", "5.1e", "5.1f", "5.1g",
             "5.2a", "5.2b", "5.2c", "5.2d", "5.2e",
             "5.3a", "5.3b", "5.3c", "5.3d", "5.3e", "5.3f", "5.4a")


@dataclasses.dataclass(frozen=True)
class ReportConfig:
    """What ``robolearn report`` reads and writes."""

    results: Path = option(help="results folder written by `make demo` (the report is written "
                                "into it as report.html and report.md)", cli=False)
    embed: bool = option(False, help="embed the figures in report.html as data URIs (one "
                                     "portable file) instead of linking them relative to it")
    title: str = option("Robot Learning homework 5: results", help="the report's title")

    def __post_init__(self):
        p = Path(self.results)
        object.__setattr__(self, "results", p)
        if not p.exists():
            raise InputError(f"{p}: no such folder; give the results folder of a run (make demo "
                             "writes results/)")
        if not p.is_dir():
            raise InputError(f"{p}: is a file; give the results folder of a run")
        if not self.title.strip():
            raise InputError("the title must not be empty")


# ---------------------------------------------------------------------------- blocks
@dataclasses.dataclass
class Block:
    """One piece of the page. kind: h1, h2, h3, p, list, table, fig, pre, missing, link."""

    kind: str
    text: str = ""
    items: list = dataclasses.field(default_factory=list)  # list items / table rows
    header: list = dataclasses.field(default_factory=list)  # table header
    src: str = ""  # fig / link target, relative to the results folder
    anchor: str = ""


def h2(text, anchor=""):
    return Block("h2", text, anchor=anchor)


def h3(text, anchor=""):
    return Block("h3", text, anchor=anchor)


def p(text):
    return Block("p", text)


def ul(items):
    return Block("list", items=list(items))


def table(header, rows):
    return Block("table", header=list(header), items=[list(r) for r in rows])


def fig(src, caption):
    return Block("fig", caption, src=src)


def pre(text):
    return Block("pre", text.rstrip("\n"))


def missing(text):
    return Block("missing", text)


def link(src, text):
    return Block("link", text, src=src)


# ---------------------------------------------------------------------------- reading
class Results:
    """Read access to a results folder that never raises for missing or bad files."""

    def __init__(self, root: Path):
        self.root = Path(root)
        self.problems: list[str] = []

    def path(self, rel: str) -> Path:
        return self.root / rel

    def json(self, rel: str) -> Any:
        f = self.root / rel
        if not f.is_file():
            return None
        try:
            return json.loads(f.read_text(encoding="utf-8"))
        except (OSError, ValueError) as exc:
            self.problems.append(f"{rel}: unreadable ({type(exc).__name__}: {exc})")
            return None

    def text(self, rel: str) -> str | None:
        f = self.root / rel
        if not f.is_file():
            return None
        try:
            return f.read_text(encoding="utf-8", errors="replace")
        except OSError as exc:
            self.problems.append(f"{rel}: unreadable ({exc})")
            return None

    def figures(self, folder: str, order: Iterable[str] = ()) -> list[str]:
        """PNG files of ``folder`` (relative paths), those named in ``order`` first."""
        d = self.root / folder
        if not d.is_dir():
            return []
        found = sorted(f.name for f in d.iterdir()
                       if f.suffix.lower() == ".png" and f.is_file() and not f.name.startswith("."))
        first = [n for n in order if n in found]
        return [f"{folder}/{n}" for n in first + [n for n in found if n not in first]]

    def exists(self, rel: str) -> bool:
        return (self.root / rel).exists()


# ---------------------------------------------------------------------------- formatting
def g(x: Any, digits: int = 4) -> str:
    """A number in ``digits`` significant digits; '—' for None / NaN."""
    if x is None:
        return "—"
    try:
        v = float(x)
    except (TypeError, ValueError):
        return str(x)
    if math.isnan(v):
        return "—"
    if math.isinf(v):
        return "-inf" if v < 0 else "inf"
    return f"{v:.{digits}g}"


def vec(xs: Iterable, digits: int = 4, sep: str = ", ") -> str:
    return sep.join(g(x, digits) for x in xs)


def _section(blocks: list[Block], builder: Callable[[Results], list[Block]], res: Results,
             label: str) -> None:
    """Run one part's builder; a part whose files do not have the expected content says so."""
    try:
        blocks.extend(builder(res))
    except (KeyError, IndexError, TypeError, ValueError, AttributeError) as exc:
        blocks.append(missing(f"{label}: the results are present but not in the expected form "
                              f"({type(exc).__name__}: {exc}); rerun `make demo`."))


# ---------------------------------------------------------------------------- 5.1
SPINBOT_PHI = """u = phi(q, qd, qdd) theta,   theta = [m1, m2, (m1 + m2) g]

phi = [[qdd1, qdd1,                        1],
       [0,    2 qd3 qd2 q3 + q3^2 qdd2,     0],
       [0,    qdd3 - q3 qd2^2,              0]]"""


def _param_rows(fit: dict) -> list[list[str]]:
    params = fit.get("parameters") or {
        n: {"value": v, "stderr": s} for n, v, s in zip(fit["names"], fit["theta"],
                                                         fit["stderr"], strict=True)}
    return [[n, g(d["value"], 6), g(d["stderr"], 3)] for n, d in params.items()]


def spinbot(res: Results) -> list[Block]:
    out = [h2("5.1 Spinbot: model learning", "q5-1")]
    course = res.json("spinbot/course/summary.json")
    if course is None:
        out.append(missing("No identification of the course's data: spinbot/course/summary.json "
                           "is missing (make demo runs `spinbot identify --course --plot "
                           "results/spinbot/course`). The answers 5.1b-f need it."))
    out += [h3("5.1a Which learning problem?", "q5-1a"),
            p("Learning an inverse dynamics model is supervised regression: the inputs are the "
              "joint positions, velocities and accelerations (q, qd, qdd), the targets the "
              "continuous joint forces u. It needs input-output samples and, for a white- or "
              "grey-box model, the structure of the features.")]
    split = course.get("test") if course else None
    out += [h3("5.1b Are the samples i.i.d.?", "q5-1b"),
            p("No: samples taken along a trajectory are strongly correlated (consecutive samples "
              "2 ms apart) and the excitation covers only part of the state space. So the "
              "evaluation holds out whole trajectories, or the last 30% of a single one, never "
              "a random split." + (f" This run: {split}; held-out RMSE per joint "
                                   f"{vec(course['test_rmse'], 3)} (N, N m, N)."
                                   if course and course.get("test_rmse") else ""))]
    out += [h3("5.1c Features: the model linear in its parameters", "q5-1c"),
            p("With g unknown, the Spinbot's rigid-body dynamics are linear in three parameters; "
              "stacking N samples gives Phi (3N x 3) and y (3N x 1), and theta* = argmin "
              "|y - Phi theta|^2 (solved by SVD on column-scaled Phi)."),
            pre(SPINBOT_PHI)]
    if not course:
        out += _missing_questions(
            [("5.1d", "Least-squares estimate on the course's data"),
             ("5.1e", "Can the masses be read off; is the model plausible?"),
             ("5.1f", "Predicted vs recorded forces")],
            "needs spinbot/course/summary.json (`spinbot identify --course --plot DIR`).")
    if course:
        n = course.get("n_samples")
        out += [h3("5.1d Least-squares estimate on the course's data", "q5-1d"),
                p(f"N = {n} samples: Phi is {3 * n} x 3. Estimate with standard errors "
                  f"(condition number of the scaled Phi {g(course.get('cond'), 3)}):"),
                table(["parameter", "value", "standard error"], _param_rows(course)),
                h3("5.1e Can the masses be read off; is the model plausible?", "q5-1e"),
                p(f"m1 = {g(course['m1'])} kg, m2 = {g(course['m2'])} kg (theta1, theta2), "
                  f"g = theta3 / (theta1 + theta2) = {g(course['g'])} +- "
                  f"{g(course.get('g_stderr'), 2)} m/s^2."),
                ul(course.get("verdicts", []))]
        models = course.get("models") or {course.get("model", "fit"): course}
        rows = [[name, vec(m["rmse"], 3), vec(m.get("test_rmse") or [], 3) or "—",
                 "; ".join(m.get("verdicts", []))] for name, m in models.items()]
        out += [h3("5.1f Predicted vs recorded forces", "q5-1f"),
                p("One figure per joint: the recorded forces and the predictions of the rigid, "
                  "friction and full models, with residuals. RMSE per joint (N, N m, N):"),
                table(["model", "RMSE (all samples)", "held-out RMSE", "verdict"], rows)]
        out += [fig(f, f"5.1f joint {i + 1}: recorded vs predicted (course data)")
                for i, f in enumerate(res.figures("spinbot/course"))]
        support = course.get("term_support") or []
        if support:
            out += [p("Which grey-box terms does the data support? Each term is added alone and "
                      "judged on held-out data:"),
                    table(["term", "max |t|", "held-out RMSE", "supported"],
                          [[t["term"], g(t.get("max_abs_t"), 3), vec(t.get("test_rmse", []), 3),
                            "yes" if t.get("supported") else "no"] for t in support])]
        full = (course.get("models") or {}).get("full")
        rotor = next((t for t in support if t.get("term") == "rotor"), None)
        if full:
            out.append(p(f"With every grey-box term (model `full`) m1 = {g(full['m1'])} kg, "
                         f"m2 = {g(full['m2'])} kg, g = {g(full['g'])} m/s^2, RMSE "
                         f"{vec(full['rmse'], 3)}."
                         + (" The term that matters is the rotor inertia of joint 2 (held-out "
                            f"u2 RMSE {g(course['test_rmse'][1], 3)} -> "
                            f"{g(rotor['test_rmse'][1], 3)} N m): the point-mass model was "
                            "missing it." if rotor and rotor.get("supported")
                            and course.get("test_rmse") else "")))
    out += [h3("5.1g Which other models are worth learning?", "q5-1g"),
            p("Forward dynamics (simulation, model-predictive control), inverse dynamics "
              "(feed-forward and computed-torque control, as here), forward kinematics and its "
              "inverse (task-space control, calibration), and contact or friction models. For "
              "this robot a grey-box inverse dynamics model with the rotor inertia of joint 2 "
              "(and, on real hardware, viscous and Coulomb friction) is the one to learn.")]
    out += _spinbot_synthetic(res)
    return out


def _synthetic_truth(res: Results) -> dict | None:
    """The model parameters the synthetic dataset was simulated with (its metadata)."""
    meta = _synthetic_meta(res)
    return meta.get("params") if meta is not None else None


def _spinbot_synthetic(res: Results) -> list[Block]:
    out = [h3("Check: recovering the parameters a simulation was built with")]
    syn = res.json("spinbot/synthetic/summary.json")
    if syn is None:
        return out + [missing("No grey-box identification of simulated data "
                              "(spinbot/synthetic/summary.json is missing).")]
    truth = _synthetic_truth(res)
    params = syn.get("parameters") or {}
    rows = []
    if truth:
        known = {"m1": truth.get("m1"), "m2": truth.get("m2"),
                 "(m1+m2)g": (truth["m1"] + truth["m2"]) * truth["g"]
                 if None not in (truth.get("m1"), truth.get("m2"), truth.get("g")) else None,
                 "I2": truth.get("rotor_inertia")}
        for j in range(3):
            for key, name in (("damping", "b"), ("friction", "F")):
                vals = truth.get(key)
                if vals is not None:
                    known[f"{name}{j + 1}"] = vals[j]
        for name, d in params.items():
            t = known.get(name)
            z = ((d["value"] - t) / d["stderr"]) if (t is not None and d["stderr"]) else None
            rows.append([name, g(t, 6) if t is not None else "—", g(d["value"], 6),
                         g(d["stderr"], 3), g(z, 2)])
        out.append(p(f"`spinbot generate` simulated {syn.get('n_samples')} samples with known "
                     "damping, friction and rotor inertia (and force noise); `spinbot identify "
                     f"--model {syn.get('model')}` recovers them (error in standard errors):"))
        out.append(table(["parameter", "simulated", "identified", "standard error",
                          "error / s.e."], rows))
    else:
        out.append(table(["parameter", "identified", "standard error"], _param_rows(syn)))
    out.append(p(f"RMSE per joint {vec(syn['rmse'], 3)}; held-out {vec(syn.get('test_rmse', []), 3)} "
                 f"({syn.get('test', '')})."))
    if res.exists("spinbot/synthetic.mp4"):
        out.append(link("spinbot/synthetic.mp4", "video of the simulated dataset"))
    return out


# ---------------------------------------------------------------------------- 5.2
ACTIONS = ("down", "right", "up", "left", "stay")
ARROWS = {"down": "v", "right": ">", "up": "^", "left": "<", "stay": "o"}


def _policy_grid(summary: dict) -> str:
    names = summary.get("actions") or list(ACTIONS)
    return "\n".join(" ".join(ARROWS.get(names[a], "?") for a in row) for row in summary["policy"])


def _grid_unless_figure(res: Results, folder: str, title: str, summary: dict) -> list[Block]:
    """The policy as text when the run has no policy figure."""
    if f"{folder}/policy.png" in res.figures(folder):
        return []
    return [pre(f"{title} (v down, > right, ^ up, < left, o stay):\n" + _policy_grid(summary))]


def _two(res: Results, folder: str, q: str, names: tuple[str, ...]) -> list[Block]:
    """The named figures of a gridworld run folder (policy and values)."""
    have = set(res.figures(folder))
    return [fig(f"{folder}/{n}", f"{q} {Path(n).stem.replace('_', ' ')}") for n in names
            if f"{folder}/{n}" in have]


def _runs(horizons, names, ties) -> list[list]:
    """Rows of consecutive horizons with the same action and tie count: 'T1-T2', action, ties."""
    rows: list[list] = []
    for t, n, k in zip(horizons, names, ties, strict=False):
        if rows and rows[-1][1] == n and rows[-1][2] == k:
            rows[-1][3] = t
        else:
            rows.append([t, n, k, t])
    return [[f"{a}" if a == b else f"{a}-{b}", n, k] for a, n, k, b in rows]


def gridworld(res: Results) -> list[Block]:
    out = [h2("5.2 Gridworld planning", "q5-2")]
    if not res.exists("gridworld"):
        return out + _missing_questions(
            [("5.2a", "Finite horizon T = 15"), ("5.2b", "The policy with the steps left"),
             ("5.2c", "Discounted, gamma = 0.8"), ("5.2d", "Noisy actions"),
             ("5.2e", "Policy iteration; an unknown model")],
            "results/gridworld is missing (make demo runs scripts/demo-gridworld.sh).")
    a = res.json("gridworld/a_finite_T15/summary.json")
    out.append(h3("5.2a Finite horizon T = 15, deterministic actions", "q5-2a"))
    if a:
        v = a["values"]
        vmax = max(max(r) for r in v)
        out += [p(f"Finite-horizon value iteration, 15 rewards to collect. The largest value is "
                  f"{g(vmax, 6)}" + (" = 15 x 1000: the toy, where the robot stays and collects "
                                     "1000 per step" if abs(vmax - 15000) < 1e-6 else "")
                  + ". From most cells the policy heads for the toy. Action counts over the "
                  f"{sum(a['action_counts'].values())} cells: "
                  + ", ".join(f"{k} {n}" for k, n in a["action_counts"].items()) + "."),
                *_grid_unless_figure(res, "gridworld/a_finite_T15", "policy with 15 steps left", a)]
        out += _two(res, "gridworld/a_finite_T15", "5.2a", ("policy.png", "values_mesh.png"))
    else:
        out.append(missing("gridworld/a_finite_T15/summary.json is missing."))
    out.append(h3("5.2b The policy with the steps left; the robot at (9,4)", "q5-2b"))
    steps = res.figures("gridworld/a_finite_T15")
    out += [fig(f, "5.2b the optimal action with k steps left") for f in steps
            if f.endswith("policy_steps.png")]
    hz = res.json("gridworld/a_horizon_9_4.json")
    if hz:
        names = hz["action_names"]
        change = [hz["horizons"][i] for i in range(1, len(names)) if names[i] != names[i - 1]]
        out += [p(f"State (9,4) (rows and columns from 1), the dirt cell beside the cat: "
                  f"the optimal action for T = {hz['horizons'][0]}..{hz['horizons'][-1]} steps "
                  "left. " + (f"It changes at T = {', '.join(map(str, change))}: "
                              f"{names[0]} before, {names[-1]} after. With enough rewards left "
                              "the toy's 1000 per step pays for crossing the cat (-3000); with "
                              "fewer, staying on the dirt (35 per step) is best."
                              if change else "It never changes.")),
                table(["T (steps left)", "action", "optimal actions (ties)"],
                      _runs(hz["horizons"], names, hz.get("n_optimal") or [""] * len(names)))]
    else:
        out.append(missing("gridworld/a_horizon_9_4.json is missing."))
    c = res.json("gridworld/c_gamma08/summary.json")
    out.append(h3("5.2c Discounted, gamma = 0.8", "q5-2c"))
    if c:
        st = c["settings"]
        vmax = max(max(r) for r in c["values"])
        out += [p(f"Value iteration converged in {st.get('iterations')} iterations to a Bellman "
                  f"residual of {g(st.get('bellman_residual'), 2)}. Discounting makes far rewards "
                  f"worth less: the largest value is {g(vmax, 6)}"
                  + (" = 1000 / (1 - 0.8), the toy's reward forever" if abs(vmax - 5000) < 1e-3
                     else "") + "; the policy heads for the toy along safe paths."),
                *_grid_unless_figure(res, "gridworld/c_gamma08", "policy, gamma = 0.8", c)]
        out += _two(res, "gridworld/c_gamma08", "5.2c", ("policy.png", "values_mesh.png"))
    else:
        out.append(missing("gridworld/c_gamma08/summary.json is missing."))
    d = res.json("gridworld/d_noisy_T15/summary.json")
    out.append(h3("5.2d Noisy actions, T = 15", "q5-2d"))
    if d:
        counts = d["action_counts"]
        top = max(counts, key=counts.get)
        out += [p("With probability 0.7 the intended move, 0.1 each perpendicular move and 0.1 no "
                  "move; 'stay' is deterministic. Action counts with 15 steps left: "
                  + ", ".join(f"{k} {n}" for k, n in sorted(counts.items(), key=lambda kv: -kv[1]))
                  + f". The most common action is {top}: every move can slip sideways, and most "
                  "cells border a danger cell worth -1e5, so one slip costs more than anything "
                  "the apartment offers; staying on dirt collects 35 per step for sure. Only near "
                  "the toy is moving worth the risk."),
                *_grid_unless_figure(res, "gridworld/d_noisy_T15", "policy, noisy, 15 steps left",
                                     d)]
        out += _two(res, "gridworld/d_noisy_T15", "5.2d", ("policy.png", "values.png"))
    else:
        out.append(missing("gridworld/d_noisy_T15/summary.json is missing."))
    e = res.json("gridworld/e_policy_iteration/summary.json")
    q = res.json("gridworld/e_qlearning/summary.json")
    out.append(h3("5.2e Policy iteration; an unknown model", "q5-2e"))
    if e:
        st = e["settings"]
        same = c is not None and e["policy"] == c["policy"]
        out.append(p(f"Policy iteration (exact evaluation by a sparse solve) converged in "
                     f"{st.get('iterations')} iterations, Bellman residual "
                     f"{g(st.get('bellman_residual'), 2)}; its policy is "
                     + ("the same as value iteration's (every cell)." if same else
                        "not identical to value iteration's in every cell (ties aside)." if c
                        else "(value iteration's result is missing for comparison).")
                     + " Policy iteration needs few, expensive iterations (a linear solve "
                     "each); value iteration many cheap ones."))
    else:
        out.append(missing("gridworld/e_policy_iteration/summary.json is missing."))
    if q:
        if c:
            cells = [(i, j) for i, r in enumerate(c["policy"]) for j in range(len(r))]
            agree = sum(q["policy"][i][j] == c["policy"][i][j] for i, j in cells)
            ag = f" Its greedy policy agrees with value iteration's in {agree} of {len(cells)} cells."
        else:
            ag = ""
        out.append(p("Without the transition model, model-free reinforcement learning: "
                     "Q-learning from sampled transitions only (`--method qlearning`)." + ag))
        out += [fig(f, "5.2e Q-learning policy") for f in res.figures("gridworld/e_qlearning")
                if f.endswith("policy.png")]
    bench = res.text("gridworld/bench.txt")
    if bench:
        out += [h3("Speed (gridworld bench)"), pre(bench)]
    return out


# ---------------------------------------------------------------------------- 5.3 / 5.4
NATURAL = ("The Fisher information of the diagonal Gaussian is diag(1/sigma^2) for mu and "
           "diag(2/sigma^2) for sigma, so the natural gradient is g_mu sigma^2 and "
           "g_sigma sigma^2 / 2: invariant to the parameterization, with a step that follows "
           "the exploration scale. With sigma fixed at 10 it is the vanilla gradient times 100: "
           "natural alpha 0.004 is vanilla alpha 0.4.")

THROWER_LABELS = {
    "b_alpha0.1_nobaseline": "(b) alpha 0.1, no baseline",
    "c_alpha0.1_baseline": "(c) alpha 0.1, mean baseline",
    "d_alpha0.2_baseline": "(d) alpha 0.2, mean baseline",
    "d_alpha0.4_baseline": "(d) alpha 0.4, mean baseline",
    "e_alpha0.4_learned_sigma": "(e) alpha 0.4, learned sigma",
    "e_alpha0.4_learned_sigma_slow": "(e') alpha 0.4, learned sigma, alpha_sigma 0.01",
}


def _label(key: str, s: dict) -> str:
    return THROWER_LABELS.get(key) or s.get("name") or key


def _ci(s: dict) -> list | None:
    ci = s.get("final_ci95") or s.get("final_ci")
    return ci if ci and len(ci) == 2 and None not in ci else None


def _conf_rows(configs: dict) -> list[list[str]]:
    rows = []
    for key, s in configs.items():
        ci = _ci(s)
        ci_text = f"[{g(ci[0], 4)}, {g(ci[1], 4)}]" if ci else "—"
        div = s.get("diverged_trials", s.get("diverged"))
        trials = (s.get("config") or {}).get("trials", s.get("trials"))
        rows.append([_label(key, s), g(s.get("final_mean_return"), 4), ci_text,
                     f"{div} of {trials}" if trials is not None and div is not None else g(div),
                     g(s.get("best_return"), 4)])
    return rows


def thrower(res: Results) -> list[Block]:
    out = [h2("5.3 Ball throwing: DMPs and episodic policy search", "q5-3")]
    out += [h3("5.3a Gradient of the log density", "q5-3a"),
            p("For the search distribution N(theta | mu, diag sigma^2):"),
            pre("d/dmu_d    log N = (theta_d - mu_d) / sigma_d^2\n"
                "d/dsigma_d log N = ((theta_d - mu_d)^2 - sigma_d^2) / sigma_d^3\n\n"
                "g = 1/N sum_i grad log N(theta_i) (R_i - b)"),
            p("(tested against finite differences); b = 0 without a baseline, the mean return "
              "with one.")]
    hw = res.json("thrower/homework/summary.json")
    if hw is None:
        out.append(missing("No policy-search results: thrower/homework/summary.json is missing "
                           "(make demo runs `thrower homework --out results/thrower/homework`). "
                           "The answers 5.3b-e need it."))
        out += _missing_questions(
            [("5.3b", "Policy gradient without a baseline"),
             ("5.3c", "With the mean return as baseline"), ("5.3d", "Learning rates"),
             ("5.3e", "Learning sigma too")], "needs thrower/homework/summary.json.")
        out += [h3("5.3f Natural gradient", "q5-3f"), p(NATURAL)]
    else:
        proto = hw.get("protocol", {})
        configs = hw["configurations"]
        out += [p(f"Protocol of this run: {proto.get('trials')} trials x "
                  f"{proto.get('iterations')} iterations x {proto.get('episodes')} episodes, "
                  f"mu_0 = {g(proto.get('mu0'))}, sigma = {g(proto.get('sigma0'))}, master seed "
                  f"{proto.get('seed')}. Final iteration's average return, mean over trials with "
                  "a 95% Student-t interval:"),
                table(["configuration", "final mean return", "95% CI", "diverged",
                       "best episode"], _conf_rows(configs))]
        figs = dict((Path(f).name, f) for f in res.figures("thrower/homework"))

        def answer(q, title, text, name):
            blocks = [h3(f"{q} {title}", "q" + q.replace(".", "-")), p(text)]
            if name in figs:
                blocks.append(fig(figs[name], f"{q} {title}"))
            return blocks

        def final(key):
            s = configs.get(key)
            return g(s.get("final_mean_return"), 4) if s else "—"

        def width(key):
            ci = _ci(configs.get(key) or {})
            return g(ci[1] - ci[0], 3) if ci else "—"

        def better(a, b):
            ra = (configs.get(a) or {}).get("final_mean_return")
            rb = (configs.get(b) or {}).get("final_mean_return")
            return ra is not None and (rb is None or ra > rb)

        def diverged(key):
            c = configs.get(key) or {}
            return c.get("diverged_trials", 0), (c.get("config") or {}).get("trials")

        out += answer("5.3b", "Policy gradient without a baseline",
                      f"Final mean return {final('b_alpha0.1_nobaseline')} (95% CI width "
                      f"{width('b_alpha0.1_nobaseline')}; {diverged('b_alpha0.1_nobaseline')[0]} "
                      "trials diverged). Every sample's term is weighted by its raw return, about "
                      "-2e5 at the start, so the gradient estimate carries noise of that size: "
                      "the updates are huge and erratic, and trials end far apart.",
                      "b_no_baseline.png")
        out += answer("5.3c", "With the mean return as baseline",
                      f"Final mean return {final('c_alpha0.1_baseline')} (CI width "
                      f"{width('c_alpha0.1_baseline')}) against {final('b_alpha0.1_nobaseline')} "
                      f"(width {width('b_alpha0.1_nobaseline')}) without. Subtracting the mean "
                      "return keeps the estimate unbiased and removes the common offset of the "
                      "returns, so the trials agree (a narrower interval)"
                      + ("." if better("c_alpha0.1_baseline", "b_alpha0.1_nobaseline") else
                         "; at this run's length it has not yet overtaken (b) on the mean."),
                      "c_baseline.png")
        rates = [(k, configs[k].get("final_mean_return")) for k in
                 ("c_alpha0.1_baseline", "d_alpha0.2_baseline", "d_alpha0.4_baseline")
                 if k in configs]
        best_rate = max((r for r in rates if r[1] is not None), key=lambda r: r[1], default=None)
        out += answer("5.3d", "Learning rates",
                      "Final mean return with the mean baseline: "
                      + ", ".join(f"alpha {k.split('alpha')[1].split('_')[0]}: {g(v, 4)}"
                                  for k, v in rates) + "."
                      + (f" The best here is alpha {best_rate[0].split('alpha')[1].split('_')[0]}."
                         if best_rate else "")
                      + " Larger steps move faster towards the plateau; the plateau itself is "
                      "set by the exploration noise, since sigma stays fixed.",
                      "d_learning_rates.png")
        n_div, n_tr = diverged("e_alpha0.4_learned_sigma")
        out += answer("5.3e", "Learning sigma too",
                      f"Learning sigma with the same step as mu: {n_div} of {n_tr} trials "
                      f"diverged (final mean {final('e_alpha0.4_learned_sigma')}). With returns "
                      "of size 1e5 the raw sigma gradient is as large and as noisy as mu's, so "
                      "sigma jumps and the search blows up (detected and reported, not a crash). "
                      "With its own smaller step (alpha_sigma 0.01) it is stable: final mean "
                      f"{final('e_alpha0.4_learned_sigma_slow')} against "
                      f"{final('d_alpha0.4_baseline')} with sigma fixed.", "e_learned_sigma.png")
        nat = next((k for k in configs if "natural" in k), None)
        rn = (configs.get(nat) or {}).get("final_mean_return")
        rv = (configs.get("d_alpha0.4_baseline") or {}).get("final_mean_return")
        same = rn is not None and rv is not None and math.isclose(rn, rv, rel_tol=1e-9)
        out += [h3("5.3f Natural gradient", "q5-3f"),
                p(NATURAL + (f" In this run ({_label(nat, configs[nat])}): final mean return "
                             f"{final(nat)}" + (", the same as vanilla alpha 0.4, as it must be."
                                                if same else ".") if nat else ""))]
        if "compare_methods.png" in figs:
            out.append(fig(figs["compare_methods.png"], "all methods compared"))
        best = hw.get("best") or {}
        out.append(p(f"Best throw of the run: R = {g(best.get('return'), 4)} "
                     f"({best.get('configuration')})."))
        bt = res.text("thrower/best_throw.txt")
        if bt:
            out.append(pre(bt))
        for v, label in (("thrower/best_throw.mp4", "video of the best throw"),
                         ("thrower/learning.mp4", "video: throws over the iterations")):
            if res.exists(v):
                out.append(link(v, label))
        bench = res.text("thrower/bench.txt")
        if bench:
            out += [h3("Speed (thrower bench)"), pre(bench)]
        t = hw.get("timing_s") or {}
        if t:
            out.append(p(f"Timing: homework sweep {g(t.get('homework_sweep'), 3)} s "
                         f"({t.get('rollouts_homework')} rollouts), method comparison "
                         f"{g(t.get('comparison'), 3)} s."))
    out += _exploration(res)
    return out


def _missing_questions(questions, why: str) -> list[Block]:
    out = []
    for q, title in questions:
        out += [h3(f"{q} {title}", "q" + q.replace(".", "-")), missing(f"{q}: {why}")]
    return out


def _exploration(res: Results) -> list[Block]:
    out = [h2("5.4 Exploration", "q5-4"),
           h3("5.4a Parameter space vs action space", "q5-4a"),
           p("Parameter-space exploration perturbs theta once per episode: each rollout is a "
             "smooth, reproducible trajectory and the return is a function of theta alone, so "
             "few samples give a usable gradient. Action-space exploration adds noise at every "
             "time step: jerky trajectories that the PD controller and the arm's inertia filter, "
             "a return that varies even for the same theta, and credit assigned over 100 noisy "
             "steps, so its estimates are far noisier.")]
    ex = res.json("thrower/exploration/exploration.json")
    if ex is None:
        return out + [missing("thrower/exploration/exploration.json is missing (make demo runs "
                              "`thrower explore`).")]
    finals = {k[len("final_mean_return_"):]: v for k, v in ex.items()
              if k.startswith("final_mean_return_")}
    rows = [[name, g(v, 4)] for name, v in finals.items()]
    spread = ex.get("spread_at_start") or {}
    out.append(p(f"Same REPS update (KL bound {g(ex.get('epsilon'))}), {ex.get('trials')} trials "
                 f"x {ex.get('episodes')} episodes per iteration; final mean return by "
                 "exploration space:"))
    out.append(table(["exploration", "final mean return"], rows))
    par, act = finals.get("parameter"), finals.get("action")
    if par is not None and act is not None:
        out.append(p("In this run parameter-space exploration " +
                     ("learned faster" if par > act else "did not learn faster") +
                     f" ({g(par, 4)} against {g(act, 4)} for action-space noise of "
                     f"{g(ex.get('action_noise_rad'), 3)} rad per step)."))
    if spread:
        out.append(p("Spread of the ball's final position over the first iteration's episodes "
                     "(std of x, z in m): "
                     + "; ".join(f"{k}: {g(s.get('std_x_m'), 3)}, {g(s.get('std_z_m'), 3)}"
                                 for k, s in spread.items()) + "."))
    out += [fig(f, "5.4a parameter vs action space") for f in res.figures("thrower/exploration")]
    return out


# ---------------------------------------------------------------------------- at a glance
def glance(res: Results) -> list[Block]:
    """The headline numbers, one row per part (rows whose results are missing are left out)."""
    rows = []
    c = res.json("spinbot/course/summary.json")
    if c:
        rows.append(["5.1d-e", "course data, rigid model",
                     f"m1 = {g(c['m1'])} kg, m2 = {g(c['m2'])} kg, g = {g(c['g'])} m/s^2; RMSE "
                     f"{vec(c['rmse'], 3)}"])
        full = (c.get("models") or {}).get("full")
        if full:
            rows.append(["5.1f", "course data, grey-box model",
                         f"m1 = {g(full['m1'])} kg, m2 = {g(full['m2'])} kg, g = "
                         f"{g(full['g'])} m/s^2; RMSE {vec(full['rmse'], 3)}"])
    hz = res.json("gridworld/a_horizon_9_4.json")
    if hz:
        names = hz["action_names"]
        ch = [hz["horizons"][i] for i in range(1, len(names)) if names[i] != names[i - 1]]
        after = names[hz["horizons"].index(ch[0])] if ch else None
        rows.append(["5.2b", "state (9,4)", f"{names[0]} until T = {ch[0] - 1}, then {after}"
                     if ch else f"{names[0]} for every T"])
    d = res.json("gridworld/d_noisy_T15/summary.json")
    if d:
        counts = d["action_counts"]
        top = max(counts, key=counts.get)
        rows.append(["5.2d", "noisy, T = 15", f"most common action {top} ({counts[top]} of "
                     f"{sum(counts.values())} cells)"])
    hw = res.json("thrower/homework/summary.json")
    if hw:
        conf = hw["configurations"]
        done = {k: v for k, v in conf.items() if v.get("final_mean_return") is not None}
        if done:
            k = max(done, key=lambda k: done[k]["final_mean_return"])
            rows.append(["5.3", "best final mean return",
                         f"{g(done[k]['final_mean_return'], 4)} ({_label(k, done[k])})"])
        best = hw.get("best") or {}
        rows.append(["5.3", "best throw", f"R = {g(best.get('return'), 4)} "
                     f"({best.get('configuration')})"])
    ex = res.json("thrower/exploration/exploration.json")
    if ex:
        rows.append(["5.4a", "final mean return", f"parameter space "
                     f"{g(ex.get('final_mean_return_parameter'), 4)}, action space "
                     f"{g(ex.get('final_mean_return_action'), 4)}"])
    if not rows:
        return [missing("No results found in this folder: run `make demo` first.")]
    return [h2("At a glance", "glance"), table(["question", "what", "this run"], rows)]


# ---------------------------------------------------------------------------- provenance
def provenance(res: Results) -> list[Block]:
    out = [h2("Provenance", "provenance")]
    runs = sorted(res.root.rglob("run.json"))
    rows = []
    for f in runs:
        rel = f.relative_to(res.root).parent.as_posix()
        d = res.json(f.relative_to(res.root).as_posix()) or {}
        cmd = d.get("command")
        rows.append([rel, " ".join(cmd) if isinstance(cmd, list) else str(cmd or "—"),
                     g(d.get("seconds"), 3), d.get("started", "—"),
                     ", ".join(f"{k} {v}" for k, v in (d.get("versions") or {}).items()
                               if k in ("hw5-robot-learning", "mujoco", "numpy"))])
    if rows:
        out += [p("Each run folder's record (run.json): the command, its wall time and versions."),
                table(["run folder", "command", "seconds", "started", "versions"], rows)]
        first = res.json(runs[0].relative_to(res.root).as_posix()) or {}
        mach = first.get("machine")
        if mach:
            out.append(p("Machine: " + ", ".join(f"{k} {v}" for k, v in mach.items()) + "."))
    else:
        out.append(missing("No run.json records in this results folder (older tools): the "
                           "versions below are those of the environment that wrote the report."))
    seeds = []
    hw = res.json("thrower/homework/summary.json")
    if hw and isinstance(hw.get("protocol"), dict):
        seeds.append(f"thrower homework master seed {hw['protocol'].get('seed')}")
    q = res.json("gridworld/e_qlearning/summary.json")
    if q and isinstance(q.get("settings"), dict):
        seeds.append(f"gridworld Q-learning seed {q['settings'].get('seed')}")
    truth_meta = _synthetic_meta(res)
    if truth_meta:
        seeds.append(f"spinbot synthetic dataset seed {truth_meta.get('config', {}).get('seed')}")
    if seeds:
        out.append(p("Seeds: " + "; ".join(seeds) + "."))
    from robokit import provenance as prov

    out.append(p("Report written " + time.strftime("%Y-%m-%d %H:%M:%S %Z") + " with "
                 + ", ".join(f"{k} {v}" for k, v in prov.versions().items() if v) + "; machine "
                 + ", ".join(f"{k} {v}" for k, v in prov.machine().items()) + "."))
    if res.problems:
        out += [p("Files that could not be read:"), ul(res.problems)]
    return out


def _synthetic_meta(res: Results) -> dict | None:
    f = res.path("spinbot/synthetic.npz")
    if not f.is_file():
        return None
    try:
        import numpy as np

        with np.load(f, allow_pickle=False) as d:
            return json.loads(str(d["meta"]))
    except Exception:  # noqa: BLE001
        return None


# ---------------------------------------------------------------------------- assembly
def build(results: Path, title: str = ReportConfig.title) -> list[Block]:
    """Every block of the report for the results folder ``results``."""
    res = Results(results)
    blocks = [Block("h1", title),
              p(f"Results folder: `{res.root.name}`. Every number and figure below comes from the "
                "files in it; a part whose results are missing says so. Questions: 5.1a-g "
                "(Spinbot model learning), 5.2a-e (gridworld planning), 5.3a-f (ball throwing "
                "by policy search), 5.4a (exploration).")]
    parts = ((glance, "at a glance"), (spinbot, "5.1"), (gridworld, "5.2"),
             (thrower, "5.3 and 5.4"), (provenance, "provenance"))
    for builder, label in parts:
        _section(blocks, builder, res, label)
    return blocks


_INLINE = re.compile(r"`([^`]+)`|\*\*([^*]+)\*\*")


def _inline_html(text: str) -> str:
    out, last = [], 0
    for m in _INLINE.finditer(text):
        out.append(html.escape(text[last:m.start()]))
        if m.group(1) is not None:
            out.append(f"<code>{html.escape(m.group(1))}</code>")
        else:
            out.append(f"<strong>{html.escape(m.group(2))}</strong>")
        last = m.end()
    out.append(html.escape(text[last:]))
    return "".join(out)


def _md_cell(x: Any) -> str:
    return str(x).replace("|", "\\|").replace("\n", " ")


def to_markdown(blocks: list[Block]) -> str:
    lines: list[str] = []
    for b in blocks:
        if b.kind == "h1":
            lines += [f"# {b.text}", ""]
        elif b.kind in ("h2", "h3"):
            lines += [("## " if b.kind == "h2" else "### ") + b.text, ""]
        elif b.kind == "p":
            lines += [b.text, ""]
        elif b.kind == "missing":
            lines += [f"> **Missing:** {b.text}", ""]
        elif b.kind == "list":
            lines += [f"- {x}" for x in b.items] + [""]
        elif b.kind == "table":
            lines.append("| " + " | ".join(_md_cell(h) for h in b.header) + " |")
            lines.append("|" + " --- |" * len(b.header))
            lines += ["| " + " | ".join(_md_cell(c) for c in r) + " |" for r in b.items]
            lines.append("")
        elif b.kind == "fig":
            lines += [f"![{b.text}]({b.src})", ""]
        elif b.kind == "link":
            lines += [f"[{b.text}]({b.src})", ""]
        elif b.kind == "pre":
            lines += ["```", b.text, "```", ""]
    return "\n".join(lines)


CSS = """
body{font:15px/1.5 system-ui,-apple-system,"Segoe UI",Roboto,sans-serif;max-width:60em;
margin:2em auto;padding:0 1em;color:#1b1b1b}
h1{font-size:1.7em;border-bottom:2px solid #ccc;padding-bottom:.2em}
h2{font-size:1.35em;margin-top:2em;border-bottom:1px solid #ddd}
h3{font-size:1.1em;margin-top:1.5em}
table{border-collapse:collapse;margin:.6em 0;font-size:.9em}
th,td{border:1px solid #ccc;padding:.25em .6em;text-align:left;vertical-align:top}
th{background:#f2f2f2}
pre{background:#f7f7f7;border:1px solid #e3e3e3;padding:.6em;overflow-x:auto;font-size:.85em}
code{background:#f2f2f2;padding:0 .2em}
.figs{display:flex;flex-wrap:wrap;gap:1em;align-items:flex-start}
figure{margin:.5em 0;flex:0 1 calc(50% - .5em);min-width:20em}
.figs.one figure{flex:0 1 75%}
figure img{width:100%;height:auto;border:1px solid #eee}
figcaption{font-size:.85em;color:#555}
.missing{background:#fff4e5;border-left:4px solid #f0a030;padding:.4em .8em}
nav a{margin-right:1em}
"""


def _img_src(root: Path, src: str, embed: bool) -> str:
    if not embed:
        return src
    data = (root / src).read_bytes()
    return "data:image/png;base64," + base64.b64encode(data).decode("ascii")


def to_html(blocks: list[Block], root: Path, embed: bool = False) -> str:
    title = next((b.text for b in blocks if b.kind == "h1"), "report")
    nav = [b for b in blocks if b.kind == "h2" and b.anchor]
    body: list[str] = []
    for i, b in enumerate(blocks):
        if b.kind == "fig" and (i == 0 or blocks[i - 1].kind != "fig"):
            n = next((j for j in range(i, len(blocks)) if blocks[j].kind != "fig"), len(blocks)) - i
            body.append('<div class="figs">' if n > 1 else '<div class="figs one">')
        if b.kind == "h1":
            body.append(f"<h1>{_inline_html(b.text)}</h1>")
            body.append("<nav>" + "".join(f'<a href="#{n.anchor}">{html.escape(n.text)}</a>'
                                          for n in nav) + "</nav>")
        elif b.kind in ("h2", "h3"):
            ident = f' id="{b.anchor}"' if b.anchor else ""
            body.append(f"<{b.kind}{ident}>{_inline_html(b.text)}</{b.kind}>")
        elif b.kind == "p":
            body.append(f"<p>{_inline_html(b.text)}</p>")
        elif b.kind == "missing":
            body.append(f'<p class="missing"><strong>Missing:</strong> {_inline_html(b.text)}</p>')
        elif b.kind == "list":
            body.append("<ul>" + "".join(f"<li>{_inline_html(str(x))}</li>" for x in b.items)
                        + "</ul>")
        elif b.kind == "table":
            head = "".join(f"<th>{_inline_html(str(h))}</th>" for h in b.header)
            rows = "".join("<tr>" + "".join(f"<td>{_inline_html(str(c))}</td>" for c in r)
                           + "</tr>" for r in b.items)
            body.append(f"<table><thead><tr>{head}</tr></thead><tbody>{rows}</tbody></table>")
        elif b.kind == "fig":
            src = html.escape(_img_src(root, b.src, embed), quote=True)
            body.append(f'<figure><img src="{src}" alt="{html.escape(b.text, quote=True)}"/>'
                        f"<figcaption>{_inline_html(b.text)}</figcaption></figure>")
            if i + 1 == len(blocks) or blocks[i + 1].kind != "fig":
                body.append("</div>")
        elif b.kind == "link":
            body.append(f'<p><a href="{html.escape(b.src, quote=True)}">'
                        f"{_inline_html(b.text)}</a></p>")
        elif b.kind == "pre":
            body.append(f"<pre>{html.escape(b.text)}</pre>")
    return ("<!DOCTYPE html>\n<html lang=\"en\">\n<head>\n<meta charset=\"utf-8\"/>\n"
            "<meta name=\"viewport\" content=\"width=device-width, initial-scale=1\"/>\n"
            f"<title>{html.escape(title)}</title>\n<style>{CSS}</style>\n</head>\n<body>\n"
            + "\n".join(body) + "\n</body>\n</html>\n")


def write(cfg: ReportConfig) -> tuple[Path, Path]:
    """Write report.html and report.md into the results folder (atomically); their paths."""
    from robokit.atomic import atomic_open

    blocks = build(cfg.results, cfg.title)
    html_path, md_path = cfg.results / "report.html", cfg.results / "report.md"
    with atomic_open(md_path, "w", encoding="utf-8") as fh:
        fh.write(to_markdown(blocks))
    with atomic_open(html_path, "w", encoding="utf-8") as fh:
        fh.write(to_html(blocks, cfg.results, cfg.embed))
    return html_path, md_path


def answered(blocks: list[Block]) -> list[str]:
    """The question labels (5.1a, ...) that have a heading in the report."""
    heads = " ".join(b.text for b in blocks if b.kind in ("h2", "h3"))
    return [q for q in QUESTIONS if q in heads]
