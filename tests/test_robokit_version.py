"""One version: robokit.__version__ is the source (pyproject reads it through hatch), every
package re-exports it, run.json records it (the wheel's metadata: tests/test_wheel.py)."""

import json
import re
import tomllib
from pathlib import Path

import robokit

ROOT = Path(__file__).resolve().parents[1]


def test_pyproject_reads_the_version_from_robokit():
    project = tomllib.loads((ROOT / "pyproject.toml").read_text())
    assert "version" not in project["project"] and "version" in project["project"]["dynamic"]
    path = project["tool"]["hatch"]["version"]["path"]
    assert path == "robokit/__init__.py"
    text = (ROOT / path).read_text()
    assert re.findall(r'^__version__ = "([^"]+)"$', text, re.M) == [robokit.__version__]
    assert re.fullmatch(r"\d+\.\d+\.\d+", robokit.__version__)


def test_every_package_has_the_same_version():
    import gridworld
    import robolearn
    import spinbot
    import thrower

    for package in (spinbot, gridworld, thrower, robolearn):
        assert package.__version__ == robokit.__version__, package.__name__


def test_run_json_records_the_version(tmp_path):
    from robokit.runfolder import run_folder

    with run_folder(tmp_path / "run", configs={}):
        pass
    run = json.loads((tmp_path / "run" / "run.json").read_text())
    assert run["versions"]["hw5-robot-learning"] == robokit.__version__
