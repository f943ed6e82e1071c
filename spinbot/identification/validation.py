"""Validation of the statistics by simulation: coverage of the 95 % intervals, and the term
test's false-positive and detection rates over many seeds (the tables of docs/spinbot.md and
the tests that check them)."""

from __future__ import annotations

import dataclasses

import numpy as np

#: torque noise of very different size per joint [N, N m, N]
JOINT_NOISE = (0.02, 3.0, 0.3)
Z95 = 1.959963984540054


def coverage(datasets: int = 300, *, noise=JOINT_NOISE, methods=("ols", "joint", "iv"),
             samples: int = 400, trajectories: int = 2, seed: int = 0,
             iv_datasets: int | None = None) -> dict:
    """Fraction of ``datasets`` synthetic datasets in which each parameter's 95 % interval
    (estimate +- 1.96 s.e.) covers the simulated value, per method.

    The motion is simulated once (``spinbot.generation``, the shipped Spinbot); each dataset
    adds fresh Gaussian torque noise of std ``noise`` per joint (sensor noise does not change
    the motion, so this equals generating with another noise seed, with the design held
    fixed). ``iv_datasets``: fewer datasets for IV, which simulates per iteration."""
    from spinbot.generation import GenerateConfig, generate_dataset
    from spinbot.identification.iv import fit_iv
    from spinbot.identification.lsq import fit

    base = generate_dataset(GenerateConfig(samples=samples, trajectories=trajectories,
                                           seed=seed))
    p = base.meta["params"]
    truth = np.array([p["m1"], p["m2"], (p["m1"] + p["m2"]) * p["g"]])
    rng = np.random.default_rng(seed)
    sigma = np.asarray(noise, dtype=float)
    hits: dict[str, list] = {m: [] for m in methods}
    for k in range(datasets):
        ds = dataclasses.replace(base, u=base.u + rng.normal(size=base.u.shape) * sigma)
        for m in methods:
            if m == "iv":
                if iv_datasets is not None and k >= iv_datasets:
                    continue
                f = fit_iv(ds)
            else:
                f = fit(ds, weights=m, warn=False)
            hits[m].append(np.abs(f.theta - truth) < Z95 * f.stderr)
    return {"parameters": ["m1", "m2", "(m1+m2)g"], "noise": sigma.tolist(),
            "samples": samples, "trajectories": trajectories,
            "coverage": {m: np.mean(h, axis=0).tolist() for m, h in hits.items()},
            "datasets": {m: len(h) for m, h in hits.items()}}


#: the grey-box terms at the magnitudes docs/spinbot.md uses, as generation overrides
PRESENT = {"viscous": {"damping": (0.5, 0.2, 0.3)}, "coulomb": {"friction": (0.5, 0.3, 0.4)},
           "rotor": {"rotor_inertia": 0.05}}
#: how a dataset is logged: (label, GenerateConfig keywords)
LOGS = {
    "logged, noise-free": {},
    "logged, torque noise": {"noise": {"u": 0.05}},
    "logged, chirp, torque noise": {"noise": {"u": 0.05}, "trajectory": "chirp"},
    "positions, noise-free": {"differentiate": "savgol"},
    "positions, noise 1e-5": {"differentiate": "savgol", "noise": {"q": 1e-5, "u": 0.05}},
    "positions, noise 1e-4": {"differentiate": "savgol", "noise": {"q": 1e-4, "u": 0.05}},
}


def term_rates(seeds: int = 20, *, logs=tuple(LOGS), present=(None, *PRESENT),
               samples: int = 1000, trajectories: int = 3, deadband: float = 0.0) -> list[dict]:
    """For each way of logging and each simulated term (None: the rigid Spinbot), the fraction
    of ``seeds`` datasets in which the term test (:func:`~spinbot.identification.termtest.
    term_support`, held-out last trajectory) calls each grey-box term supported."""
    from spinbot.generation import GenerateConfig, generate_dataset
    from spinbot.identification.lsq import split_holdout
    from spinbot.identification.termtest import term_support

    out = []
    for log in logs:
        for term in present:
            calls = []
            for seed in range(seeds):
                ds = generate_dataset(GenerateConfig(
                    samples=samples, trajectories=trajectories, seed=seed,
                    overrides=PRESENT.get(term, {}), **LOGS[log]))
                train, test = split_holdout(ds)
                calls.append({r["term"]: r["supported"]
                              for r in term_support(train, test, coulomb_deadband=deadband)})
            out.append({"log": log, "present": term or "none", "seeds": seeds,
                        "supported": {t: float(np.mean([c[t] for c in calls])) for t in calls[0]}})
    return out
