"""The report's provenance part: every run record (run.json) of the results folder, the seeds
the domains found, and the environment that wrote the report."""

from __future__ import annotations

import time

from robolearn.report.page import Page, g

_VERSIONS = ("hw5-robot-learning", "mujoco", "numpy")


def _run_rows(page: Page) -> tuple[list[list[str]], dict]:
    rows, machine = [], {}
    for f in sorted(page.root.rglob("run.json")):
        rel = f.relative_to(page.root)
        d = page.json(rel.as_posix())
        if d is None:
            continue
        cmd = d["command"]  # robokit.runfolder writes every field below
        rows.append([rel.parent.as_posix(), " ".join(cmd) if isinstance(cmd, list) else str(cmd),
                     g(d["seconds"], 3), d["started"],
                     ", ".join(f"{k} {v}" for k, v in d["versions"].items() if k in _VERSIONS)])
        machine = machine or d["machine"]
    return rows, machine


def section(page: Page, seeds: list[str]) -> None:
    from robokit import provenance as prov

    page.h2("Provenance", "provenance")
    rows, machine = _run_rows(page)
    if rows:
        page.p("Each run folder's record (run.json): the command, its wall time and versions.")
        page.table(["run folder", "command", "seconds", "started", "versions"], rows)
        if machine:
            page.p("Machine: " + ", ".join(f"{k} {v}" for k, v in machine.items()) + ".")
    else:
        page.missing("No run.json records in this results folder: `make demo` writes one per "
                     "run folder. The versions below are those of the environment that wrote "
                     "the report.")
    if seeds:
        page.p("Seeds: " + "; ".join(seeds) + ".")
    page.p("Report written " + time.strftime("%Y-%m-%d %H:%M:%S %Z") + " with "
           + ", ".join(f"{k} {v}" for k, v in prov.versions().items() if v) + "; machine "
           + ", ".join(f"{k} {v}" for k, v in prov.machine().items()) + ".")
    if page.problems:
        page.p("Files that could not be read:")
        page.items(page.problems)
