"""``spinbot``: generate synthetic Spinbot datasets, identify models, benchmark, render.

Run ``spinbot COMMAND --help`` for each command's options, units and defaults.
"""

from __future__ import annotations

import argparse
import json
import sys
from collections.abc import Sequence
from pathlib import Path

from robokit import cli as hcli
from robokit.errors import InputError

PROG = "spinbot"


def _noise(text: str) -> dict:
    """'0.01' -> the same std on every signal; 'q=1e-4,u=0.1' -> per signal group."""
    from spinbot.sensors import NOISE_KEYS

    text = text.strip()
    if "=" not in text:
        try:
            v = float(text)
        except ValueError:
            raise argparse.ArgumentTypeError(
                f"noise: expected a number or key=value list, got {text!r}") from None
        return {k: v for k in NOISE_KEYS}
    out = {}
    for part in text.split(","):
        key, _, val = part.partition("=")
        key = key.strip()
        if key not in NOISE_KEYS:
            raise argparse.ArgumentTypeError(f"noise: unknown signal {key!r}; use {', '.join(NOISE_KEYS)}")
        try:
            out[key] = float(val)
        except ValueError:
            raise argparse.ArgumentTypeError(f"noise: {key} needs a number, got {val!r}") from None
    return out


def _vec3(name):
    return lambda s: hcli.floats(s, 3, name)


def build_parser() -> argparse.ArgumentParser:
    p = hcli.Parser(prog=PROG, description=__doc__.splitlines()[0])
    sub = p.add_subparsers(dest="command", required=True, metavar="COMMAND")

    g = sub.add_parser("generate", help="simulate the PD-controlled Spinbot and log a dataset",
                       formatter_class=argparse.ArgumentDefaultsHelpFormatter)
    g.add_argument("--out", required=True, type=Path,
                   help="output file; format from the extension: .txt (homework layout), .npz, .csv")
    g.add_argument("--samples", type=int, default=100, help="logged samples per trajectory (N)")
    g.add_argument("--trajectories", type=int, default=1, help="independent trajectories (simulations)")
    g.add_argument("--rate", type=float, default=None,
                   help="logging rate [Hz] = 1 / physics timestep (model default: 500)")
    g.add_argument("--m1", type=float, default=None, help="point mass at joint 2 [kg] (model: 1.0)")
    g.add_argument("--m2", type=float, default=None, help="point mass at E [kg] (model: 1.5)")
    g.add_argument("--gravity", type=float, default=None, help="g [m/s^2] (model: 9.81)")
    g.add_argument("--damping", type=_vec3("damping"), default=None, metavar="D1,D2,D3",
                   help="viscous damping per joint [N s/m, N m s/rad, N s/m] (model: 0)")
    g.add_argument("--friction", type=_vec3("friction"), default=None, metavar="F1,F2,F3",
                   help="Coulomb friction per joint [N, N m, N] (model: 0)")
    g.add_argument("--rotor-inertia", type=float, default=None,
                   help="rotor inertia of joint 2 [kg m^2] (model: 0)")
    g.add_argument("--q3-range", type=lambda s: hcli.floats(s, 2, "q3-range"), default=None,
                   metavar="LO,HI", help="range of the radial joint q3 [m], > 0 (model: 0.1,1.0)")
    g.add_argument("--kp", type=_vec3("kp"), default=None, metavar="K1,K2,K3",
                   help="PD position gains [N/m, N m/rad, N/m] (model: 1000,200,1000)")
    g.add_argument("--kd", type=_vec3("kd"), default=None, metavar="K1,K2,K3",
                   help="PD velocity gains [N s/m, N m s/rad, N s/m] (model: 100,18,77)")
    g.add_argument("--end-effector", default=None,
                   help="mount an end effector at E: gripper (0.4 kg point mass) or racket "
                        "(0.25 kg with rotational inertia); see models/effectors/README.md")
    g.add_argument("--noise", type=_noise, default={}, metavar="SIGMA|KEY=SIGMA,...",
                   help="Gaussian sensor noise std on the logged signals: one value for all, or "
                        "per group q [m|rad], qd, qdd, u [N|N m], e.g. u=0.1,q=1e-4")
    g.add_argument("--differentiate", choices=("none", "savgol"), default="none",
                   help="savgol: derive qd, qdd from the (noisy) positions by a Savitzky-Golay filter")
    g.add_argument("--savgol-window", type=int, default=21, help="filter window [samples, odd]")
    g.add_argument("--savgol-order", type=int, default=3, help="filter polynomial order")
    g.add_argument("--trajectory", default="sinusoids", help="sinusoids | chirp | random")
    g.add_argument("--fmax", type=float, default=1.0, help="highest excitation frequency [Hz]")
    g.add_argument("--seed", type=int, default=0, help="random seed (trajectories and noise)")
    g.add_argument("--threads", type=int, default=0, help="simulation threads (0: all CPUs)")
    g.add_argument("--progress", action=argparse.BooleanOptionalAction, default=None,
                   help="progress bar (default: on when stderr is a terminal)")

    i = sub.add_parser("identify", help="least-squares / grey-box identification of a dataset",
                       formatter_class=argparse.ArgumentDefaultsHelpFormatter)
    i.add_argument("path", type=Path, nargs="?", default=None,
                   help="dataset (.txt homework layout, .npz or .csv)")
    i.add_argument("--course", action="store_true",
                   help="identify the course's recorded dataset, shipped with the package")
    i.add_argument("--model", default="rigid",
                   help="rigid | friction | full, or a comma list of viscous,coulomb,rotor,offset")
    i.add_argument("--test", type=Path, default=None,
                   help="held-out dataset (default: the last trajectory, or the last 30%% of one)")
    i.add_argument("--deadband", type=float, default=0.0,
                   help="with Coulomb terms, ignore joint rows with |qd| below this [m/s, rad/s]")
    i.add_argument("--plot", type=Path, default=None, metavar="DIR",
                   help="write one figure per joint (rigid, friction, full and --model) and summary.json")
    i.add_argument("--json", action="store_true", help="print one JSON object instead of a table")

    r = sub.add_parser("render", help="play back a dataset (or a generated trajectory) as video",
                       formatter_class=argparse.ArgumentDefaultsHelpFormatter)
    r.add_argument("--data", type=Path, default=None,
                   help="dataset to play back (default: generate one with the options below)")
    r.add_argument("--course", action="store_true",
                   help="play back the course's recorded dataset, shipped with the package")
    r.add_argument("--samples", type=int, default=2000, help="generated samples (500 Hz)")
    r.add_argument("--trajectory", default="sinusoids", help="generated: sinusoids | chirp | random")
    r.add_argument("--seed", type=int, default=0, help="generated: random seed")
    r.add_argument("--end-effector", default=None, help="mount an end effector (gripper, racket)")
    r.add_argument("--index", type=int, default=None, help="trajectory index to show (default: first)")
    hcli.add_video_args(r, 10, "one frame every STRIDE samples (10 at 500 Hz = 50 fps, real time)")

    b = sub.add_parser("bench", help="generation throughput vs bare physics and a Python loop",
                       formatter_class=argparse.ArgumentDefaultsHelpFormatter)
    b.add_argument("--samples", type=int, default=5000, help="samples per trajectory")
    b.add_argument("--trajectories", type=int, default=200, help="trajectories")
    b.add_argument("--threads", type=int, default=0, help="threads (0: all CPUs)")
    b.add_argument("--repeats", type=int, default=3, help="best of this many runs")
    b.add_argument("--json", action="store_true", help="print JSON")
    return p


def _generate(a) -> int:
    from spinbot.dataset import write_chunks
    from spinbot.generation import GenerateConfig, generate, metadata
    from spinbot.model import build_model, read_params

    if a.samples < 1 or a.trajectories < 1:
        raise InputError("--samples and --trajectories must be >= 1")
    overrides = {k: v for k, v in {
        "m1": a.m1, "m2": a.m2, "g": a.gravity, "damping": a.damping, "friction": a.friction,
        "rotor_inertia": a.rotor_inertia, "kp": a.kp, "kd": a.kd, "rate": a.rate, "q3_range": a.q3_range,
        "end_effector": a.end_effector,
    }.items() if v is not None}
    cfg = GenerateConfig(
        samples=a.samples, trajectories=a.trajectories, trajectory=a.trajectory, seed=a.seed,
        noise=a.noise, differentiate=a.differentiate, savgol_window=a.savgol_window,
        savgol_order=a.savgol_order, fmax=a.fmax, threads=a.threads, overrides=overrides,
    )
    from spinbot.dataset import check_format

    check_format(a.out)
    params = read_params(build_model(**overrides))  # validates before any file is opened
    meta = metadata(cfg, params)
    write_chunks(a.out, cfg.total, generate(cfg, progress=hcli.progress_enabled(a.progress)), meta)
    print(f"wrote {cfg.total} samples ({cfg.trajectories} x {cfg.samples}) to {a.out}")
    return 0


def _identify(a) -> int:
    from robokit.atomic import write_json
    from spinbot import dataset, identify

    if a.course == (a.path is not None):
        raise InputError("give a dataset path or --course (not both)")
    if a.course:
        from spinbot.data import course_data_path

        a.path = course_data_path()
    ds = dataset.read(a.path)
    terms = identify.parse_terms(a.model)
    if a.test is not None:
        train, test = ds, dataset.read(a.test)
    else:
        train, test = identify.split_holdout(ds)
    f = identify.fit(ds, terms, coulomb_deadband=a.deadband)
    fit_train = f if train is ds else identify.fit(train, terms, coulomb_deadband=a.deadband)
    import dataclasses

    f = dataclasses.replace(f, test_rmse=identify.evaluate(fit_train, test))
    result = f.to_dict()
    result["path"] = str(a.path)
    result["test"] = str(a.test) if a.test else "held-out: " + (
        "last trajectory" if len(ds.trajectories()) > 1 else "last 30% of samples")
    result["term_support"] = identify.term_support(train, test, coulomb_deadband=a.deadband)
    if a.plot is not None:
        from spinbot.plots import plot_joints

        names = list(dict.fromkeys(["rigid", "friction", "full", f.model]))
        fits = {n: (f if n == f.model else identify.fit(ds, n, coulomb_deadband=a.deadband))
                for n in names}
        result["figures"] = plot_joints(ds, fits, a.plot, title=a.path.name)
        result["models"] = {n: fits[n].to_dict() for n in names}
        write_json(a.plot / "summary.json", result)
    if a.json:
        from robokit.atomic import to_jsonable

        print(json.dumps(to_jsonable(result)))
    else:
        _print_fit(result)
    return 0


def _print_fit(r: dict) -> None:
    print(f"{r['path']}: {r['n_samples']} samples, model {r['model']}")
    print(f"  {'parameter':<10} {'value':>12} {'stderr':>12}")
    for name, v in r["parameters"].items():
        print(f"  {name:<10} {v['value']:>12.6g} {v['stderr']:>12.3g}")
    print(f"  m1 = {r['m1']:.6g} kg, m2 = {r['m2']:.6g} kg, g = {r['g']:.6g} +- {r['g_stderr']:.2g} m/s^2")
    print("  RMSE per joint [N, N m, N]: " + ", ".join(f"{x:.4g}" for x in r["rmse"]))
    if "test_rmse" in r:
        print(f"  held-out RMSE ({r['test']}): " + ", ".join(f"{x:.4g}" for x in r["test_rmse"]))
    print(f"  condition number {r['cond']:.3g}, rank {r['rank']}")
    for v in r["verdicts"]:
        print(f"  verdict: {v}")
    for s in r["term_support"]:
        mark = "supported" if s["supported"] else "not supported"
        print(f"  term {s['term']:<8} max|t| {s['max_abs_t']:8.3g}  held-out RMSE "
              + ", ".join(f"{x:.3g}" for x in s["test_rmse"]) + f"  -> {mark}")
    if "figures" in r:
        print("  figures: " + ", ".join(r["figures"]))


def _render(a) -> int:
    from robokit import video
    from spinbot import dataset
    from spinbot.generation import GenerateConfig, generate_dataset
    from spinbot.model import build_model
    from spinbot.render import render_dataset

    video.check_path(a.out)
    if a.stride < 1:
        raise InputError("--stride must be >= 1")
    overrides = {"end_effector": a.end_effector} if a.end_effector else {}
    model = build_model(**overrides)
    video.check_size(a.width, a.height, model)
    if a.course:
        if a.data is not None:
            raise InputError("give --data or --course (not both)")
        from spinbot.data import course_data_path

        a.data = course_data_path()
    if a.data is not None:
        ds = dataset.read(a.data)
    else:
        ds = generate_dataset(GenerateConfig(samples=a.samples, trajectory=a.trajectory,
                                             seed=a.seed, overrides=overrides))
    info = render_dataset(a.out, ds, model, width=a.width, height=a.height, stride=a.stride,
                          text=not a.no_text, trajectory=a.index)
    print(f"wrote {info['path']}: {info['frames']} frames {a.width}x{a.height} at "
          f"{info['fps']:.0f} fps, rendered at {info['render_fps']:.1f} frames/s")
    return 0


def _bench(a) -> int:
    from spinbot import bench

    r = bench.run(samples=a.samples, trajectories=a.trajectories, threads=a.threads,
                  repeats=a.repeats)
    if a.json:
        print(json.dumps(r))
    else:
        print(f"spinbot bench: {r['samples']} samples ({r['trajectories']} trajectories), "
              f"threads {r['threads']}")
        print(f"  generate          {r['generate_samples_per_s']:>12,.0f} samples/s")
        print(f"  bare Batch.step   {r['bare_steps_per_s']:>12,.0f} steps/s")
        print(f"  Python loop       {r['python_loop_samples_per_s']:>12,.0f} samples/s")
        print(f"  generate / bare = {r['generate_over_bare']:.2f}, "
              f"generate / loop = {r['generate_over_loop']:.1f}")
    return 0


def _main(argv: Sequence[str] | None) -> int:
    a = build_parser().parse_args(argv)
    return {"generate": _generate, "identify": _identify, "render": _render,
            "bench": _bench}[a.command](a)


def main(argv: Sequence[str] | None = None) -> int:
    return hcli.run(_main, argv, PROG)


if __name__ == "__main__":
    sys.exit(main())
