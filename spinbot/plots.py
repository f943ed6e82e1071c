"""Figures for Spinbot identification: one figure per joint (homework 5.1f)."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from robokit.plotting import save, subplots
from spinbot.dataset import Dataset
from spinbot.identification.result import Fit

UNITS = ("N", "N m", "N")


def plot_joints(ds: Dataset, fits: dict[str, Fit], out_dir: str | Path, title: str = "") -> list[str]:
    """Per joint: recorded and predicted force/torque over time (top), residuals (bottom).

    With several trajectories only the first is drawn (time restarts per trajectory).
    """
    out_dir = Path(out_dir)
    first = ds.trajectories()[0]
    sel = ds.select(ds.traj == first)
    t = sel.t
    preds = {name: f.predict(sel) for name, f in fits.items()}
    paths = []
    for j in range(3):
        fig, (ax, axr) = subplots(
            2, 1, figsize=(8, 5.5), sharex=True, gridspec_kw={"height_ratios": [2, 1]}
        )
        ax.plot(t, sel.u[:, j], color="k", lw=2.0, label="recorded")
        for k, (name, u_hat) in enumerate(preds.items()):
            rmse = np.sqrt(np.mean((sel.u[:, j] - u_hat[:, j]) ** 2))
            ax.plot(t, u_hat[:, j], lw=1.3, ls=("--", "-.", ":", "-")[k % 4],
                    label=f"{name} (RMSE {rmse:.3g} {UNITS[j]})")
            axr.plot(t, sel.u[:, j] - u_hat[:, j], lw=1.0, label=name)
        ax.set_ylabel(f"u{j + 1} [{UNITS[j]}]")
        ax.set_title(f"{title} joint {j + 1}: recorded vs predicted".strip())
        ax.legend(fontsize=8, loc="best")
        ax.grid(alpha=0.3)
        axr.axhline(0, color="k", lw=0.5)
        axr.set_ylabel(f"residual [{UNITS[j]}]")
        axr.set_xlabel("time [s]")
        axr.grid(alpha=0.3)
        paths.append(save(fig, out_dir / f"joint{j + 1}.png"))
    return paths


def identification_figures(ds: Dataset, cfg, f: Fit, out_dir: str | Path,
                           title: str = "") -> tuple[list[str], dict]:
    """The figures of one identification (``spinbot identify --plot``): per joint, the rigid,
    friction and full least-squares models and the configured one (``f``), on the data as
    ``cfg`` (an IdentifyConfig) prepares it. Returns (figure paths, {model: fit record})."""
    from spinbot.identification.lsq import fit
    from spinbot.identification.signals import differentiate

    if cfg.differentiate == "savgol":
        ds = differentiate(ds, cfg.savgol_window, cfg.savgol_order)
    label = f.model if f.method == "ls" else f"{f.model} ({f.method})"
    fits = {}
    for name in dict.fromkeys(("rigid", "friction", "full", label)):
        fits[name] = f if name == label else fit(ds, name, coulomb_deadband=cfg.deadband,
                                                    weights=cfg.weights)
    figures = plot_joints(ds, fits, out_dir, title=title)
    return figures, {name: fit.to_dict() for name, fit in fits.items()}
