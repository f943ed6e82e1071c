"""Spinbot's part of the one-page report (5.1a-g): its results layout and section builder.

``LAYOUT`` is the one place that names the files ``make demo`` writes for this domain (relative
to the results folder); ``COMMANDS`` the command that writes each. ``section(page)`` and
``glance(page)`` write into the report's page (see ``robolearn.report.page.Page``; this domain
does not import robolearn: it is handed the page). The verdicts about g and the grey-box terms
are those ``spinbot identify`` computed (its summary's ``verdicts`` and ``term_support``); no
verdict is written here.
"""

from __future__ import annotations

import json

LAYOUT = {
    "course": "spinbot/course/summary.json",
    "course_figures": "spinbot/course",
    "synthetic": "spinbot/synthetic/summary.json",
    "synthetic_data": "spinbot/synthetic.npz",
    "synthetic_video": "spinbot/synthetic.mp4",
}
COMMANDS = {
    "course": "spinbot identify --course --model rigid --plot results/spinbot/course",
    "synthetic": "spinbot identify results/spinbot/synthetic.npz --model full --plot "
                 "results/spinbot/synthetic",
    "synthetic_data": "spinbot generate --out results/spinbot/synthetic.npz ...",
}

PHI = """u = phi(q, qd, qdd) theta,   theta = [m1, m2, (m1 + m2) g]

phi = [[qdd1, qdd1,                        1],
       [0,    2 qd3 qd2 q3 + q3^2 qdd2,     0],
       [0,    qdd3 - q3 qd2^2,              0]]"""


def _param_rows(page, fit: dict) -> list[list[str]]:
    return [[n, page.g(d["value"], 6), page.g(d["stderr"], 3)] for n, d in fit["parameters"].items()]


def _intro(page, course: dict | None) -> None:
    vec = page.vec
    page.h3("5.1a Which learning problem?")
    page.p("Learning an inverse dynamics model is supervised regression: the inputs are the joint "
           "positions, velocities and accelerations (q, qd, qdd), the targets the continuous "
           "joint forces u. It needs input-output samples and, for a white- or grey-box model, "
           "the structure of the features.")
    page.h3("5.1b Are the samples i.i.d.?")
    page.p("No: samples taken along a trajectory are strongly correlated (consecutive samples 2 ms "
           "apart) and the excitation covers only part of the state space. So the evaluation "
           "holds out whole trajectories, or the last 30% of a single one, never a random split."
           + (f" This run: {course['test']}; held-out RMSE per joint {vec(course['test_rmse'], 3)} "
              "(N, N m, N)." if course else ""))
    page.h3("5.1c Features: the model linear in its parameters")
    page.p("With g unknown, the Spinbot's rigid-body dynamics are linear in three parameters; "
           "stacking N samples gives Phi (3N x 3) and y (3N x 1), and theta* = argmin "
           "|y - Phi theta|^2 (solved by SVD on column-scaled Phi).")
    page.pre(PHI)


def _course(page, course: dict) -> None:
    g, vec = page.g, page.vec
    n = course["n_samples"]
    page.h3("5.1d Least-squares estimate on the course's data")
    page.p(f"N = {n} samples: Phi is {3 * n} x 3. Estimate with standard errors (condition number "
           f"of the scaled Phi {g(course['cond'], 3)}):")
    page.table(["parameter", "value", "standard error"], _param_rows(page, course))
    page.h3("5.1e Can the masses be read off; is the model plausible?")
    page.p(f"m1 = {g(course['m1'])} kg, m2 = {g(course['m2'])} kg (theta1, theta2), g = theta3 / "
           f"(theta1 + theta2) = {g(course['g'])} +- {g(course['g_stderr'], 2)} m/s^2. The "
           "verdicts of `spinbot identify`:")
    page.items(course["verdicts"])
    if course.get("noise_std") is not None:
        page.p("The standard errors come from one residual variance per joint (residual std "
               f"{vec(course['noise_std'], 3)} in N, N m, N): g rests on joint 1 alone, so the "
               "rigid model's misfit on joint 2 says nothing about g.")
    models = course["models"]  # rigid, friction, full and the configured model (--plot)
    page.h3("5.1f Predicted vs recorded forces")
    page.p("One figure per joint: the recorded forces and the predictions of the identified "
           "models, with residuals. RMSE per joint (N, N m, N):")
    page.table(["model", "RMSE (all samples)", "verdicts"],
               [[name, vec(m["rmse"], 3), "; ".join(m["verdicts"])] for name, m in models.items()])
    figs = page.figures(LAYOUT["course_figures"])
    page.figs(figs, [f"5.1f joint {i + 1}: recorded vs predicted (course data)"
                     for i in range(len(figs))])
    _terms(page, course)


def _terms(page, course: dict) -> None:
    g, vec = page.g, page.vec
    support = course.get("term_support")
    if support is None:  # only least squares tests the terms (identify --method iv does not)
        return
    page.p("Which grey-box terms does the data support? `spinbot identify` eliminates terms "
           "backwards from the model with every term: a term is kept when its parameters are "
           "jointly significant (Wald test, per-joint Newey-West covariance, 1 % level) and it "
           "lowers some joint's held-out RMSE by at least 5 % (and 0.2 % of that joint's torque "
           "std) without raising another's as much:")
    page.table(["term", "Wald", "p", "held-out RMSE with", "held-out RMSE without", "supported"],
               [[t["term"], g(t["wald"], 3), g(t["p_value"], 2), vec(t["test_rmse"], 3),
                 vec(t["test_rmse_without"], 3), "yes" if t["supported"] else "no"]
                for t in support])
    yes = [t["term"] for t in support if t["supported"]]
    page.p("Supported by this data: " + (", ".join(yes) if yes else "none of the terms") + ".")


def _synthetic(page) -> None:
    g, vec = page.g, page.vec
    page.h3("Check: recovering the parameters a simulation was built with")
    syn = page.need(LAYOUT["synthetic"], COMMANDS["synthetic"])
    truth = _synthetic_meta(page)
    if syn is None:
        return
    if truth is None:
        page.missing(f"`{LAYOUT['synthetic_data']}` is missing: `{COMMANDS['synthetic_data']}` "
                     "writes it (its metadata holds the simulated parameters).")
        return
    known = known_parameters(truth["params"])
    rows = []
    for name, d in syn["parameters"].items():
        t = known.get(name)
        z = (d["value"] - t) / d["stderr"] if t is not None and d["stderr"] else None
        rows.append([name, g(t, 6), g(d["value"], 6), g(d["stderr"], 3), g(z, 2)])
    page.p(f"`spinbot generate` simulated {syn['n_samples']} samples with known damping, friction "
           f"and rotor inertia (and force noise); `spinbot identify --model {syn['model']}` "
           "recovers them (error in standard errors):")
    page.table(["parameter", "simulated", "identified", "standard error", "error / s.e."], rows)
    page.p(f"RMSE per joint {vec(syn['rmse'], 3)}; held-out {vec(syn['test_rmse'], 3)} "
           f"({syn['test']}).")
    if page.exists(LAYOUT["synthetic_video"]):
        page.link(LAYOUT["synthetic_video"], "video of the simulated dataset")


def known_parameters(params: dict) -> dict[str, float]:
    """The identified parameters' true values from a dataset's simulation parameters."""
    known = {"m1": params["m1"], "m2": params["m2"],
             "(m1+m2)g": (params["m1"] + params["m2"]) * params["g"],
             "I2": params["rotor_inertia"]}
    for key, name in (("damping", "b"), ("friction", "F")):
        known.update({f"{name}{j + 1}": v for j, v in enumerate(params[key])})
    return known


def _synthetic_meta(page) -> dict | None:
    """The synthetic dataset's metadata (its simulation parameters and configuration)."""
    f = page.path(LAYOUT["synthetic_data"])
    if not f.is_file():
        return None
    import numpy as np

    with np.load(f, allow_pickle=False) as d:
        return json.loads(str(d["meta"]))


def section(page) -> None:
    page.h2("5.1 Spinbot: model learning", "q5-1")
    course = page.need(LAYOUT["course"], COMMANDS["course"], "5.1b and 5.1d-f")
    _intro(page, course)
    if course is not None:
        _course(page, course)
    else:
        for q in ("5.1d Least-squares estimate on the course's data",
                  "5.1e Can the masses be read off; is the model plausible?",
                  "5.1f Predicted vs recorded forces"):
            page.h3(q)
            page.missing(f"needs `{LAYOUT['course']}`: `{COMMANDS['course']}` writes it.")
    page.h3("5.1g Which other models are worth learning?")
    page.p("Forward dynamics (simulation, model-predictive control), inverse dynamics "
           "(feed-forward and computed-torque control, as here), forward kinematics and its "
           "inverse (task-space control, calibration), and contact or friction models; for this "
           "robot, a grey-box inverse dynamics model with the terms the data supports (5.1f).")
    _synthetic(page)


def glance(page) -> list[list[str]]:
    c = page.json(LAYOUT["course"])
    if c is None:
        return []
    g, vec = page.g, page.vec
    rows = [["5.1d-e", f"course data, {c['model']} model",
             f"m1 = {g(c['m1'])} kg, m2 = {g(c['m2'])} kg, g = {g(c['g'])} m/s^2; RMSE "
             f"{vec(c['rmse'], 3)}"]]
    full = c["models"]["full"]
    rows.append(["5.1f", "course data, grey-box model",
                     f"m1 = {g(full['m1'])} kg, m2 = {g(full['m2'])} kg, g = {g(full['g'])} "
                     f"m/s^2; RMSE {vec(full['rmse'], 3)}"])
    return rows


def seeds(page) -> list[str]:
    meta = _synthetic_meta(page)
    return [f"spinbot synthetic dataset seed {meta['config']['seed']}"] if meta else []
