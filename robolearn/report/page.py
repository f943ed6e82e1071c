"""The page that the domains' section builders write into: read access to a results folder and
a Markdown writer.

A section builder is a function ``section(page)`` that a domain owns (``spinbot.results``,
``gridworld.results``, ``thrower.results``); it reads its result files through ``page`` and
appends Markdown to it. The domains never import robolearn: they are handed a :class:`Page`.
The Markdown is rendered to HTML by markdown-it-py (:mod:`robolearn.report.render`).
"""

from __future__ import annotations

import json
import math
import re
from collections.abc import Iterable, Sequence
from pathlib import Path
from typing import Any

_QUESTION = re.compile(r"^(5\.\d[a-z]?)\b")


def g(x: Any, digits: int = 4) -> str:
    """A number in ``digits`` significant digits; '—' for None / NaN."""
    if x is None:
        return "—"
    v = float(x)
    if math.isnan(v):
        return "—"
    if math.isinf(v):
        return "-inf" if v < 0 else "inf"
    return f"{v:.{digits}g}"


def vec(xs: Iterable, digits: int = 4, sep: str = ", ") -> str:
    return sep.join(g(x, digits) for x in xs)


def anchor_of(title: str) -> str:
    """The HTML id of a heading: ``q5-2a`` for "5.2a ...", else a slug of the title."""
    m = _QUESTION.match(title)
    if m:
        return "q" + m.group(1).replace(".", "-")
    return re.sub(r"[^a-z0-9]+", "-", title.lower()).strip("-")


def _cell(x: Any) -> str:
    return str(x).replace("|", "\\|").replace("\n", " ")


class Page:
    """A results folder to read and the Markdown written so far.

    Reading: :meth:`json`, :meth:`text`, :meth:`figures`, :meth:`exists`, and :meth:`need`
    (a file, or a visible note naming it and the command that writes it). A file that exists
    but is not valid JSON or cannot be read is named in a note too (``problems``); every other
    exception is a bug and propagates.
    Writing: :meth:`h2`, :meth:`h3`, :meth:`p`, :meth:`pre`, :meth:`items`, :meth:`table`,
    :meth:`figs`, :meth:`link`, :meth:`missing`; :attr:`markdown` is the result.
    """

    g = staticmethod(g)
    vec = staticmethod(vec)

    def __init__(self, root: Path):
        self.root = Path(root)
        self.parts: list[str] = []
        self.headings: list[tuple[int, str, str]] = []  # (level, title, anchor)
        self.problems: list[str] = []
        self.missing_notes: list[str] = []
        self._json: dict[str, Any] = {}

    # ------------------------------------------------------------------ reading
    def path(self, rel: str) -> Path:
        return self.root / rel

    def exists(self, rel: str) -> bool:
        return (self.root / rel).exists()

    def text(self, rel: str) -> str | None:
        f = self.root / rel
        if not f.is_file():
            return None
        try:
            return f.read_text(encoding="utf-8", errors="replace")
        except OSError as exc:
            self._unreadable(rel, exc)
            return None

    def json(self, rel: str) -> Any:
        """The parsed file (read once), None if it is missing or not JSON (a note says so)."""
        if rel not in self._json:
            text = self.text(rel)
            try:
                self._json[rel] = None if text is None else json.loads(text)
            except ValueError as exc:
                self._unreadable(rel, exc)
                self._json[rel] = None
        return self._json[rel]

    def _unreadable(self, rel: str, exc: Exception) -> None:
        why = f"`{rel}`: unreadable ({type(exc).__name__}: {exc})"
        self.problems.append(why)
        self.missing(why + "; rerun the command that writes it.")

    def need(self, rel: str, command: str, needed_by: str = "") -> Any:
        """The JSON file ``rel``, or None after a note naming it and ``command``."""
        if not self.exists(rel) and not self.root.joinpath(rel).is_symlink():
            self.missing(f"`{rel}` is missing: `{command}` writes it"
                         + (f"; {needed_by} needs it." if needed_by else "."))
            return None
        return self.json(rel)

    def figures(self, folder: str, order: Sequence[str] = ()) -> list[str]:
        """PNG files of ``folder`` (relative paths), those named in ``order`` first."""
        d = self.root / folder
        if not d.is_dir():
            return []
        found = sorted(f.name for f in d.iterdir()
                       if f.suffix.lower() == ".png" and f.is_file() and not f.name.startswith("."))
        first = [n for n in order if n in found]
        return [f"{folder}/{n}" for n in first + [n for n in found if n not in first]]

    # ------------------------------------------------------------------ writing
    def _heading(self, level: int, title: str, anchor: str | None) -> None:
        self.headings.append((level, title, anchor or anchor_of(title)))
        self.parts.append("#" * level + " " + title)

    def h2(self, title: str, anchor: str | None = None) -> None:
        self._heading(2, title, anchor)

    def h3(self, title: str, anchor: str | None = None) -> None:
        self._heading(3, title, anchor)

    def p(self, text: str) -> None:
        self.parts.append(text.strip())

    def pre(self, text: str) -> None:
        self.parts.append("```\n" + text.rstrip("\n") + "\n```")

    def items(self, lines: Iterable[str]) -> None:
        lines = [str(x).replace("\n", " ") for x in lines]
        if lines:
            self.parts.append("\n".join(f"- {x}" for x in lines))

    def table(self, header: Sequence[Any], rows: Iterable[Sequence[Any]]) -> None:
        lines = ["| " + " | ".join(_cell(h) for h in header) + " |",
                 "|" + " --- |" * len(header)]
        lines += ["| " + " | ".join(_cell(c) for c in r) + " |" for r in rows]
        self.parts.append("\n".join(lines))

    def figs(self, paths: Iterable[str], caption: str | Sequence[str]) -> None:
        """Figures side by side (one paragraph); ``caption`` one for all or one per figure."""
        paths = list(paths)
        caps = [caption] * len(paths) if isinstance(caption, str) else list(caption)
        if paths:
            images = "\n".join(f"![{c}]({f})" for f, c in zip(paths, caps, strict=True))
            self.parts.append(images + "\\\n*" + "; ".join(dict.fromkeys(caps)) + "*")

    def link(self, src: str, text: str) -> None:
        self.parts.append(f"[{text}]({src})")

    def missing(self, text: str) -> None:
        self.missing_notes.append(text)
        self.parts.append(f"> **Missing:** {text}")

    @property
    def markdown(self) -> str:
        return "\n\n".join(self.parts) + "\n"

    def questions(self, known: Sequence[str]) -> list[str]:
        """Those of ``known`` (5.1a, ...) that have a heading here."""
        have = {m.group(1) for _, t, _ in self.headings if (m := _QUESTION.match(t))}
        return [q for q in known if q in have]
