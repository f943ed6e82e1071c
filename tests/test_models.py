"""Every model folder under models/ follows MuJoCo Menagerie's layout; every scene compiles,
holds its keyframe, steps a second under random controls without a MuJoCo warning, and names
every object of the kinds dm_control's suite names (menagerie conventions)."""

from pathlib import Path

import mujoco
import numpy as np
import pytest

from spinbot.effectors import EFFECTORS
from spinbot.model import build_model

MODELS = Path(__file__).resolve().parents[1] / "models"
FOLDERS = sorted(p for p in MODELS.iterdir() if p.is_dir())
SCENES = sorted(MODELS.glob("*/scene*.xml"))
#: what menagerie ships with every model
LAYOUT = ("README.md", "CHANGELOG.md", "LICENSE", "scene.xml")
#: object kinds that must carry names: (mjtObj, count attribute)
KINDS = (("BODY", "nbody"), ("JOINT", "njnt"), ("GEOM", "ngeom"), ("SITE", "nsite"),
         ("CAMERA", "ncam"), ("LIGHT", "nlight"), ("ACTUATOR", "nu"), ("SENSOR", "nsensor"),
         ("TENDON", "ntendon"), ("EQUALITY", "neq"), ("MATERIAL", "nmat"),
         ("TEXTURE", "ntex"), ("MESH", "nmesh"), ("KEY", "nkey"), ("NUMERIC", "nnumeric"))


@pytest.mark.parametrize("folder", FOLDERS, ids=lambda p: p.name)
def test_model_folder_layout(folder):
    missing = [f for f in LAYOUT if not (folder / f).is_file()]
    assert not missing, f"models/{folder.name} lacks {', '.join(missing)}"
    own = folder / f"{folder.name}.xml"
    assert own.is_file(), f"models/{folder.name} has no {own.name}"
    scene = (folder / "scene.xml").read_text()
    assert f'file="{own.name}"' in scene, "scene.xml includes the model of its folder"
    readme = (folder / "README.md").read_text()
    for xml in folder.glob("*.xml"):
        assert xml.name in readme, f"README.md of {folder.name} does not describe {xml.name}"


def test_every_effector_has_its_folder():
    assert {p.name for p in FOLDERS} >= set(EFFECTORS)


def _models():
    out = [(p.parent.name + "/" + p.name, mujoco.MjModel.from_xml_path(str(p))) for p in SCENES]
    for eff in EFFECTORS:
        out.append((f"spinbot+{eff}", build_model(end_effector=eff)))
    return out


@pytest.mark.parametrize("name,model", _models(), ids=lambda x: x if isinstance(x, str) else "")
def test_scene_steps_one_second_without_warnings(name, model):
    assert SCENES, "no scenes found"
    d = mujoco.MjData(model)
    if model.nkey:
        mujoco.mj_resetDataKeyframe(model, d, 0)
    rng = np.random.default_rng(0)
    lo = np.where(model.actuator_ctrllimited, model.actuator_ctrlrange[:, 0], -1.0)
    hi = np.where(model.actuator_ctrllimited, model.actuator_ctrlrange[:, 1], 1.0)
    ctrl0 = d.ctrl.copy()
    steps = int(round(1.0 / model.opt.timestep))
    for k in range(steps):
        if k % 10 == 0:  # bounded pseudo-random controls around the keyframe's
            d.ctrl[:] = ctrl0 + rng.uniform(lo, hi) * 10
        mujoco.mj_step(model, d)
    assert d.time == pytest.approx(1.0, abs=model.opt.timestep)
    warnings = {mujoco.mjtWarning(i).name: int(d.warning[i].number) for i in range(len(d.warning))
                if d.warning[i].number}
    assert not warnings, warnings
    assert np.all(np.isfinite(d.qpos)) and np.all(np.isfinite(d.qvel))


def test_keyframe_holds_its_pose():
    """The Spinbot's home keyframe is an equilibrium: its ctrl carries the weight."""
    model = mujoco.MjModel.from_xml_path(str(MODELS / "spinbot" / "scene.xml"))
    d = mujoco.MjData(model)
    mujoco.mj_resetDataKeyframe(model, d, 0)
    q0 = d.qpos.copy()
    for _ in range(int(round(1.0 / model.opt.timestep))):
        mujoco.mj_step(model, d)
    assert np.abs(d.qpos - q0).max() < 1e-6, d.qpos - q0


@pytest.mark.parametrize("name,model", _models(), ids=lambda x: x if isinstance(x, str) else "")
def test_every_element_named(name, model):
    for kind, count in KINDS:
        obj = getattr(mujoco.mjtObj, f"mjOBJ_{kind}")
        start = 1 if kind == "BODY" else 0  # the world body
        for i in range(start, getattr(model, count)):
            assert mujoco.mj_id2name(model, obj, i), f"{name}: unnamed {kind.lower()} {i}"


XMLS = sorted(MODELS.glob("*/*.xml"))


@pytest.mark.parametrize("path", XMLS, ids=lambda p: f"{p.parent.name}/{p.name}")
def test_every_xml_file_parses_with_every_mjcf_reader(path):
    """Well-formed XML (no ``--`` inside comments, which MuJoCo tolerates and others do
    not): Python's xml.etree, dm_control's PyMJCF (then 100 physics steps) and MjSpec."""
    import xml.etree.ElementTree as ET

    from dm_control import mjcf

    ET.parse(path)
    model = mjcf.from_path(str(path))
    physics = mjcf.Physics.from_mjcf_model(model)
    t0 = physics.data.time
    for _ in range(100):
        physics.step()
    assert physics.data.time > t0 and np.all(np.isfinite(physics.data.qpos))
    spec = mujoco.MjSpec.from_file(str(path))
    assert spec.compile() is not None


def test_xml_files_are_found():
    assert {p.parent.name for p in XMLS} == {p.name for p in FOLDERS} and len(XMLS) >= 8
