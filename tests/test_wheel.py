"""A wheel built from the repository, installed (not editable) in a fresh venv, finds its models."""

import subprocess
import sys
import sysconfig
import venv
from pathlib import Path

import pytest

pytestmark = pytest.mark.slow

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
    # (every site folder of the test environment, with its own .pth files: a virtual
    # environment may reach its packages through one)
    deps = [sysconfig.get_paths()["purelib"], *(p for p in sys.path if p.endswith("site-packages"))]
    (site / "zz_deps.pth").write_text("".join(f"import site; site.addsitedir({p!r})\n"
                                              for p in dict.fromkeys(deps)))
    return py, tmp, wheels[0]


def test_the_wheel_carries_the_one_version(wheel_env):
    """The wheel's metadata, the installed package's __version__ and the source's agree."""
    import zipfile

    import robokit

    py, tmp, wheel = wheel_env
    assert f"-{robokit.__version__}-" in wheel.name
    with zipfile.ZipFile(wheel) as z:
        meta = next(n for n in z.namelist() if n.endswith(".dist-info/METADATA"))
        assert f"Version: {robokit.__version__}\n" in z.read(meta).decode()
    code = ("import importlib.metadata as m, robokit, spinbot, gridworld, thrower, robolearn; "
            "print(m.version('hw5-robot-learning'), robokit.__version__, spinbot.__version__, "
            "gridworld.__version__, thrower.__version__, robolearn.__version__)")
    out = subprocess.run([str(py), "-c", code], cwd=tmp, capture_output=True, text=True,
                         check=True).stdout.split()
    assert out == [robokit.__version__] * 6


def test_wheel_finds_models_outside_repo(wheel_env):
    py, tmp, _ = wheel_env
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
