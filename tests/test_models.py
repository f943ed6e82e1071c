"""Every scene in models/ compiles, steps a second under random controls without a MuJoCo
warning, and names every body, joint, actuator, site and camera (menagerie conventions)."""

from pathlib import Path

import mujoco
import numpy as np
import pytest

from spinbot.model import build_model

MODELS = Path(__file__).resolve().parents[1] / "models"
SCENES = sorted(MODELS.glob("*/scene*.xml"))


def _models():
    out = [(p.parent.name + "/" + p.name, mujoco.MjModel.from_xml_path(str(p))) for p in SCENES]
    for eff in ("gripper", "racket"):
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


@pytest.mark.parametrize("name,model", _models(), ids=lambda x: x if isinstance(x, str) else "")
def test_every_element_named(name, model):
    for kind, n in (("body", model.nbody), ("joint", model.njnt), ("actuator", model.nu),
                    ("site", model.nsite), ("camera", model.ncam)):
        start = 1 if kind == "body" else 0  # the world body
        for i in range(start, n):
            obj = getattr(model, kind)(i)
            assert obj.name, f"{name}: unnamed {kind} {i}"
