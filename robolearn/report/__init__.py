"""One page that answers the homework: ``robolearn report RESULTS_DIR``.

The domains own their parts: each of ``spinbot.results``, ``gridworld.results`` and
``thrower.results`` exports its results layout (``LAYOUT``: the relative paths of its result
files, which the demo scripts' tests use too), a section builder ``section(page)`` and the
headline rows ``glance(page)``. This package only assembles them into one
:class:`~robolearn.report.page.Page`, adds the provenance, and renders it twice
(:mod:`robolearn.report.render`: Markdown through Jinja2, HTML by markdown-it-py inside a
Jinja2 template with autoescaping).

A part whose result files are missing gets a visible note naming the file and the command
that writes it; the report is written in any case. A file that exists but is not valid JSON is
named the same way. Any other exception is a bug and propagates.
"""

from __future__ import annotations

import dataclasses
from pathlib import Path

from gridworld import results as gridworld_results
from robokit.config import check_fields, option
from robokit.errors import InputError
from robolearn.report import provenance
from robolearn.report.page import Page, g, vec
from spinbot import results as spinbot_results
from thrower import results as thrower_results

QUESTIONS = ("5.1a", "5.1b", "5.1c", "5.1d", "5.1e", "5.1f", "5.1g",
             "5.2a", "5.2b", "5.2c", "5.2d", "5.2e",
             "5.3a", "5.3b", "5.3c", "5.3d", "5.3e", "5.3f", "5.4a")
#: the domains' parts, in page order
DOMAINS = (spinbot_results, gridworld_results, thrower_results)
REPORT_FILES = ("report.html", "report.md")


@dataclasses.dataclass(frozen=True)
class ReportConfig:
    """What ``robolearn report`` reads and writes."""

    results: Path = option(help="results folder written by `make demo` (the report is written "
                                "into it as report.html and report.md)", cli=False)
    embed: bool = option(False, help="embed the figures in report.html as data URIs (one "
                                     "portable file) instead of linking them relative to it")
    title: str = option("Robot Learning homework 5: results", help="the report's title")

    def __post_init__(self):
        check_fields(self)
        p = Path(self.results)
        object.__setattr__(self, "results", p)
        if not p.exists():
            raise InputError(f"{p}: no such folder; give the results folder of a run (make demo "
                             "writes results/)")
        if not p.is_dir():
            raise InputError(f"{p}: is a file; give the results folder of a run")
        if not self.title.strip():
            raise InputError("the title must not be empty")


INTRO = ("Results folder: `{name}`. Every number and figure below comes from the files in it; a "
         "part whose results are missing says so and names the command that makes them. "
         "Questions: 5.1a-g (Spinbot model learning), 5.2a-e (gridworld planning), 5.3a-f (ball "
         "throwing by policy search), 5.4a (exploration).")


def glance(page: Page) -> None:
    """The headline numbers, one row per part that has results."""
    page.h2("At a glance", "glance")
    rows = [row for domain in DOMAINS for row in domain.glance(page)]
    if rows:
        page.table(["question", "what", "this run"], rows)
    else:
        page.missing("No results found in this folder: `make demo` writes them.")


def build(results: Path) -> Page:
    """The whole page for the results folder ``results``."""
    page = Page(results)
    glance(page)
    for domain in DOMAINS:
        domain.section(page)
    provenance.section(page, [s for domain in DOMAINS for s in domain.seeds(page)])
    return page


def write(cfg: ReportConfig) -> tuple[Path, Path]:
    """Write report.html and report.md into the results folder (atomically, both checked
    before either is written); their paths."""
    from robokit.atomic import atomic_open, check_writable
    from robolearn.report import render

    paths = [cfg.results / name for name in REPORT_FILES]
    for path in paths:
        check_writable(path)
    page = build(cfg.results)
    intro = INTRO.format(name=cfg.results.name)
    texts = (render.to_html(page, cfg.title, intro, cfg.embed),
             render.to_markdown(page, cfg.title, intro))
    for path, text in zip(paths, texts, strict=True):
        with atomic_open(path, "w", encoding="utf-8") as fh:
            fh.write(text)
    return paths[0], paths[1]


def answered(page: Page) -> list[str]:
    """The question labels (5.1a, ...) that have a heading in the report."""
    return page.questions(QUESTIONS)


__all__ = ["DOMAINS", "QUESTIONS", "ReportConfig", "Page", "answered", "build", "g", "glance",
           "vec", "write"]
