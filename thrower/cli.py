"""``thrower``: DMP ball throwing on MuJoCo with episodic policy search (homework 5.3).

Run ``thrower COMMAND --help`` for options, units and defaults.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from robokit import cli as hcli
from robokit.atomic import to_jsonable, write_json
from robokit.errors import InputError

PROG = "thrower"


def _theta(text: str) -> list[float]:
    return hcli.floats(text, None, "theta")


def _task_args(p):
    p.add_argument("--substeps", type=int, default=3,
                   help="physics steps per 0.01 s control step (timestep 0.01/substeps s)")
    p.add_argument("--no-gravity-compensation", action="store_true",
                   help="let gravity act on the arm (default: compensated, as the course's toy)")
    p.add_argument("--torque-limit", type=float, default=None, help="|u| limit per joint [N m]")
    p.add_argument("--measure", choices=("final", "closest", "height"), default="final",
                   help="target measure: ball at the last sample (course), closest approach, "
                        "or where it comes down through the target's height")
    p.add_argument("--threads", type=int, default=0, help="rollout threads (0: all CPUs)")


def _task(a):
    from thrower.task import ThrowConfig, ThrowTask

    return ThrowTask(ThrowConfig(substeps=a.substeps,
                                 gravity_compensation=not a.no_gravity_compensation,
                                 torque_limit=a.torque_limit, measure=a.measure,
                                 threads=a.threads))


def _search_args(p):
    p.add_argument("--method", default="pg", help="pg | natural | reps | cmaes")
    p.add_argument("--alpha", type=float, default=0.1, help="learning rate (pg, natural)")
    p.add_argument("--baseline", default="mean", help="none | mean | optimal")
    p.add_argument("--learn-sigma", action="store_true", help="also learn sigma (pg, natural)")
    p.add_argument("--alpha-sigma", type=float, default=None,
                   help="learning rate for sigma (default: --alpha; 0.01 is stable here)")
    p.add_argument("--epsilon", type=float, default=0.5, help="REPS: KL bound per iteration")
    p.add_argument("--sigma0", type=float, default=10.0, help="initial sigma per weight")
    p.add_argument("--sigma-min", type=float, default=1.0, help="lower bound on a learned sigma")
    p.add_argument("--episodes", type=int, default=25, help="episodes per iteration")
    p.add_argument("--iterations", type=int, default=100, help="iterations")
    p.add_argument("--trials", type=int, default=10, help="independent trials")
    p.add_argument("--seed", type=int, default=0, help="master seed")


def _theta_source(p) -> None:
    src = p.add_mutually_exclusive_group()
    src.add_argument("--theta", type=_theta, default=None, metavar="W1,...,W10",
                     help="the 10 DMP weights (default: zeros)")
    src.add_argument("--from", dest="from_path", type=Path, default=None,
                     help="a best_theta.json, or a run folder (train/homework output) holding one")


def _protocol_args(p, iterations: int = 100, trials: int = 10) -> None:
    p.add_argument("--out", type=Path, required=True, help="output folder")
    p.add_argument("--trials", type=int, default=trials, help="independent trials")
    p.add_argument("--iterations", type=int, default=iterations, help="iterations per trial")
    p.add_argument("--episodes", type=int, default=25, help="episodes (rollouts) per iteration")
    p.add_argument("--seed", type=int, default=0, help="master seed")


def build_parser() -> argparse.ArgumentParser:
    p = hcli.Parser(prog=PROG, description=__doc__.splitlines()[0])
    sub = p.add_subparsers(dest="command", required=True, metavar="COMMAND")
    fmt = argparse.ArgumentDefaultsHelpFormatter
    r = sub.add_parser("rollout", help="one throw: reward and where the ball ends up",
                       formatter_class=fmt)
    _theta_source(r)
    r.add_argument("--json", action="store_true", help="print JSON")
    _task_args(r)

    t = sub.add_parser("train", help="one configuration of episodic policy search",
                       formatter_class=fmt)
    _search_args(t)
    _task_args(t)
    t.add_argument("--out", type=Path, required=True, help="output folder")
    t.add_argument("--progress", action=argparse.BooleanOptionalAction, default=None,
                   help="progress bar (default: on a terminal)")

    h = sub.add_parser("homework", help="5.3b-e and the method comparison: curves, summary, figures",
                       formatter_class=fmt)
    _protocol_args(h)
    h.add_argument("--no-compare", action="store_true", help="skip the method comparison")
    h.add_argument("--progress", action=argparse.BooleanOptionalAction, default=None,
                   help="progress bar (default: on a terminal)")
    _task_args(h)

    c = sub.add_parser("compare", help="the method comparison only (PG, natural, REPS, CMA-ES)",
                       formatter_class=fmt)
    _protocol_args(c)
    c.add_argument("--progress", action=argparse.BooleanOptionalAction, default=None,
                   help="progress bar (default: on a terminal)")
    _task_args(c)

    v = sub.add_parser("render", help="offscreen video of a throw (MP4 H.264 or GIF)",
                       formatter_class=fmt)
    _theta_source(v)
    hcli.add_video_args(v, 2, "render every STRIDE-th 100 Hz sample; the video plays in real time")
    v.add_argument("--iterations", default=None, metavar="I1,I2,...",
                   help="with --from a run folder: also show the mean throw (mu) at these "
                        "iterations of the best configuration, to show learning")
    v.add_argument("--grid", action="store_true",
                   help="with --iterations: show the throws side by side in a grid, in sync, "
                        "instead of one after another")
    _task_args(v)

    x = sub.add_parser("explore", help="5.4a: parameter-space vs action-space exploration",
                       formatter_class=fmt)
    _protocol_args(x, iterations=60, trials=5)
    x.add_argument("--sigma", type=float, default=10.0, help="parameter noise std per weight")
    _task_args(x)

    b = sub.add_parser("bench", help="rollouts/s of rewards() vs bare Batch.rollout vs a Python loop",
                       formatter_class=fmt)
    b.add_argument("--batch", type=int, default=250, help="rollouts per call")
    b.add_argument("--repeats", type=int, default=3)
    b.add_argument("--json", action="store_true")
    b.add_argument("--render", action="store_true", help="also measure rendered frames/s at 640x480")
    _task_args(b)
    return p


def _load_theta(path: Path) -> np.ndarray:
    if path.is_dir():
        path = path / "best_theta.json"
    if not path.is_file():
        raise InputError(f"{path}: no such file")
    try:
        return np.asarray(json.loads(path.read_text())["theta"], dtype=float)
    except (KeyError, ValueError, TypeError) as exc:
        raise InputError(f"{path}: not a theta file ({exc})") from exc


def _cmd_rollout(a) -> int:
    task = _task(a)
    theta = (_load_theta(a.from_path) if a.from_path else
             np.asarray(a.theta if a.theta is not None else np.zeros(10), dtype=float))
    if theta.shape != (10,):
        raise InputError(f"theta must have 10 values, got {theta.size}")
    if not np.all(np.isfinite(theta)):
        raise InputError("theta has non-finite values")
    r = task.rollout(theta[None])
    res = {"theta": theta.tolist(), "reward": float(r["reward"][0]),
           "distance_to_target": float(r["distance"][0]),
           "ball_final": r["ball_pos"][0, -1].tolist(),
           "ball_at_release": r["ball_pos"][0, task.config.release_step].tolist(),
           "unstable": bool(r["unstable"][0]),
           "effort": float(np.sum(r["u"][0] ** 2))}
    if a.json:
        print(json.dumps(res))
    else:
        print(f"reward {res['reward']:.6g}; ball at t = 0.99 s: x = {res['ball_final'][0]:.3f} m, "
              f"z = {res['ball_final'][1]:.3f} m; {res['distance_to_target']:.3f} m from the "
              f"target (2, 1)" + ("; UNSTABLE simulation" if res["unstable"] else ""))
    return 0


def _cmd_train(a) -> int:
    from thrower import experiments
    from thrower.search import SearchConfig, run_many

    cfg = SearchConfig(method=a.method, alpha=a.alpha, baseline=a.baseline,
                       learn_sigma=a.learn_sigma, alpha_sigma=a.alpha_sigma, epsilon=a.epsilon,
                       sigma0=a.sigma0, sigma_min=a.sigma_min,
                       episodes=a.episodes, iterations=a.iterations, trials=a.trials, seed=a.seed)
    task = _task(a)
    t0 = time.perf_counter()
    (res,) = run_many([cfg], task.rewards, task.dmp.n_weights,
                      progress=hcli.progress_enabled(a.progress))
    dt = time.perf_counter() - t0
    results = {"run": res}
    experiments.save_curves(results, a.out / "curves.npz")
    fig = experiments.plot_curves(results, ["run"], a.out / "curve.png", cfg.name)
    summary = experiments.summarize(results)["run"]
    summary.update(seconds=dt, figure=fig)
    write_json(a.out / "summary.json", summary)
    write_json(a.out / "best_theta.json", {"theta": summary["best_theta"],
                                            "return": summary["best_return"]})
    fm = summary["final_mean_return"]
    print(f"{cfg.name}: final mean return {fm if fm is None else f'{fm:.4g}'}, best "
          f"{summary['best_return']:.4g}, diverged {summary['diverged_trials']}/{cfg.trials}, "
          f"{dt:.1f} s -> {a.out}")
    return 0


def _cmd_homework(a, compare_only=False) -> int:
    from thrower import experiments

    for n in ("trials", "iterations", "episodes"):
        if getattr(a, n) < 1:
            raise InputError(f"--{n} must be >= 1")
    task = _task(a)
    prog = hcli.progress_enabled(a.progress)
    if compare_only:
        from thrower.search import run_many

        cfgs = experiments.compare_configs(a.trials, a.iterations, a.episodes, a.seed)
        res = dict(zip(cfgs, run_many(list(cfgs.values()), task.rewards, 10, progress=prog),
                       strict=True))
        experiments.plot_curves(res, list(cfgs), a.out / "compare_methods.png", "methods")
        experiments.save_curves(res, a.out / "curves.npz")
        doc = {"configurations": experiments.summarize(res)}
        write_json(a.out / "summary.json", doc)
    else:
        doc = experiments.homework(a.out, task, trials=a.trials, iterations=a.iterations,
                                   episodes=a.episodes, seed=a.seed, compare=not a.no_compare,
                                   progress=prog)
    for key, s in doc["configurations"].items():
        fm = s["final_mean_return"]
        ci = s["final_ci95"]
        print(f"  {key:<32} final {fm if fm is None else f'{fm:11.4g}'}"
              + (f"  95% CI [{ci[0]:.4g}, {ci[1]:.4g}]" if ci else "")
              + f"  diverged {s['diverged_trials']}  best {s['best_return']:.4g}")
    if "timing_s" in doc:
        print(f"  sweep: {doc['timing_s']['rollouts_homework']} rollouts in "
              f"{doc['timing_s']['homework_sweep']:.1f} s; results in {a.out}")
    return 0


def _cmd_render(a) -> int:
    from thrower.render import render_throws

    task = _task(a)
    if a.stride < 1:
        raise InputError("--stride must be >= 1")
    from robokit import video

    video.check_path(a.out)
    video.check_size(a.width, a.height, task.model)
    thetas, labels = [], []
    if a.iterations is not None:
        if a.from_path is None or not a.from_path.is_dir():
            raise InputError("--iterations needs --from a run folder")
        thetas, labels = _iteration_thetas(a.from_path, a.iterations)
    if a.from_path is not None:
        thetas.append(_load_theta(a.from_path))
        labels.append(f"best throw from {a.from_path.name}")
    elif a.theta is not None:
        thetas.append(np.asarray(a.theta, dtype=float))
        labels.append("")
    else:
        thetas.append(np.zeros(10))
        labels.append("theta = 0")
    for th in thetas:
        if th.shape != (10,) or not np.all(np.isfinite(th)):
            raise InputError("theta must have 10 finite values")
    if a.grid:
        if a.iterations is None:
            raise InputError("--grid needs --iterations")
        from thrower.render import render_grid

        info = render_grid(a.out, task, thetas, labels, width=a.width, height=a.height,
                           stride=a.stride, text=not a.no_text)
    else:
        info = render_throws(a.out, task, thetas, labels, width=a.width, height=a.height,
                             stride=a.stride, text=not a.no_text)
    print(f"wrote {info['path']}: {info['frames']} frames {a.width}x{a.height} at "
          f"{info['fps']:.0f} fps, rendered at {info['render_fps']:.1f} frames/s")
    return 0


def _iteration_thetas(run: Path, spec: str):
    import json

    try:
        its = [int(x) for x in spec.split(",")]
    except ValueError:
        raise InputError(f"--iterations must be integers, got {spec!r}") from None
    summary = json.loads((run / "summary.json").read_text()) if (run / "summary.json").is_file() \
        else None
    curves = run / "curves.npz"
    if not curves.is_file():
        raise InputError(f"{run}: no curves.npz")
    with np.load(curves) as z:
        keys = sorted({k.split("__")[0] for k in z.files})
        key = (summary["best"]["configuration"] if summary and "best" in summary
               else keys[0])
        if f"{key}__mu" not in z.files:
            key = keys[0]
        mu = z[f"{key}__mu"]  # (trials, iterations+1, 10)
    out_t, out_l = [], []
    for it in its:
        if not 0 <= it < mu.shape[1]:
            raise InputError(f"iteration {it} outside 0..{mu.shape[1] - 1}")
        th = mu[0, it]
        if np.all(np.isfinite(th)):
            out_t.append(th)
            out_l.append(f"{key}: mean throw at iteration {it} (trial 0)")
    return out_t, out_l


def _cmd_explore(a) -> int:
    from thrower import exploration

    for n in ("iterations", "episodes", "trials"):
        if getattr(a, n) < 1:
            raise InputError(f"--{n} must be >= 1")
    if not a.sigma > 0:
        raise InputError(f"--sigma must be > 0, got {a.sigma}")
    res = exploration.compare(_task(a), iterations=a.iterations, episodes=a.episodes,
                              trials=a.trials, sigma=a.sigma, seed=a.seed)
    paths = exploration.write(a.out, res)
    for name, c in res["curves"].items():
        print(f"  {name:<9} space: mean return {c[:, 0].mean():.4g} -> {c[:, -1].mean():.4g}")
    print(f"  matched action noise {res['action_noise_rad']:.4f} rad per step; " + ", ".join(paths))
    return 0


def _cmd_bench(a) -> int:
    from thrower import bench

    r = bench.run(_task(a), batch=a.batch, repeats=a.repeats, render=a.render)
    if a.json:
        print(json.dumps(to_jsonable(r)))
        return 0
    print(f"thrower bench: {r['batch']} rollouts of {r['physics_steps']} physics steps, threads "
          f"{r['threads']}")
    print(f"  rewards()            {r['rewards_per_s']:10.0f} rollouts/s")
    print(f"  bare Batch.rollout   {r['bare_per_s']:10.0f} rollouts/s  (ratio {r['ratio_bare']:.2f})")
    print(f"  Python step loop     {r['loop_per_s']:10.1f} rollouts/s  (rewards() is "
          f"{r['ratio_loop']:.0f}x faster)")
    if "render_fps" in r:
        print(f"  offscreen rendering  {r['render_fps']:10.1f} frames/s at 640x480 "
              f"(MUJOCO_GL={r['gl']})")
    return 0


def _main(argv: Sequence[str] | None) -> int:
    a = build_parser().parse_args(argv)
    if a.command == "compare":
        return _cmd_homework(a, compare_only=True)
    return {"rollout": _cmd_rollout, "train": _cmd_train, "homework": _cmd_homework,
            "render": _cmd_render, "explore": _cmd_explore, "bench": _cmd_bench}[a.command](a)


def main(argv: Sequence[str] | None = None) -> int:
    return hcli.run(_main, argv, PROG)


if __name__ == "__main__":
    sys.exit(main())
