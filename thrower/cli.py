"""``thrower``: DMP ball throwing on MuJoCo with episodic policy search (homework 5.3).

Run ``thrower COMMAND --help`` for options, units and defaults. The options come from the
config dataclasses (``ThrowConfig``, ``SearchConfig``, ``SweepConfig``, ``ExploreConfig``,
``TuneConfig``): a command parses them, builds the configs (which check every value), calls
the library and writes a run folder whose ``run.json`` records every config field, the
package versions and the command line. ``--out`` names a run folder: it is replaced as a whole
when the run succeeds and left as it was otherwise.
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Callable, Sequence
from pathlib import Path

import numpy as np

from robokit import cli as hcli
from robokit import cluster
from robokit.atomic import dumps, to_jsonable
from robokit.config import add_options, bounded, from_args
from robokit.errors import ClusterError, InputError, NotConverged
from robokit.runfolder import run_folder

PROG = "thrower"
EXIT_NOT_CONVERGED = NotConverged.exit_status  # 3: done, but every trial diverged (docs/errors.md)


def _ints(text: str) -> list[int]:
    try:
        return [int(x) for x in text.split(",") if x.strip()]
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected comma-separated integers, got {text!r}") from None


def _count(flag: str):
    """An option's integer >= 1, by robokit.config's bounds."""
    return bounded(int, flag, integer=True, low=1)


# ---------------------------------------------------------------------------- option groups
def _task_options(p) -> None:
    from thrower.task import ThrowConfig

    add_options(p.add_argument_group("task (ThrowConfig; unset: the model's value)"), ThrowConfig)


def _config_options(cls) -> Callable:
    def add(p) -> None:
        add_options(p.add_argument_group(f"{cls.__name__}"), cls)
    return add


def _run_options(p) -> None:
    g = p.add_argument_group("run")
    g.add_argument("--out", type=Path, required=True,
                   help="run folder to write (new, empty, or an earlier run folder, which is "
                        "replaced as a whole on success and kept if the run fails)")
    g.add_argument("--progress", action=argparse.BooleanOptionalAction, default=None,
                   help="progress bar (default: on a terminal)")
    cluster.add_option(g)


def _theta_options(p) -> None:
    src = p.add_mutually_exclusive_group()
    src.add_argument("--theta", type=lambda s: hcli.floats(s, None, "theta"), default=None,
                     metavar="W1,...,W10", help="the 10 DMP weights (default: zeros)")
    src.add_argument("--from", dest="from_path", type=Path, default=None, metavar="PATH",
                     help="a best_theta.json, or a run folder (train/homework output) holding one")


def _json_option(p) -> None:
    p.add_argument("--json", action="store_true", help="print strict JSON instead of text")


def _homework_options(p) -> None:
    p.add_argument("--compare", action=argparse.BooleanOptionalAction, default=True,
                   help="also run the method comparison (default: on)")


def _tune_options(p) -> None:
    p.add_argument("--verbose", action="store_true",
                   help="show Ray Tune's own progress and logs (default: they go to tune.log in "
                        "the run folder)")


def _render_options(p) -> None:
    hcli.add_video_args(p, 2, "render every STRIDE-th 100 Hz sample; the video plays in real time")
    p.add_argument("--iterations", type=_ints, default=None, metavar="I1,I2,...",
                   help="with --from a run folder: also show the mean throw (mu) at these "
                        "iterations of the best configuration, to show learning")
    p.add_argument("--grid", action="store_true",
                   help="with --iterations: show the throws side by side in a grid, in sync, "
                        "instead of one after another")


def _view_options(p) -> None:
    p.add_argument("--loop", action=argparse.BooleanOptionalAction, default=True,
                   help="replay the throw until the window is closed (default: on)")


def _bench_options(p) -> None:
    p.add_argument("--batch", type=_count("--batch"), default=250,
                   help="rollouts per call (default: 250)")
    p.add_argument("--repeats", type=_count("--repeats"), default=3,
                   help="timed repeats; the best is reported (default: 3)")
    _json_option(p)
    p.add_argument("--render", action="store_true", help="also measure rendered frames/s at 640x480")
    p.add_argument("--warp", action="store_true",
                   help="also measure the MuJoCo Warp backend (the [gpu] extra; on --warp-device, "
                        "default the first CUDA device): throws/s, compile time apart")
    p.add_argument("--convergence", action="store_true",
                   help="instead, the convergence table of models/thrower/README.md: each "
                        "physics setting's largest landing error [mm] and relative reward error "
                        "against the reference (RK4, 32 substeps) on issue 17's groups of throws "
                        "(310), and the cost of rewards() on --batch throws relative to fast "
                        "(best of --repeats, interleaved; minutes); the task options are ignored")


def _commands():
    from thrower.exploration import ExploreConfig
    from thrower.protocol import SweepConfig
    from thrower.search import SearchConfig
    from thrower.tune import TuneConfig

    return {
        "rollout": ("one throw: reward and where the ball ends up",
                    [_theta_options, _json_option]),
        "train": ("one configuration of episodic policy search",
                  [_config_options(SearchConfig), _run_options]),
        "homework": ("5.3b-e and the method comparison: curves, summary, figures",
                     [_config_options(SweepConfig), _homework_options, _run_options]),
        "compare": ("the method comparison only: the episodic policy-search family (PG, natural, "
                     "REPS, CMA-ES, PoWER, PI-BB, CEM, SNES, PGPE) at the homework's budget",
                    [_config_options(SweepConfig), _run_options]),
        "explore": ("5.4a: parameter-space vs action-space exploration",
                    [_config_options(ExploreConfig), _run_options]),
        "tune": ("Ray Tune over the settings of any method of the family (step sizes, "
                 "temperatures, sigma0, episodes) at a budget of episodes per trial, scored by "
                 "the final mean policy (always on Ray)",
                 [_config_options(TuneConfig), _tune_options, _run_options]),
        "render": ("offscreen video of a throw (MP4 H.264 or GIF)",
                   [_theta_options, _render_options]),
        "view": ("play a throw in MuJoCo's interactive viewer (needs a display)",
                 [_theta_options, _view_options]),
        "bench": ("rollouts/s of rewards() vs bare Batch.rollout vs a Python loop",
                  [_bench_options]),
    }


def build_parser() -> argparse.ArgumentParser:
    p = hcli.Parser(prog=PROG, description=__doc__.splitlines()[0])
    sub = p.add_subparsers(dest="command", required=True, metavar="COMMAND")
    for name, (text, adders) in _commands().items():
        c = sub.add_parser(name, help=text, description=text,
                           formatter_class=argparse.RawDescriptionHelpFormatter)
        for add in [*adders, _task_options]:
            add(c)
    return p


# ---------------------------------------------------------------------------- helpers
def _task_config(a):
    from thrower.task import ThrowConfig

    return from_args(ThrowConfig, a)


def _theta(a, task) -> tuple[np.ndarray, str]:
    from thrower.experiments import load_theta

    if a.from_path is not None:
        return load_theta(a.from_path, task.n_weights), f"best throw from {a.from_path.name}"
    if a.theta is not None:
        theta = np.asarray(a.theta, dtype=float)
        if theta.shape != (task.n_weights,):
            raise InputError(f"--theta: expected {task.n_weights} values, got {theta.size}")
        if not np.all(np.isfinite(theta)):
            raise InputError("--theta has non-finite values (NaN or inf)")
        return theta, ""
    return np.zeros(task.n_weights), "theta = 0"


UNSTABLE = ("the simulation of this throw is unstable (MuJoCo's warnings or a runaway state): "
            "it has no reward; use smaller DMP weights")


def _stable(task, thetas) -> object:
    """The rollout of these throws (B, n_weights); an unstable one is refused (status 2)."""
    r = task.rollout(np.asarray(thetas, dtype=float).reshape(-1, task.n_weights))
    if r.unstable.any():
        raise InputError(UNSTABLE)
    return r


def _progress(a) -> bool:
    return hcli.progress_enabled(a.progress)


def _g(v, spec: str = ".4g") -> str:
    return "none" if v is None else format(v, spec)


# ---------------------------------------------------------------------------- commands
def _cmd_rollout(a) -> int:
    from thrower.task import ThrowTask

    task = ThrowTask(_task_config(a))
    theta, _ = _theta(a, task)
    r = _stable(task, theta[None])
    res = {"theta": theta.tolist(), "reward": float(r.reward[0]),
           "distance_to_target": float(r.distance[0]), "ball_final": r.ball_final[0].tolist(),
           "ball_at_release": r.ball_pos[0, task.config.release_step].tolist(),
           "unstable": bool(r.unstable[0]), "effort": float(r.effort[0]),
           "target": task.target.tolist(), "measure": task.config.measure}
    if a.json:
        print(dumps(res))
        return 0
    x, z = res["ball_final"]
    tx, tz = res["target"]
    print(f"reward {res['reward']:.6g}; ball at t = {r.time[0, -1]:.2f} s: x = {x:.3f} m, "
          f"z = {z:.3f} m; {res['distance_to_target']:.3f} m from the target ({tx:g}, {tz:g})"
          + ("; UNSTABLE simulation" if res["unstable"] else ""))
    return 0


def _cmd_train(a) -> int:
    from thrower import experiments
    from thrower.search import SearchConfig

    cfg, task = from_args(SearchConfig, a), _task_config(a)
    with run_folder(a.out, configs={"search": cfg, "task": task}, command=a.command_line) as tmp:
        s = experiments.train(tmp, cfg, task, ray=a.ray, progress=_progress(a))
    mp, ex = s["mean_policy"], s["exploratory"]
    print(f"{cfg.name}: final mean policy {_g(mp['return'])}{_ci(mp['ci95'])} (reference "
          f"physics), exploratory average {_g(ex['return'])}{_ci(ex['ci95'])}, diverged "
          f"{s['diverged_trials']}/{cfg.trials}, {s['seconds']:.1f} s -> {a.out}")
    if s["diverged_trials"] == cfg.trials:
        print(f"{PROG} train: warning: every trial diverged; the run folder records how, and "
              "holds no best throw (try a smaller --alpha or --sigma0)", file=sys.stderr)
        return EXIT_NOT_CONVERGED
    return 0


def _ci(ci) -> str:
    return f" [{ci[0]:.4g}, {ci[1]:.4g}]" if ci else ""


def _print_sweep(doc: dict, out: Path) -> None:
    print("  final mean policy (theta = mu, reference physics; 95% CI over trials) | "
          "exploratory average of the last iteration")
    for key, s in doc["configurations"].items():
        mp, ex = s["mean_policy"], s["exploratory"]
        print(f"  {key:<30} {_g(mp['return'], '10.4g')}{_ci(mp['ci95']):<22} | "
              f"{_g(ex['return'], '10.4g')}{_ci(ex['ci95']):<22} diverged {s['diverged_trials']}")
    t = doc["timing_s"]
    for part in ("homework", "compare"):
        if f"{part}_sweep" in t:
            print(f"  {part} sweep: {t[f'rollouts_{part}']} rollouts in {t[f'{part}_sweep']:.1f} s")
    if "ray_startup" in t:
        print(f"  Ray start-up: {t['ray_startup']:.1f} s (not counted above)")
    print(f"  results in {out}")


def _sweep(a, parts: Sequence[str]) -> int:
    from thrower import experiments
    from thrower.protocol import SweepConfig

    sweep, task = from_args(SweepConfig, a), _task_config(a)
    failure = None
    with run_folder(a.out, configs={"sweep": sweep, "task": task,
                                    "parts": {"parts": list(parts)}}, command=a.command_line) as tmp:
        try:
            doc = experiments.homework(tmp, task, sweep, parts=parts, ray=a.ray,
                                       progress=_progress(a))
        except experiments.SweepFailed as exc:  # the finished configurations are in the folder
            failure, doc = exc, exc.doc
    _print_sweep(doc, a.out)
    if failure is not None:  # Ray trials failed: exit status 4
        raise ClusterError(f"{failure} (the configurations that finished are in {a.out}; "
                           "summary.json lists the failed trials)")
    return 0


def _cmd_homework(a) -> int:
    return _sweep(a, ("homework", "compare") if a.compare else ("homework",))


def _cmd_compare(a) -> int:
    return _sweep(a, ("compare",))


def _cmd_explore(a) -> int:
    from thrower import exploration

    cfg, task = from_args(exploration.ExploreConfig, a), _task_config(a)
    with run_folder(a.out, configs={"explore": cfg, "task": task}, command=a.command_line) as tmp:
        res = exploration.compare(task, cfg, ray=a.ray, progress=_progress(a))
        exploration.write(tmp, res)
    for name, c in res["curves"].items():
        print(f"  {name:<9} space: mean return {c[:, 0].mean():.4g} -> {c[:, -1].mean():.4g}")
    print(f"  matched action noise {res['action_noise_rad']:.4f} rad per step; results in {a.out}")
    return 0


def _cmd_tune(a) -> int:
    from thrower import tune

    cfg, task = from_args(tune.TuneConfig, a), _task_config(a)  # checked before Ray starts
    ray = a.ray.address if a.ray.ray else None  # tune always runs on Ray
    with run_folder(a.out, configs={"tune": cfg, "task": task}, command=a.command_line) as tmp:
        res = tune.run(cfg, task, ray=ray, progress=_progress(a), log=tmp / "tune.log",
                       verbose=a.verbose)
        tune.write(tmp, res)
    print(tune.table(res), end="")
    b = res["best"]
    print(f"best: {b['method']} sigma0 {b['sigma0']:.3g}, {b['episodes']} episodes/iteration"
          + (f", {tune.settings_text(b['settings'])}" if b["settings"] else "")
          + f": final mean policy {_g(b['mean_policy_return'])} (reference physics); "
          f"{res['total_episodes']} episodes in all; results in {a.out}")
    return 0


def _cmd_render(a) -> int:
    from robokit import video
    from thrower.experiments import iteration_thetas
    from thrower.render import check_stride, render_grid, render_throws
    from thrower.task import ThrowTask

    if a.grid and a.iterations is None:
        raise InputError("--grid needs --iterations")
    if a.iterations is not None and (a.from_path is None or not a.from_path.is_dir()):
        raise InputError("--iterations needs --from a run folder")
    task = ThrowTask(_task_config(a))
    check_stride(task, a.stride)
    video.check_path(a.out)
    video.check_size(a.width, a.height, task.model)
    thetas, labels = iteration_thetas(a.from_path, a.iterations) if a.iterations else ([], [])
    theta, label = _theta(a, task)
    thetas.append(theta)
    labels.append(label)
    _stable(task, np.stack(thetas))  # before any frame: an unstable throw has no video
    render = render_grid if a.grid else render_throws
    info = render(a.out, task, thetas, labels, width=a.width, height=a.height, stride=a.stride,
                  text=not a.no_text)
    print(f"wrote {info['path']}: {info['frames']} frames {a.width}x{a.height} at "
          f"{info['fps']:.0f} fps, rendered at {info['render_fps']:.1f} frames/s")
    return 0


def _cmd_view(a) -> int:
    from robokit import viewer
    from thrower.task import ThrowTask

    task = ThrowTask(_task_config(a))
    theta, label = _theta(a, task)
    if not viewer.has_display():  # before simulating: one line that says what to use
        raise InputError(viewer.no_display_message(PROG))
    r = _stable(task, theta[None])
    viewer.play(task.model, r.state_qpos[0], task.dmp.dt, loop=a.loop,
                title=f"thrower: {label or 'the given theta'}, reward {r.reward[0]:.6g}",
                prog=PROG)
    return 0


def _cmd_bench(a) -> int:
    from thrower import bench
    from thrower.task import ThrowTask

    if a.convergence:
        rows = bench.convergence(bench.CONVERGENCE_SETTINGS, batch_for_cost=a.batch,
                                 repeats=a.repeats, progress=hcli.progress_enabled())
        print(dumps(to_jsonable(rows)) if a.json else bench.convergence_table(rows))
        return 0
    task = ThrowTask(_task_config(a))
    r = bench.run(task, batch=a.batch, repeats=a.repeats, render=a.render, warp=a.warp)
    if a.json:
        print(dumps(to_jsonable(r)))
        return 0
    print(f"thrower bench: {r['batch']} rollouts of {r['physics_steps']} physics steps, threads "
          f"{r['threads']}")
    print(f"  rewards()            {r['rewards_per_s']:10.0f} rollouts/s")
    lo, hi = r["ratio_bare_rounds"]
    print(f"  bare Batch.rollout   {r['bare_per_s']:10.0f} rollouts/s  (ratio {r['ratio_bare']:.2f}"
          f" best to best; {lo:.2f} to {hi:.2f} round by round)")
    print(f"  Python step loop     {r['loop_per_s']:10.1f} rollouts/s  (rewards() is "
          f"{r['ratio_loop']:.0f}x faster)")
    if "warp" in r:
        w = r["warp"]
        print(f"  rewards() on Warp    {w['rewards_per_s']:10.0f} rollouts/s  ({w['device']}, float32; "
              f"first call {w['first_call_s']:.1f} s: kernels and graph capture; largest "
              f"difference from {task.config.backend}: landing {w['landing_diff_mm']:.3g} mm, "
              f"reward {w['reward_diff_rel']:.2g} relative)")
    if "render_fps" in r:
        print(f"  offscreen rendering  {r['render_fps']:10.1f} frames/s at 640x480 "
              f"(MUJOCO_GL={r['gl']})")
    return 0


COMMANDS = {"rollout": _cmd_rollout, "train": _cmd_train, "homework": _cmd_homework,
            "compare": _cmd_compare, "explore": _cmd_explore, "tune": _cmd_tune,
            "render": _cmd_render, "view": _cmd_view, "bench": _cmd_bench}


def _main(argv: Sequence[str] | None) -> int:
    a = build_parser().parse_args(argv)
    a.command_line = [PROG, *(sys.argv[1:] if argv is None else argv)]
    return COMMANDS[a.command](a)


def main(argv: Sequence[str] | None = None) -> int:
    return hcli.run(_main, argv, PROG)


if __name__ == "__main__":
    sys.exit(main())
