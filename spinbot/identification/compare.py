"""Least squares against IV on synthetic data whose qd, qdd are derived (Savitzky-Golay)
from noisy positions (``spinbot compare``)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from robokit.config import check_fields, option
from robokit.errors import InputError
from spinbot import sensors
from spinbot.identification.iv import fit_iv
from spinbot.identification.lsq import fit


def _floats_list(text: str) -> tuple[float, ...]:
    from robokit.config import floats

    return tuple(floats(text, None, "noise"))


@dataclass(frozen=True)
class CompareConfig:
    """``spinbot compare``: least squares against IV (rigid model) on synthetic data whose
    qd, qdd are derived (Savitzky-Golay) from noisy positions; optionally the simulated robot
    has friction the identified model lacks."""

    noise: tuple[float, ...] = option((1e-4, 5e-4, 1e-3), parse=_floats_list, unit="m, rad",
                                      metavar="S1,S2,...", finite=True, low=0,
                                      help="position noise levels (std)")
    seeds: int = option(5, integer=True, low=1, help="datasets (seeds 0..N-1) per noise level")
    samples: int = option(5000, unit="samples", integer=True, low=1,
                          help="samples per trajectory")
    trajectories: int = option(4, integer=True, low=1, help="trajectories per dataset")
    savgol_window: int = option(21, unit="samples", integer=True, help="Savitzky-Golay window, odd")
    savgol_order: int = option(3, integer=True, help="Savitzky-Golay polynomial order")
    unmodelled_damping: tuple[float, float, float] = option(
        (0.0, 0.0, 0.0), n=3, finite=True, low=0, unit="N s/m, N m s/rad, N s/m",
        help="viscous friction of the simulated robot that the identified (rigid) model lacks")
    unmodelled_friction: tuple[float, float, float] = option(
        (0.0, 0.0, 0.0), n=3, finite=True, low=0, unit="N, N m, N",
        help="Coulomb friction of the simulated robot that the identified (rigid) model lacks")

    def __post_init__(self):
        check_fields(self)
        if not self.noise:
            raise InputError("--noise needs at least one level")
        sensors.check_savgol(self.savgol_window, self.savgol_order)


def compare_methods(cfg: CompareConfig, progress: bool = False) -> dict:
    """For each noise level and seed: generate, identify by LS and IV, and express the errors
    of m1, m2 and g in units of each method's own standard errors (|z| = |error| / s.e.; an
    honest method has |z| mostly below 2 or 3)."""
    from robokit.config import to_dict
    from spinbot.generation import GenerateConfig, generate_dataset

    rows = []
    total = len(cfg.noise) * cfg.seeds
    bar = None
    if progress:
        from tqdm import tqdm

        bar = tqdm(total=total, unit="dataset", desc="compare")
    for sigma in cfg.noise:
        for seed in range(cfg.seeds):
            ds = generate_dataset(GenerateConfig(
                samples=cfg.samples, trajectories=cfg.trajectories, seed=seed,
                noise={"q": sigma}, differentiate="savgol", savgol_window=cfg.savgol_window,
                savgol_order=cfg.savgol_order, overrides=_overrides(cfg)))
            p = ds.meta["params"]
            truth = np.array([p["m1"], p["m2"], p["g"]])
            row = {"noise": sigma, "seed": seed}
            for name, f in (("ls", fit(ds)), ("iv", fit_iv(ds))):
                est = np.array([f.m1, f.m2, f.g])
                se = np.array([f.stderr[0], f.stderr[1], f.g_stderr])
                err = est - truth
                row[name] = {"estimate": est.tolist(), "stderr": se.tolist(),
                             "converged": f.info.get("converged", True),
                             "rel_error": (err / truth).tolist(),
                             "z": (err / se).tolist(),
                             "iterations": f.info.get("iterations")}
            rows.append(row)
            if bar is not None:
                bar.update()
    if bar is not None:
        bar.close()
    summary = []
    for sigma in cfg.noise:
        sel = [r for r in rows if r["noise"] == sigma]
        entry = {"noise": sigma}
        for name in ("ls", "iv"):
            z = np.abs(np.array([r[name]["z"] for r in sel]))
            rel = np.abs(np.array([r[name]["rel_error"] for r in sel]))
            entry[name] = {"mean_abs_z": z.mean(axis=0).tolist(),
                           "max_abs_z": z.max(axis=0).tolist(),
                           "mean_abs_rel_error": rel.mean(axis=0).tolist(),
                           "coverage_95": (z < 1.96).mean(axis=0).tolist()}
        summary.append(entry)
    return {"config": to_dict(cfg),
            "parameters": ["m1", "m2", "g"], "summary": summary, "runs": rows}


def _overrides(cfg: CompareConfig) -> dict:
    out = {}
    if any(cfg.unmodelled_damping):
        out["damping"] = tuple(cfg.unmodelled_damping)
    if any(cfg.unmodelled_friction):
        out["friction"] = tuple(cfg.unmodelled_friction)
    return out
