"""robolearn report: the one-page homework report, on results written by the real tools.

A small run of the tools (the demo's commands with fewer iterations) fills a results folder;
the report must answer every question with that run's numbers, be well-formed HTML whose
images all resolve and that loads nothing from the network, and say so where parts are
missing."""

import base64
import html.parser
import json
import re
import subprocess
import sys
import xml.etree.ElementTree as ET
from pathlib import Path

import pytest

from gridworld.results import LAYOUT as GRID
from robolearn import report
from spinbot.results import LAYOUT as SPIN
from thrower.results import LAYOUT as THROW

MAKE_RESULTS = r"""
import contextlib, io, sys
from pathlib import Path
from spinbot.cli import main as spinbot
from gridworld.cli import main as gridworld
from thrower.cli import main as thrower
out = Path(sys.argv[1])

def run(f, *args, stdout=None):
    buf = io.StringIO()
    with contextlib.redirect_stdout(buf):
        assert f(list(args)) == 0, args
    if stdout:
        (out / stdout).parent.mkdir(parents=True, exist_ok=True)
        (out / stdout).write_text(buf.getvalue())

from gridworld.results import LAYOUT as G
from spinbot.results import LAYOUT as S
from thrower.results import LAYOUT as T
run(spinbot, "identify", "--course", "--model", "rigid", "--plot", str(out / S["course_figures"]))
run(gridworld, "plot", "--horizon", "15", "--out", str(out / G["finite"]))
run(gridworld, "horizon", "--state", "9,4", "--json", stdout=G["horizon"])
run(gridworld, "plot", "--horizon", "15", "--stochastic", "--out", str(out / G["noisy"]))
run(thrower, "homework", "--out", str(out / T["homework_figures"]), "--trials", "2", "--iterations",
    "3", "--episodes", "5", "--threads", "1", "--no-compare")
run(thrower, "explore", "--out", str(out / T["exploration_figures"]), "--trials", "2",
    "--iterations", "3", "--episodes", "5", "--probe", "20", "--threads", "1")
"""


@pytest.fixture(scope="module")
def results(tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("results")
    subprocess.run([sys.executable, "-c", MAKE_RESULTS, str(out)], check=True, timeout=600)
    return out


def robolearn(*args):
    return subprocess.run([sys.executable, "-m", "robolearn", *args], capture_output=True,
                          text=True, timeout=300)


class TagChecker(html.parser.HTMLParser):
    """Every element closed in order; collects img src and link href."""

    VOID = {"meta", "img", "br", "hr", "link", "input"}

    def __init__(self):
        super().__init__()
        self.stack, self.src, self.href, self.errors = [], [], [], []

    def handle_starttag(self, tag, attrs):
        a = dict(attrs)
        if tag == "img":
            self.src.append(a.get("src"))
        if tag == "a":
            self.href.append(a.get("href"))
        if tag not in self.VOID:
            self.stack.append(tag)

    def handle_startendtag(self, tag, attrs):
        self.handle_starttag(tag, attrs)
        if tag not in self.VOID:
            self.stack.pop()

    def handle_endtag(self, tag):
        if tag in self.VOID:
            return
        if not self.stack or self.stack[-1] != tag:
            self.errors.append(f"unexpected </{tag}> (open: {self.stack[-3:]})")
        else:
            self.stack.pop()


def check_html(path: Path, embed: bool = False) -> TagChecker:
    text = path.read_text(encoding="utf-8")
    assert text.startswith("<!DOCTYPE html>")
    ET.fromstring(text.split("\n", 1)[1])  # well-formed (XHTML-style: every tag closed)
    checker = TagChecker()
    checker.feed(text)
    checker.close()
    assert checker.errors == [] and checker.stack == []
    # self-contained: nothing is fetched from the network (no script, no remote URL)
    assert "<script" not in text and not re.search(r"(src|href)=\"(https?:)?//", text)
    for src in checker.src:
        if embed:
            assert src.startswith("data:image/png;base64,")
        else:
            assert not src.startswith(("data:", "/")) and (path.parent / src).is_file(), src
    for href in checker.href:
        assert href.startswith("#") or (path.parent / href).is_file(), href
    return checker


def test_report_answers_every_question_with_this_runs_numbers(results):
    proc = robolearn("report", str(results))
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout.split() == [str(results / "report.html"), str(results / "report.md")]
    page = check_html(results / "report.html")
    md = (results / "report.md").read_text()
    built = report.build(results)
    assert report.answered(built) == list(report.QUESTIONS)
    for q in report.QUESTIONS:  # a heading per question, in both renderings
        assert re.search(rf"^### {re.escape(q)} ", md, re.M), q
        assert f'id="q{q.replace(".", "-")}"' in (results / "report.html").read_text(), q
    assert "Missing" not in md.split("### 5.1g")[0]  # 5.1a-f are complete here

    # the run's own numbers appear: identified parameters with standard errors and the
    # verdicts spinbot identify wrote ...
    course = json.loads((results / SPIN["course"]).read_text())
    for name, d in course["parameters"].items():
        assert f"| {name} | {report.g(d['value'], 6)} | {report.g(d['stderr'], 3)} |" in md
    for v in course["verdicts"]:
        assert f"- {v}" in md
    # ... gridworld answers (the noisy action counts, the horizon at which (9,4) changes) ...
    noisy = json.loads((results / GRID["noisy"] / "summary.json").read_text())
    for action, n in noisy["action_counts"].items():
        assert f"{action} {n}" in md
    assert "| 11-30 | right |" in md
    # ... the exploratory average with its interval of every configuration ...
    hw = json.loads((results / THROW["homework"]).read_text())
    for s in hw["configurations"].values():
        lo, hi = s["final_ci95"]
        assert f"| {report.g(s['final_mean_return'])} | [{report.g(lo)}, {report.g(hi)}] |" in md
    ex = json.loads((results / THROW["exploration"]).read_text())
    assert report.g(ex["final_mean_return_parameter"]) in md
    m = ex["measurements"]  # 5.4a explained from the experiment's own measurements
    assert f"| {report.g(m['landing_spread_mm']['parameter'], 3)} | " \
           f"{report.g(m['landing_spread_mm']['action'], 3)} |" in md
    assert f"only {report.g(100 * m['action_energy_in_span'], 2)}% of its energy" in md
    # ... and the figures of those runs, the same in both files: every spinbot and thrower
    # figure, each gridworld run's policy
    shown = sorted(page.src)
    assert shown == sorted(re.findall(r"!\[[^\]]*\]\(([^)]+)\)", md))
    pngs = {str(p.relative_to(results)) for folder in ("spinbot", "thrower")
            for p in (results / folder).rglob("*.png")}
    pngs |= {str(p.relative_to(results)) for p in results.glob("gridworld/*/policy.png")}
    assert len(pngs) == 10 and pngs <= set(shown)
    # parts this small run did not produce get a visible note: the file and its command
    assert (f"> **Missing:** `{GRID['discounted']}/summary.json` is missing: `gridworld plot "
            "--gamma 0.8 --out results/gridworld/c_gamma08` writes it") in md
    # --no-compare: no empty value, the natural gradient's absence said
    assert " — s." not in md and "no natural-gradient run in this summary" in md


def test_embedded_figures_are_the_files(results, tmp_path):
    cfg = report.ReportConfig(results=results, embed=True)
    html_path, _ = report.write(cfg)
    page = check_html(html_path, embed=True)
    files = {base64.b64decode(s.split(",", 1)[1]) for s in page.src}
    assert (results / SPIN["course_figures"] / "joint2.png").read_bytes() in files


def test_missing_results_say_so(tmp_path):
    proc = robolearn("report", str(tmp_path))
    assert proc.returncode == 0, proc.stderr
    check_html(tmp_path / "report.html")
    md = (tmp_path / "report.md").read_text()
    for q in report.QUESTIONS:  # still every question, each part saying what is missing
        assert f"### {q} " in md
    for rel, command in ((SPIN["course"], "spinbot identify --course"),
                         (f"{GRID['finite']}/summary.json", "gridworld plot --horizon 15"),
                         (GRID["horizon"], "gridworld horizon --state 9,4"),
                         (THROW["homework"], "thrower homework"),
                         (THROW["exploration"], "thrower explore")):
        assert re.search(rf"> \*\*Missing:\*\* `{re.escape(rel)}` is missing: `{command}", md), rel
    assert "No run.json records" in md


def test_text_is_escaped_in_html(tmp_path):
    (tmp_path / "thrower/exploration").mkdir(parents=True)
    (tmp_path / THROW["exploration"]).write_text("<script>alert(1)</script>")
    html_path, md_path = report.write(report.ReportConfig(results=tmp_path,
                                                          title="<b>mine</b> & yours"))
    text = html_path.read_text()
    assert "<script" not in text and "&lt;b&gt;mine&lt;/b&gt; &amp; yours" in text
    check_html(html_path)


def test_unreadable_files_are_named_and_bugs_propagate(tmp_path):
    (tmp_path / "spinbot/course").mkdir(parents=True)
    (tmp_path / SPIN["course"]).write_text("{not json")
    html_path, md_path = report.write(report.ReportConfig(results=tmp_path))
    md = md_path.read_text()
    assert f"`{SPIN['course']}`: unreadable (JSONDecodeError" in md
    check_html(html_path)
    # a summary of another shape is no "rerun make demo": the error is not hidden
    (tmp_path / "thrower/homework").mkdir(parents=True)
    (tmp_path / THROW["homework"]).write_text('{"configurations": 3}')
    with pytest.raises(AttributeError):
        report.build(tmp_path)


def test_bad_results_folder_is_one_line_exit_2(tmp_path):
    proc = robolearn("report", str(tmp_path / "nope"))
    assert proc.returncode == 2
    assert proc.stderr.count("\n") == 1 and "no such folder" in proc.stderr
    (tmp_path / "f").write_text("x")
    proc = robolearn("report", str(tmp_path / "f"))
    assert proc.returncode == 2 and "is a file" in proc.stderr


def test_a_folder_in_the_way_is_refused_before_anything_is_written(tmp_path):
    (tmp_path / "report.html").mkdir()
    proc = robolearn("report", str(tmp_path))
    assert proc.returncode == 2 and proc.stderr.count("\n") == 1, proc.stderr
    assert "report.html" in proc.stderr and "is a folder" in proc.stderr
    assert sorted(p.name for p in tmp_path.iterdir()) == ["report.html"]


def test_the_gridworld_demo_writes_where_the_report_reads(tmp_path):
    script = (Path(__file__).resolve().parents[1] / "scripts/demo-gridworld.sh").read_text()
    assert "from gridworld.results import shell" in script
    root = tmp_path / "my results"
    code = ('eval "$("$0" -c \'import sys; from gridworld.results import shell; '
            'print(shell(sys.argv[1]))\' "$1")"; ' + "; ".join(f'echo "${k}"' for k in GRID))
    out = subprocess.run(["bash", "-c", code, sys.executable, str(root)], capture_output=True,
                         text=True, check=True).stdout.splitlines()
    assert out == [str(root / rel) for rel in GRID.values()]
    for key in GRID:  # every path the script writes is a layout path
        assert f'"${key}"' in script or f'"${{{key}' in script, key


def test_method_table_headlines_the_mean_policy(results, tmp_path):
    hw = json.loads((results / THROW["homework"]).read_text())
    for i, s in enumerate(hw["configurations"].values()):  # what thrower homework now records
        s["mean_policy"] = {"return": -100.0 - i, "ci95": [-120.0 - i, -80.0 - i],
                            "physics": "reference"}
        s["exploratory"] = {"return": -1000.0 - i, "ci95": [-1200.0 - i, -800.0 - i]}
    (tmp_path / "thrower/homework").mkdir(parents=True)
    (tmp_path / THROW["homework"]).write_text(json.dumps(hw))
    page = report.build(tmp_path)
    md = page.markdown
    first = next(iter(hw["configurations"].values()))
    assert "| method | final mean policy return (reference physics) | 95% CI |" in md
    assert f"| {first['name']} | -100 | [-120, -80] | -1000 | [-1200, -800] | 0 of 2 |" in md
    assert "no mean-policy returns" not in md
    best = max(hw["configurations"].values(), key=lambda s: s["mean_policy"]["return"])
    assert f"| 5.3 | best final mean policy | -100 ({best['name']}) |" in md
    # the best single episode is reported, labelled, and not in the headlines
    glance = md.split("## 5.1")[0]
    assert "best episode" not in glance.lower() and "single best episode" in md


def test_the_thrower_section_names_configurations_of_the_one_table():
    from thrower import protocol, results

    assert set(results.KEYS.values()) <= set(protocol.LABELS)
