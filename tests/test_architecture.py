"""The package layout: dependencies point one way, importing does nothing, nothing outside
the repository is referred to."""

import ast
import json
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
PACKAGES = ("robokit", "robolearn", "spinbot", "gridworld", "thrower")
#: who may import whom: the foundation nothing, the domains the foundation, robolearn all
ALLOWED = {
    "robokit": set(),
    "spinbot": {"robokit"},
    "gridworld": {"robokit"},
    "thrower": {"robokit"},
    "robolearn": {"robokit", "spinbot", "gridworld", "thrower"},
}


def imports_of(package: str) -> dict[str, set[str]]:
    """For each module file of ``package``: the project packages it imports."""
    out = {}
    for path in sorted((ROOT / package).rglob("*.py")):
        tree = ast.parse(path.read_text(), filename=str(path))
        found = set()
        for node in ast.walk(tree):
            if isinstance(node, ast.Import):
                names = [a.name for a in node.names]
            elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
                names = [node.module]
            else:
                continue
            found |= {n.split(".")[0] for n in names if n.split(".")[0] in PACKAGES}
        out[str(path.relative_to(ROOT))] = found - {package}
    return out


@pytest.mark.parametrize("package", PACKAGES)
def test_dependencies_point_one_way(package):
    for module, deps in imports_of(package).items():
        assert deps <= ALLOWED[package], f"{module} imports {sorted(deps - ALLOWED[package])}"


def test_package_graph_has_no_cycle():
    graph = {p: set().union(*imports_of(p).values()) for p in PACKAGES}
    seen, stack = set(), set()

    def visit(p):
        assert p not in stack, f"import cycle through {p}"
        if p in seen:
            return
        stack.add(p)
        for q in graph[p]:
            visit(q)
        stack.remove(p)
        seen.add(p)

    for p in PACKAGES:
        visit(p)


@pytest.mark.parametrize("package", PACKAGES)
def test_importing_a_package_changes_nothing(package):
    # Gymnasium sets PYGAME_HIDE_SUPPORT_PROMPT when it is imported; robolearn imports it to
    # register its environments, so its baseline is taken after gymnasium's own import
    pre = "import gymnasium\n" if package == "robolearn" else ""
    code = (
        "import os, sys, json\n"
        f"{pre}"
        "before = dict(os.environ)\n"
        f"import {package}\n"
        "heavy = sorted(m for m in ('mujoco', 'matplotlib', 'dm_control', 'ray', 'gymnasium')"
        " if m in sys.modules)\n"
        "print(json.dumps({'env': dict(os.environ) == before, 'heavy': heavy}))\n"
    )
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, cwd=ROOT,
                       env={k: v for k, v in __import__("os").environ.items()
                            if k not in ("MUJOCO_GL", "PYOPENGL_PLATFORM")})
    assert r.returncode == 0 and r.stderr == "", r.stderr
    out = json.loads(r.stdout)
    assert out["env"], f"import {package} changed os.environ"
    # robolearn registers its Gymnasium environments on import (by entry-point strings: the
    # environments' modules, mujoco included, load on gymnasium.make)
    allowed = ["gymnasium"] if package == "robolearn" else []
    assert out["heavy"] == allowed, f"import {package} imported {out['heavy']}"


def test_a_notebook_keeps_its_matplotlib_backend():
    code = ("import matplotlib; matplotlib.use('svg'); import thrower, spinbot, gridworld; "
            "import thrower.experiments, spinbot.plots, gridworld.plots; "
            "print(matplotlib.get_backend())")
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, cwd=ROOT)
    assert r.returncode == 0, r.stderr
    assert r.stdout.strip() == "svg" and r.stderr == ""


#: paths of the course's shared folder beside a checkout, which users and their CI lack
OUTSIDE = ("../" + "shared", "/" + "shared/data")


def test_nothing_refers_outside_the_repository():
    bad = []
    for path in ROOT.rglob("*"):
        if any(part in (".git", ".venv", "results", "__pycache__", ".pytest_cache",
                        ".ruff_cache", "build", "dist") for part in path.relative_to(ROOT).parts):
            continue
        if path.is_file() and path.suffix in (".py", ".sh", ".md", ".toml", ".xml", ".cfg", "") \
                and path.stat().st_size < 1_000_000:
            try:
                text = path.read_text()
            except UnicodeDecodeError:
                continue
            if any(n in text for n in OUTSIDE):
                bad.append(str(path.relative_to(ROOT)))
    assert bad == [], f"files that refer outside the repository: {bad}"


def test_every_package_has_a_version_and_types():
    import robokit

    for p in PACKAGES:
        assert (ROOT / p / "py.typed").is_file(), p
        assert (ROOT / p / "README.md").is_file(), p
        mod = __import__(p)
        assert mod.__version__ == robokit.__version__
