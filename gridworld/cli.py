"""gridworld: value iteration, policy iteration and Q-learning on grid maps (homework 5.2).

States are given as ROW,COL counted from 1, as the homework does. Run
"gridworld COMMAND --help" for each command's options and defaults.

Exit status: 0 done; 2 bad input (one line on stderr, nothing written); 3 done but value or
policy iteration stopped at --max-iter before converging (a warning on stderr, the outputs
say "converged": false); 130 interrupted; 143 terminated.
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence
from dataclasses import fields

from robokit import cli as hcli
from robokit.config import add_options, from_args
from robokit.errors import NotConverged

PROG = "gridworld"
NOT_CONVERGED = NotConverged.exit_status  # 3 (docs/errors.md)


def _add_rewards(p) -> None:
    """``--reward SYM=VALUE`` (repeatable): ModelConfig.rewards, described there."""
    from gridworld.config import ModelConfig

    meta = next(f for f in fields(ModelConfig) if f.name == "rewards").metadata
    p.add_argument(meta["flag"], dest="rewards", type=meta["parse"], action="append", default=[],
                   metavar=meta["metavar"], help=meta["help"])


def build_parser() -> argparse.ArgumentParser:
    from gridworld import config as c

    intro, *rest = __doc__.split("\n\n")
    p = hcli.Parser(prog=PROG, description=intro, epilog="\n\n".join(rest).strip())
    sub = p.add_subparsers(dest="command", required=True, metavar="COMMAND")

    def command(name, text, *configs):
        parser = sub.add_parser(name, help=text, description=text)
        for cls, only in configs:
            group = parser.add_argument_group(cls.__doc__.split("\n")[0].rstrip("."))
            add_options(group, cls, only=only)
            if cls is c.ModelConfig:
                _add_rewards(group)

    model, json_only = (c.ModelConfig, None), ("json",)
    command("solve", "solve one MDP; print the policy and values (a summary for large maps)",
            model, (c.SolveConfig, None), (c.OutputConfig, None))
    command("plot", "solve and write the figures (map, policy, values, mesh) to a run folder",
            model, (c.SolveConfig, None), (c.PlotConfig, None))
    command("horizon", "the action in one state for every horizon 1..max (5.2a)", model,
            (c.HorizonConfig, None), (c.OutputConfig, json_only))
    command("random-map", "write a random map file (the apartment's symbol frequencies)",
            (c.RandomMapConfig, None))
    command("bench", "the solve pipeline on a large random noisy map, against bare bounds",
            (c.BenchConfig, None), (c.OutputConfig, json_only))
    return p


def _configs(a):
    from gridworld.config import ModelConfig, SolveConfig

    return from_args(ModelConfig, a, rewards=tuple(a.rewards)), from_args(SolveConfig, a)


def _finish(sol) -> int:
    if sol.stationary_from is not None:
        print(f"{PROG}: note: the policy is stationary from {sol.stationary_from} steps left on "
              f"(every state gains the same per step); steps {sol.stationary_from}.."
              f"{sol.steps_left} follow from it exactly, without computing them",
              file=sys.stderr)
    if sol.converged:
        return 0
    print(f"{PROG}: warning: not converged: {sol.reason}", file=sys.stderr)
    return NOT_CONVERGED


def _cmd_solve(a, command: list[str]) -> int:
    from gridworld import problem, report
    from gridworld.config import OutputConfig

    model, cfg = _configs(a)
    out = from_args(OutputConfig, a)
    m = problem.build_mdp(model)
    if out.json:
        report.check_json_size(m.shape, "--json")
    if out.out is not None:
        report.check_output_file(out.out, m.shape)
    with report.run_folder(out.plot, model, cfg, command) as folder:
        sol = problem.solve(model, cfg, m=m, panels=folder is not None,
                            progress=hcli.progress_enabled())
        if folder is not None:
            from gridworld import plots

            plots.write_all(folder, sol)
    if out.out is not None:
        report.write(out.out, sol, {"command": command})
    print(report.dumps(report.summary(sol)) if out.json else report.text(sol))
    return _finish(sol)


def _cmd_plot(a, command: list[str]) -> int:
    from gridworld import plots, problem, report
    from gridworld.config import PlotConfig
    from robokit import runfolder

    model, cfg = _configs(a)
    out = from_args(PlotConfig, a)
    with report.run_folder(out.out, model, cfg, command) as folder:
        sol = problem.solve(model, cfg, panels=True, progress=hcli.progress_enabled())
        names = plots.write_all(folder, sol)
    for name in [*names, runfolder.RUN_FILE]:
        print(out.out / name)
    return _finish(sol)


def _cmd_horizon(a, command: list[str]) -> int:
    from gridworld import problem, report
    from gridworld.config import HorizonConfig, ModelConfig

    model = from_args(ModelConfig, a, rewards=tuple(a.rewards))
    res = problem.horizon_sweep(model, from_args(HorizonConfig, a))
    if a.json:
        print(report.dumps(res))
        return 0
    r, c = res["state_1based"]
    print(f"state ({r},{c}) = {res['symbol']!r}: action with T steps left "
          "(T = rewards collected; with 1 step left no action matters)")
    for T, name, n in zip(res["horizons"], res["action_names"], res["n_optimal"], strict=True):
        print(f"  T = {T:3d}: {name}" + (f"  ({n} actions tie)" if n > 1 else ""))
    print("changes at T = " + (", ".join(map(str, res["changes_at"])) or "none"))
    return 0


def _cmd_bench(a, command: list[str]) -> int:
    from gridworld import bench, report
    from gridworld.config import BenchConfig

    r = bench.run(from_args(BenchConfig, a))
    print(report.dumps(r) if a.json else bench.text(r))
    return 0


def _cmd_random_map(a, command: list[str]) -> int:
    from gridworld import maps
    from gridworld.config import RandomMapConfig

    print(maps.write_random_map(from_args(RandomMapConfig, a)))
    return 0


def _main(argv: Sequence[str] | None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    a = build_parser().parse_args(argv)
    return {"solve": _cmd_solve, "plot": _cmd_plot, "horizon": _cmd_horizon,
            "random-map": _cmd_random_map, "bench": _cmd_bench}[a.command](a, [PROG, *argv])


def main(argv: Sequence[str] | None = None) -> int:
    return hcli.run(_main, argv, PROG, uses_mujoco=False)


if __name__ == "__main__":
    sys.exit(main())
