"""What ``gridworld solve`` shows and writes: text for a terminal, strict JSON, .npz/.json files.

Maps that fit a screen are printed in full (policy arrows and values); larger maps get a
summary (action counts, value range, ties, the best cell) and their grids go to ``--out``.
"""

from __future__ import annotations

import contextlib
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import numpy as np

from gridworld.config import JSON_MAX_CELLS
from gridworld.mdp import ACTIONS
from gridworld.problem import TIE_RULE, Solution
from robokit import memory
from robokit.atomic import (
    atomic_open,
    atomic_path,
    check_writable,
    describe_os_error,
    dumps,
    to_jsonable,
)
from robokit.config import to_dict
from robokit.errors import InputError

ARROW_TEXT = {0: "v", 1: ">", 2: "^", 3: "<", 4: "o"}
#: a grid is printed in full when it fits this many lines and characters per line
SCREEN_ROWS, SCREEN_COLS = 60, 120
_VALUE_WIDTH = 10  # characters per printed value


def strict(obj: Any) -> Any:
    """``obj`` as strict JSON values: numpy types converted, non-finite numbers None."""
    return to_jsonable(obj)


def settings(sol: Solution) -> dict:
    """Every configuration field, plus what the solver reported."""
    cfg = sol.config
    out = {"map": sol.model.map_name, "shape": list(sol.shape), "stochastic": sol.model.stochastic,
           "noise": vars(sol.mdp.noise) if sol.mdp.noise else None,
           "rewards_override": dict(sol.model.rewards), "method": cfg.method,
           "tie_rule": TIE_RULE,
           "config": {"model": to_dict(sol.model), "solve": to_dict(cfg)}}
    if cfg.finite:
        out.update(horizon=cfg.horizon, steps_left=sol.steps_left)
    else:
        out.update(gamma=cfg.gamma, iterations=sol.iterations, bellman_residual=sol.residual,
                   converged=sol.converged, not_converged_reason=sol.reason,
                   seed=cfg.seed if cfg.method == "qlearning" else None)
    return out


def action_counts(policy: np.ndarray) -> dict[str, int]:
    counts = np.bincount(np.asarray(policy).ravel(), minlength=len(ACTIONS))
    return {ACTIONS[a]: int(c) for a, c in enumerate(counts)}


def summary(sol: Solution, grids: bool = True) -> dict:
    """The JSON object of ``solve --json`` (``grids``: with the map rows, values, policy and
    ties)."""
    out = {"settings": settings(sol), "actions": list(ACTIONS),
           "action_counts": action_counts(sol.policy), "n_ties": int((sol.n_optimal > 1).sum())}
    if grids:
        out.update(grid=["".join(row) for row in sol.grid], values=sol.values,
                   policy=sol.policy.astype(int), ties=sol.ties)
    return strict(out)


def check_json_size(shape: tuple[int, int], what: str) -> None:
    cells = shape[0] * shape[1]
    if cells > JSON_MAX_CELLS:
        raise InputError(f"{what}: the {shape[0]} x {shape[1]} map has {cells:,} cells; JSON holds "
                         f"whole grids up to {JSON_MAX_CELLS:,}: use --out FILE.npz")


def fits_screen(shape: tuple[int, int], width: int) -> bool:
    rows, cols = shape
    return rows <= SCREEN_ROWS and 2 + width * cols <= SCREEN_COLS


def text(sol: Solution) -> str:
    """Terminal output: the whole grids when they fit a screen, else a summary."""
    cfg = sol.config
    lines = []
    if cfg.finite:
        desc = f"T = {cfg.horizon}, {sol.steps_left} steps left"
    else:
        desc = (f"gamma = {cfg.gamma}, {sol.iterations} iterations, residual "
                f"{sol.residual:.2e}" + ("" if sol.converged else " (NOT converged)"))
    rows, cols = sol.shape
    lines.append(f"{sol.model.map_name} ({rows} x {cols}, "
                 f"{'noisy' if sol.model.stochastic else 'deterministic'}), {cfg.method}: {desc}")
    if fits_screen(sol.shape, 2):
        lines.append("policy (v down, > right, ^ up, < left, o stay; * = tie):")
        for r, row in enumerate(sol.policy):
            lines.append("  " + " ".join(ARROW_TEXT[int(x)] + ("*" if sol.n_optimal[r, c] > 1
                                                              else " ")
                                         for c, x in enumerate(row)))
    if fits_screen(sol.shape, _VALUE_WIDTH):
        lines.append("values:")
        for row in sol.values:
            lines.append("  " + " ".join(f"{x:9.4g}" for x in row))
    if not fits_screen(sol.shape, _VALUE_WIDTH):
        v = sol.values
        best = np.unravel_index(int(np.argmax(v)), v.shape)
        worst = np.unravel_index(int(np.argmin(v)), v.shape)
        lines.append(f"values: min {v.min():.6g} at ({worst[0] + 1},{worst[1] + 1}), max "
                     f"{v.max():.6g} at ({best[0] + 1},{best[1] + 1}), mean {v.mean():.6g}")
        lines.append(f"ties: {int((sol.n_optimal > 1).sum()):,} cells with several optimal "
                     "actions")
        lines.append(f"(grids of {rows} x {cols} are summarized; --out FILE.npz holds values and "
                     "policy)")
        rss = memory.peak_rss_bytes()
        if rss:
            lines.append(f"memory: {memory.fmt_bytes(rss)} peak resident (this process)")
    counts = action_counts(sol.policy)
    lines.append("action counts: " + ", ".join(f"{k} {v:,}" for k, v in counts.items()))
    return "\n".join(lines)


def check_output_file(path: Path, shape: tuple[int, int] | None = None) -> None:
    """Refuse an output file that cannot be written, before the work starts."""
    if path.suffix not in (".npz", ".json"):
        raise InputError(f"--out {path}: the file name must end in .npz or .json")
    if shape is not None and path.suffix == ".json":
        check_json_size(shape, f"--out {path}")
    check_writable(path)


def write(path: Path, sol: Solution, provenance: dict | None = None) -> Path:
    """Write values, policy and ties to ``path`` (.npz or .json, atomically), with the settings
    and ``provenance`` (e.g. the command line) plus the package versions."""
    from robokit.provenance import versions

    path = Path(path)
    check_output_file(path, sol.shape)
    provenance = strict({"versions": versions(), **(provenance or {})})
    meta = summary(sol, grids=False)
    meta["provenance"] = provenance
    try:
        if path.suffix == ".npz":
            with atomic_path(path) as tmp, open(tmp, "wb") as fh:
                np.savez(fh, values=sol.values, policy=sol.policy, n_optimal=sol.n_optimal,
                         actions=np.array(ACTIONS), grid=sol.grid,
                         settings=np.array(dumps(meta)))
        else:
            obj = summary(sol)
            obj["provenance"] = provenance
            with atomic_open(path, "w", encoding="utf-8") as fh:
                fh.write(dumps(obj) + "\n")
    except OSError as exc:
        raise InputError(f"cannot write {describe_os_error(exc, path)}") from exc
    return path


@contextlib.contextmanager
def run_folder(out: Path | None, model, config, command: list[str] | None
               ) -> Iterator[Path | None]:
    """The run folder ``out`` (None: no folder): a temporary folder that replaces ``out`` as a
    whole on success, with run.json recording every config field, versions and the command
    (:func:`robokit.runfolder.run_folder`; the location is checked before the work)."""
    if out is None:
        yield None
        return
    from robokit import runfolder

    with runfolder.run_folder(out, configs={"model": model, "solve": config},
                              command=command) as tmp:
        yield Path(tmp)


__all__ = ["ARROW_TEXT", "action_counts", "check_output_file", "dumps", "run_folder", "settings", "strict",
           "summary", "text", "write"]
