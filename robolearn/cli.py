"""The ``robolearn`` command: ``robolearn report RESULTS_DIR``."""

from __future__ import annotations

import sys
from collections.abc import Sequence
from pathlib import Path

from robokit import cli as hcli
from robokit.config import add_options, from_args

PROG = "robolearn"


def _parser() -> hcli.Parser:
    from robolearn.report import ReportConfig

    p = hcli.Parser(prog=PROG, description="The layer on top of the domains: the one-page "
                    "homework report.")
    sub = p.add_subparsers(dest="command", required=True, metavar="COMMAND")
    r = sub.add_parser("report", help="write RESULTS_DIR/report.html and report.md",
                       description="Write report.html (self-contained) and report.md into a "
                       "results folder written by `make demo`: every homework question with its "
                       "answer, the run's numbers, figures and provenance. Parts whose results "
                       "are missing say so.")
    r.add_argument("results", type=Path, metavar="RESULTS_DIR",
                   help="results folder (make demo writes results/)")
    add_options(r, ReportConfig)
    return p


def _main(argv: Sequence[str] | None) -> int:
    a = _parser().parse_args(argv)
    if a.command == "report":
        from robolearn.report import ReportConfig, write

        cfg = from_args(ReportConfig, a, results=a.results)
        for path in write(cfg):
            print(path)
    return 0


def main(argv: Sequence[str] | None = None) -> int:
    return hcli.run(_main, argv, PROG, uses_mujoco=False)


if __name__ == "__main__":
    sys.exit(main())
