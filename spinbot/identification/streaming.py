"""Least squares over a sharded dataset, shard by shard (each shard's accumulator can be built
anywhere, a Ray worker too; they merge exactly), so memory does not grow with the data."""

from __future__ import annotations

import os
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

from robokit.errors import InputError
from spinbot.identification.lsq import Accumulator
from spinbot.identification.terms import parse_terms


@dataclass(frozen=True)
class ShardFit:
    """One shard's share of a fit: where it is and the model to accumulate."""

    path: str
    model: str
    deadband: float
    log_dt: float | None = None


def accumulate_shard(task: ShardFit) -> Accumulator:
    """The least-squares accumulator of one shard."""
    from spinbot.shards import iter_shard

    acc = Accumulator(parse_terms(task.model), coulomb_deadband=task.deadband)
    for chunk in iter_shard(task.path, log_dt=task.log_dt):
        acc.add(chunk)
    return acc


def fit_shards(out: str | os.PathLike, cfg, *, test: str | Sequence[str] | None = None,
               mapper=None) -> tuple:
    """Least squares over a sharded dataset (``cfg`` an IdentifyConfig, ``mapper(fn, items)``
    runs the shards, e.g. on Ray; default here, in order).

    Returns (fit on every shard, fit on the training shards, held-out RMSE or None, the test
    shard files). ``test``: shards held out for the RMSE (indices or names); default: the last
    shard when there are several.
    """
    from spinbot.shards import read_manifest, select

    if cfg.method != "ls":
        raise InputError("sharded datasets are identified by --method ls (IV simulates the "
                         "whole dataset: read it into memory and identify a file)")
    if cfg.differentiate != "none":
        raise InputError("--differentiate works on a dataset file; sharded datasets are "
                         "identified from their logged qd, qdd")
    if cfg.se != "iid":
        raise InputError("--se hac needs the dataset in memory; sharded datasets get the "
                         "per-joint sandwich standard errors (--se iid)")
    out = Path(out)
    man = read_manifest(out)
    if not man.get("complete"):
        raise InputError(f"{out}: the dataset is incomplete (an interrupted generation); run "
                         "the generate command again with --resume")
    files = [s["file"] for s in man["shards"]]
    test_files = select(man, test) if test is not None else (files[-1:] if len(files) > 1
                                                             else [])
    tasks = [ShardFit(str(out / f), cfg.model, cfg.deadband, man.get("log_dt")) for f in files]
    accs = (mapper or (lambda fn, xs: [fn(x) for x in xs]))(accumulate_shard, tasks)
    by_file = dict(zip(files, accs, strict=True))
    total, train = (Accumulator(parse_terms(cfg.model), coulomb_deadband=cfg.deadband)
                    for _ in range(2))
    for f in files:
        total.merge(by_file[f])
        if f not in test_files:
            train.merge(by_file[f])
    whole = total.fit(cfg.weights)
    if not test_files:
        return whole, whole, None, []
    if len(test_files) == len(files):
        raise InputError("every shard is held out: leave at least one for training")
    fit_train = train.fit(cfg.weights)
    test_acc = Accumulator(parse_terms(cfg.model))
    for f in test_files:
        test_acc.merge(by_file[f].every_row())
    return whole, fit_train, test_acc.rmse(fit_train.theta), test_files
