"""``spinbot``: generate synthetic Spinbot datasets, identify models, benchmark, render, view.

Run ``spinbot COMMAND --help`` for each command's options, units and defaults. Every option is
declared once, on a config dataclass (``GenerateConfig``, ``ModelOverrides``, ``ShardConfig``,
``IdentifyConfig``, ...); a command is parse -> configs -> library call -> output.
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence
from pathlib import Path

from robokit import cli as hcli
from robokit.config import add_options, from_args
from robokit.errors import InputError

PROG = "spinbot"
#: done, but IV stopped at its iteration cap before its tolerance (docs/errors.md)
EXIT_NOT_CONVERGED = 3


def __getattr__(name: str):
    if name == "BenchConfig":  # the options of spinbot bench live in spinbot.bench (imported late)
        from spinbot.bench import BenchConfig

        return BenchConfig
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


def _add_input(p: argparse.ArgumentParser, what: str, flag: str | None = None) -> None:
    """The dataset a command reads: a path, or the course's recorded dataset."""
    if flag is None:
        p.add_argument("path", type=Path, nargs="?", default=None,
                       help=f"dataset to {what}: a file (.txt homework layout, .npz, .csv) or "
                            "a sharded dataset folder (spinbot generate --shards)")
    else:
        p.add_argument(flag, dest="path", type=Path, default=None,
                       help=f"dataset to {what} (.txt, .npz, .csv) (default: generate one with "
                            "the options below)")
    p.add_argument("--course", action="store_true",
                   help=f"{what} the course's recorded dataset, shipped with the package")


def _add_playback(p: argparse.ArgumentParser, what: str) -> None:
    """What render and view show: a dataset's trajectory, or a generated one, on the model."""
    from spinbot.generation import GenerateConfig
    from spinbot.model import ModelOverrides

    _add_input(p, what, flag="--data")
    p.add_argument("--index", type=int, default=None,
                   help="trajectory index to show (default: the first)")
    add_options(p.add_argument_group("generated trajectory"), GenerateConfig,
                only=("samples", "trajectory", "seed"), defaults={"samples": 2000})
    add_options(p, ModelOverrides, only=("end_effector",))


def _add_progress(p: argparse.ArgumentParser) -> None:
    p.add_argument("--progress", action=argparse.BooleanOptionalAction, default=None,
                   help="progress bar (default: on when stderr is a terminal)")


def _add_ray(p: argparse.ArgumentParser, what: str) -> None:
    from robokit import cluster

    cluster.add_option(p, f"{what}, one shard per task")


def build_parser() -> argparse.ArgumentParser:
    """The ``spinbot`` command line. Long on purpose: it declares every subcommand in one
    place (their options come from the configs' fields, declared once there)."""
    from spinbot.generation import GenerateConfig
    from spinbot.identify import IdentifyConfig
    from spinbot.model import ModelOverrides
    from spinbot.shards import ShardConfig

    p = hcli.Parser(prog=PROG, description=__doc__.splitlines()[0])
    sub = p.add_subparsers(dest="command", required=True, metavar="COMMAND")

    g = sub.add_parser("generate", help="simulate the PD-controlled Spinbot and log a dataset",
                       description="Simulate the PD-controlled Spinbot and log a dataset: one "
                                   "file, or a folder of Parquet shards (--shards).")
    g.add_argument("--out", required=True, type=Path,
                   help="output: a file, format from the extension (.txt homework layout, .npz, "
                        ".csv), or with --shards / --shard-samples / --resume a folder of "
                        "Parquet shards that any Parquet reader opens (provenance and checksums "
                        "in DIR/__spinbot__/manifest.json)")
    add_options(g, GenerateConfig)
    add_options(g.add_argument_group("model (MjSpec overrides)"), ModelOverrides)
    shards = g.add_argument_group("sharded datasets")
    add_options(shards, ShardConfig)
    _add_ray(shards, "generate the shards")
    _add_progress(g)

    i = sub.add_parser("identify", help="least-squares / IV / grey-box identification",
                       description="Identify the Spinbot's inverse dynamics from a dataset. "
                                   "--plot DIR writes a run folder (figures, summary.json, "
                                   "run.json), replacing an earlier run there as a whole.")
    _add_input(i, "identify")
    i.add_argument("--test", default=None, metavar="FILE|SHARDS",
                   help="held-out data: a dataset file; for a sharded dataset, shard indices or "
                        "names (comma list) (default: the last trajectory, the last 30%% of a "
                        "single one, or the last shard)")
    add_options(i, IdentifyConfig)
    i.add_argument("--plot", type=Path, default=None, metavar="DIR",
                   help="run folder: one figure per joint (rigid, friction, full and --model), "
                        "summary.json and run.json")
    i.add_argument("--json", action="store_true", help="print one JSON object instead of a table")
    _add_ray(i, "read the shards")

    r = sub.add_parser("render", help="play back a dataset (or a generated trajectory) as video")
    _add_playback(r, "play back")
    hcli.add_video_args(r, 10, "one frame every STRIDE samples (10 at 500 Hz = 50 fps, real time)")

    v = sub.add_parser("view", help="play a dataset's trajectory in MuJoCo's interactive viewer",
                       description="Open MuJoCo's viewer on the Spinbot scene playing a "
                                   "dataset's trajectory in real time, looping. Needs a display; "
                                   "without one, use `spinbot render`.")
    _add_playback(v, "view")
    v.add_argument("--no-loop", dest="loop", action="store_false",
                   help="play once instead of looping")

    c = sub.add_parser("compare", help="least squares vs IV on synthetic data with position "
                                       "noise (qd, qdd derived by Savitzky-Golay)")
    from spinbot.identify import CompareConfig

    add_options(c, CompareConfig)
    c.add_argument("--json", action="store_true", help="print JSON (every run and the summary)")
    _add_progress(c)

    b = sub.add_parser("bench", help="generation throughput vs bare physics and a Python loop")
    from spinbot.bench import BenchConfig

    add_options(b, BenchConfig)
    b.add_argument("--json", action="store_true", help="print JSON")
    return p


# ---------------------------------------------------------------- generate


def _generate(a) -> int:
    from spinbot.generation import GenerateConfig
    from spinbot.model import ModelOverrides
    from spinbot.shards import ShardConfig

    gen = from_args(GenerateConfig, a, overrides=from_args(ModelOverrides, a))
    shard_cfg = from_args(ShardConfig, a)
    if gen.backend == "warp":
        _warp_note()
    progress = hcli.progress_enabled(a.progress)
    if shard_cfg.sharded or a.ray.ray:
        return _generate_shards(a, gen, shard_cfg, progress)
    from robokit.atomic import check_writable
    from spinbot.dataset import check_format, write_chunks
    from spinbot.generation import generate, metadata
    from spinbot.model import build_model, read_params

    check_format(a.out)
    check_writable(a.out)
    meta = metadata(gen, read_params(build_model(gen.overrides)))  # validates before writing
    write_chunks(a.out, gen.total, generate(gen, progress=progress), meta)
    print(f"wrote {gen.total} samples ({gen.trajectories} x {gen.samples}) to {a.out}")
    return 0


def _warp_note() -> None:
    """--backend warp: one line if MuJoCo Warp is missing (InputError) or has no GPU."""
    from spinbot.warp_backend import device_note

    note = device_note()
    if note:
        print(f"{PROG}: note: {note}", file=sys.stderr)


def _generate_shards(a, gen, shard_cfg, progress: bool) -> int:
    from spinbot import shards

    if a.out.suffix.lower() in (".txt", ".npz", ".csv", ".parquet"):
        raise InputError(f"{a.out}: a sharded dataset is a folder; give --out DIR/")
    # Warp work reserves a GPU per shard task, so Ray places it on a GPU node (docs/cluster.md)
    with a.ray.session():
        man = shards.generate_shards(
            a.out, gen, shard_cfg, progress=progress, threads=1 if a.ray.ray else None,
            mapper=_mapper(a.ray, "generate", num_gpus=1 if gen.backend == "warp" else 0))
    made = len(man["made_now"])
    kept = len(man["shards"]) - made
    print(f"wrote {man['rows']} samples ({gen.trajectories} x {gen.samples}) as "
          f"{len(man['shards'])} Parquet shards to {a.out} ({made} made now"
          + (f", {kept} already there and checked" if kept else "") + ")")
    return 0


def _task_name(task) -> str:
    """A shard task (a ShardTask, or a dict naming a path) by its file, in Ray's failure
    messages."""
    name = getattr(task, "file", None) or getattr(task, "path", None)
    if name is None and isinstance(task, dict):
        name = task.get("path")
    return Path(name or "?").name


def _mapper(backend, what: str, num_gpus: float = 0):
    """The shards' ``map(fn, items)`` on Ray, or None (one after the other, here)."""
    if not backend.ray:
        return None
    return backend.mapper(num_cpus=1, num_gpus=num_gpus, desc=f"{what} (ray)", name=_task_name)


# ---------------------------------------------------------------- identify


def _dataset_path(a) -> Path:
    if a.course == (a.path is not None):
        raise InputError("give a dataset path or --course (not both)")
    if a.course:
        from spinbot.data import course_data_path

        return course_data_path()
    return a.path


def _identify(a) -> int:
    from robokit.atomic import check_writable, dumps
    from spinbot import dataset, identify, shards
    from spinbot.identify import IdentifyConfig

    cfg = from_args(IdentifyConfig, a)
    path = _dataset_path(a)
    sharded = shards.is_sharded(path)
    if sharded and a.plot is not None:
        raise InputError("--plot draws a dataset file; for a sharded dataset, identify "
                         "without --plot")
    if not sharded and a.ray.ray:
        raise InputError("--ray reads sharded datasets (a folder); this is a file")
    # the inputs first (cheap), then the output location, then the work
    if sharded:
        shards.verify(path)  # rows, checksums, schema, seeds: damage is refused before fitting
    else:
        ds = dataset.read(path)
        test = dataset.read(a.test) if a.test is not None else None
    if a.plot is not None:
        from robokit.runfolder import check_run_location

        check_run_location(a.plot)
        check_writable(a.plot, folder=True)  # the run is built beside it
    if sharded:
        with a.ray.session():
            f, result = _identify_shards(path, cfg, a.test, _mapper(a.ray, "identify"))
    else:
        f, result = identify.identify(ds, cfg, test=test, test_label=a.test)
    result["path"] = str(path)
    if a.plot is not None:
        _write_plots(a, cfg, ds, f, result)
    if a.json:
        print(dumps(result))
    else:
        _print_fit(result)
    if result.get("info", {}).get("converged") is False:
        print(f"{PROG}: warning: IV did not converge in {cfg.iv_iterations} iterations "
              "(status 3)", file=sys.stderr)
        return EXIT_NOT_CONVERGED
    return 0


def _identify_shards(path: Path, cfg, test, mapper):
    import dataclasses

    from spinbot.identification.streaming import fit_shards

    whole, _, test_rmse, test_files = fit_shards(path, cfg, test=test, mapper=mapper)
    if test_rmse is not None:
        whole = dataclasses.replace(whole, test_rmse=test_rmse)
    result = whole.to_dict()
    result["test"] = ("held-out shards: " + ", ".join(test_files)) if test_files else \
        "none (a single shard)"
    return whole, result


def _write_plots(a, cfg, ds, f, result) -> None:
    from robokit.atomic import write_json
    from robokit.runfolder import run_folder
    from spinbot.plots import identification_figures

    inputs = {"path": str(result["path"]), "course": bool(a.course), "test": a.test}
    with run_folder(a.plot, configs={"identify": cfg, "input": inputs}) as tmp:
        figures, models = identification_figures(ds, cfg, f, tmp, title=Path(result["path"]).name)
        result["figures"] = [str(a.plot / Path(p).name) for p in figures]
        result["models"] = models
        write_json(tmp / "summary.json", {**result, "figures": [Path(p).name for p in figures]})


def _num(v, fmt: str) -> str:
    return "undefined" if v is None else format(v, fmt)


def _print_fit(r: dict) -> None:
    print(f"{r['path']}: {r['n_samples']} samples, model {r['model']}, method {r['method']}")
    print(f"  {'parameter':<10} {'value':>12} {'stderr':>12}")
    for name, v in r["parameters"].items():
        print(f"  {name:<10} {v['value']:>12.6g} {_num(v['stderr'], '>12.3g')}")
    print(f"  m1 = {r['m1']:.6g} kg, m2 = {r['m2']:.6g} kg, g = {_num(r['g'], '.6g')} +- "
          f"{_num(r['g_stderr'], '.2g')} m/s^2")
    print("  RMSE per joint [N, N m, N]: " + ", ".join(f"{x:.4g}" for x in r["rmse"]))
    if r.get("noise_std") is not None:
        se = r["se"] + (f", {r['hac_lags']} lags" if r.get("hac_lags") is not None else "")
        print("  residual std per joint [N, N m, N]: "
              + ", ".join(f"{x:.4g}" for x in r["noise_std"])
              + f" (weights {r['weights']}, standard errors {se})")
    if "test_rmse" in r:
        print(f"  held-out RMSE ({r['test']}): "
              + ", ".join(_num(x, ".4g") for x in r["test_rmse"]))
    print(f"  condition number {_num(r['cond'], '.3g')}, rank {r['rank']}")
    info = r.get("info", {})
    if r["method"] == "iv" and "iterations" in info:
        print(f"  IV: {info['iterations']} iterations, "
              + ("converged" if info["converged"] else "not converged")
              + f"; controller gains from {info['controller']}")
    for v in r["verdicts"]:
        print(f"  verdict: {v}")
    for s in r.get("term_support", []):
        mark = "supported" if s["supported"] else "not supported"
        print(f"  term {s['term']:<8} Wald {_num(s['wald'], '9.3g')} (p {s['p_value']:.2g})  "
              "held-out RMSE " + (", ".join(f"{x:.3g}" for x in s["test_rmse"]) or "-")
              + f"  -> {mark}")
    if "figures" in r:
        print("  figures: " + ", ".join(r["figures"]))


# ---------------------------------------------------------------- render, view


def _playback(a):
    """The model and dataset a render or view command shows."""
    from spinbot import dataset
    from spinbot.generation import GenerateConfig, generate_dataset
    from spinbot.model import ModelOverrides, build_model

    ov = from_args(ModelOverrides, a)
    model = build_model(ov)
    if a.course or a.path is not None:
        ds = dataset.read(_dataset_path(a))
    else:
        ds = generate_dataset(from_args(GenerateConfig, a, overrides=ov))
    return model, ds


def _render(a) -> int:
    from robokit import video
    from spinbot.render import render_dataset

    video.check_path(a.out)
    if a.stride < 1:
        raise InputError(f"--stride must be an integer >= 1, got {a.stride}")
    from spinbot.model import ModelOverrides, build_model

    video.check_size(a.width, a.height, build_model(from_args(ModelOverrides, a)))
    model, ds = _playback(a)
    info = render_dataset(a.out, ds, model, width=a.width, height=a.height, stride=a.stride,
                          text=not a.no_text, trajectory=a.index)
    print(f"wrote {info['path']}: {info['frames']} frames {a.width}x{a.height} at "
          f"{info['fps']:.0f} fps, rendered at {info['render_fps']:.1f} frames/s")
    return 0


def _view(a) -> int:
    from spinbot.render import view_dataset

    model, ds = _playback(a)
    view_dataset(model, ds, trajectory=a.index, loop=a.loop, prog=PROG)
    return 0


# ---------------------------------------------------------------- compare


def _compare(a) -> int:
    from robokit.atomic import dumps
    from spinbot.identify import CompareConfig, compare_methods

    cfg = from_args(CompareConfig, a)
    r = compare_methods(cfg, progress=hcli.progress_enabled(a.progress))
    if a.json:
        print(dumps(r))
        return 0
    print(f"LS vs IV: {cfg.seeds} datasets per noise level, {cfg.trajectories} x {cfg.samples} "
          f"samples, qd and qdd by Savitzky-Golay ({cfg.savgol_window}, {cfg.savgol_order})")
    if any(cfg.unmodelled_damping) or any(cfg.unmodelled_friction):
        print(f"  the simulated robot has damping {list(cfg.unmodelled_damping)}, Coulomb "
              f"friction {list(cfg.unmodelled_friction)}; the identified model is rigid")
    print("  |error| in standard errors (mean over seeds; max) and mean |relative error|")
    print(f"  {'noise':>8} {'method':>6} {'m1':>14} {'m2':>14} {'g':>14}   rel. error m1, m2, g")
    for s in r["summary"]:
        for name in ("ls", "iv"):
            e = s[name]
            zs = " ".join(f"{m:6.3g} ({x:5.3g})" for m, x in zip(e["mean_abs_z"], e["max_abs_z"],
                                                                strict=True))
            rel = ", ".join(f"{100 * v:.2g}%" for v in e["mean_abs_rel_error"])
            cov = ", ".join(f"{100 * v:.0f}%" for v in e["coverage_95"])
            print(f"  {s['noise']:>8.0e} {name:>6} {zs}   {rel}   95% intervals cover {cov}")
    return 0


# ---------------------------------------------------------------- bench


def _bench(a) -> int:
    from robokit.atomic import dumps
    from spinbot import bench

    cfg = from_args(bench.BenchConfig, a)
    if cfg.warp:
        _warp_note()
    r = bench.run(cfg)
    if a.json:
        print(dumps(r))
        return 0
    print(bench.format_report(r))
    return 0


def _main(argv: Sequence[str] | None) -> int:
    a = build_parser().parse_args(argv)
    return {"generate": _generate, "identify": _identify, "render": _render, "view": _view,
            "compare": _compare, "bench": _bench}[a.command](a)


def main(argv: Sequence[str] | None = None) -> int:
    return hcli.run(_main, argv, PROG)


if __name__ == "__main__":
    sys.exit(main())
