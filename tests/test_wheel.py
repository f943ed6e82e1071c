"""A wheel built from the repository, installed (not editable) in a fresh venv, finds its models."""

import subprocess
import sys
import sysconfig
import venv
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]


@pytest.fixture(scope="module")
def wheel_env(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("wheel")
    dist = tmp / "dist"
    subprocess.run([sys.executable, "-m", "pip", "wheel", "--no-deps", "--no-build-isolation",
                    "-q", "-w", str(dist), str(ROOT)], check=True, capture_output=True)
    wheels = list(dist.glob("*.whl"))
    assert len(wheels) == 1
    env_dir = tmp / "venv"
    venv.create(env_dir, with_pip=True)
    py = env_dir / "bin" / "python"
    subprocess.run([str(py), "-m", "pip", "install", "-q", "--no-deps", "--no-index",
                    str(wheels[0])], check=True, capture_output=True)
    # dependencies (mujoco, numpy, ...) come from the test environment, after the wheel's own
    # site-packages, so the project's modules are the wheel's and never the repository's
    site = Path(subprocess.check_output(
        [str(py), "-c", "import sysconfig; print(sysconfig.get_paths()['purelib'])"], text=True
    ).strip())
    (site / "zz_deps.pth").write_text(sysconfig.get_paths()["purelib"] + "\n")
    return py, tmp


def test_wheel_finds_models_outside_repo(wheel_env):
    py, tmp = wheel_env
    work = tmp / "elsewhere"
    work.mkdir()
    code = ("import robokit, spinbot, robokit.paths as p; print(robokit.__file__); print(p.models_dir())")
    out = subprocess.run([str(py), "-c", code], cwd=work, capture_output=True, text=True,
                         check=True).stdout.split()
    assert str(ROOT) not in out[0] and "site-packages" in out[0]
    assert "site-packages" in out[1]
    r = subprocess.run([str(py), "-m", "spinbot", "generate", "--out", "d.txt"], cwd=work,
                       capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    assert (work / "d.txt").is_file()
    for robot_dir in (ROOT / "models").iterdir():
        if robot_dir.is_dir():
            for xml in robot_dir.glob("*.xml"):
                code = ("import mujoco, robokit.paths as p; "
                        f"mujoco.MjModel.from_xml_path(str(p.model_path('{robot_dir.name}', "
                        f"'{xml.name}')))")
                r = subprocess.run([str(py), "-c", code], cwd=work, capture_output=True,
                                   text=True)
                assert r.returncode == 0, (xml, r.stderr)
