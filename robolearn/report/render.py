"""The report's two renderings: Markdown through a Jinja2 template, HTML by markdown-it-py (raw
HTML off, so every text is escaped) inside a Jinja2 template with autoescaping.

The HTML is self-contained: inline CSS, no script, no network; figures are linked relative to
the results folder, or embedded as data URIs (``embed``).
"""

from __future__ import annotations

import base64
from functools import cache
from pathlib import Path

import jinja2
from markdown_it import MarkdownIt
from markupsafe import Markup

from robolearn.report.page import Page


@cache
def _env(autoescape: bool) -> jinja2.Environment:
    return jinja2.Environment(loader=jinja2.PackageLoader("robolearn.report", "templates"),
                              autoescape=autoescape, keep_trailing_newline=True,
                              undefined=jinja2.StrictUndefined)


@cache
def _markdown() -> MarkdownIt:
    # commonmark with tables; xhtmlOut (<img ... />) so that the page is also well-formed XML
    return MarkdownIt("commonmark", {"html": False, "xhtmlOut": True}).enable("table")


def to_markdown(page: Page, title: str, intro: str) -> str:
    return _env(False).get_template("report.md.j2").render(title=title, intro=intro,
                                                           body=page.markdown)


def _data_uri(root: Path, src: str) -> str:
    return "data:image/png;base64," + base64.b64encode((root / src).read_bytes()).decode("ascii")


def body_html(page: Page, embed: bool = False) -> str:
    """The page's Markdown as HTML: headings carry their anchors, figures are linked or
    embedded."""
    md = _markdown()
    tokens = md.parse(page.markdown)
    anchors = iter(a for _, _, a in page.headings)
    for tok in tokens:
        if tok.type == "heading_open":
            tok.attrSet("id", next(anchors))
        for child in tok.children or ():
            if embed and child.type == "image":
                child.attrSet("src", _data_uri(page.root, str(child.attrGet("src"))))
    return md.renderer.render(tokens, md.options, {})


def to_html(page: Page, title: str, intro: str, embed: bool = False) -> str:
    env = _env(True)
    css = env.loader.get_source(env, "report.css")[0]
    nav = [(a, t) for level, t, a in page.headings if level == 2]
    intro_html = _markdown().render(intro)
    return env.get_template("report.html.j2").render(
        title=title, css=Markup(css), nav=nav,
        body=Markup(intro_html + body_html(page, embed)))
