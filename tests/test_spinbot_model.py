import mujoco
import pytest

from robokit.errors import InputError
from spinbot.model import build_model, joint_ranges, read_params


def test_model_is_source_of_truth():
    m = build_model()
    p = read_params(m)
    assert p.m1 == pytest.approx(1.0, rel=1e-9)
    assert p.m2 == pytest.approx(1.5)
    assert p.g == pytest.approx(9.81)
    assert m.opt.timestep == pytest.approx(0.002)
    lo, hi = joint_ranges(m)[2]
    assert lo > 0, "q3 range must keep away from 0"


def test_overrides_go_through_mjspec():
    m = build_model(m1=0.7, m2=2.2, g=3.7, damping=(0.1, 0.2, 0.3), friction=(1, 2, 3),
                    rotor_inertia=0.04, rate=1000)
    p = read_params(m)
    assert (p.m1, p.m2, p.g) == pytest.approx((0.7, 2.2, 3.7))
    assert p.damping == pytest.approx((0.1, 0.2, 0.3))
    assert p.friction == pytest.approx((1, 2, 3))
    assert p.rotor_inertia == pytest.approx(0.04)
    assert p.timestep == pytest.approx(0.001)


@pytest.mark.parametrize("kw", [dict(m1=0), dict(m2=-1), dict(rate=0), dict(damping=(-1, 0, 0)),
                                dict(g=float("nan"))])
def test_bad_overrides(kw):
    with pytest.raises(InputError):
        build_model(**kw)


def test_gravity_pulls_down_q1():
    m = build_model()
    d = mujoco.MjData(m)
    d.qpos[2] = 0.5
    mujoco.mj_forward(m, d)
    assert d.qacc[0] == pytest.approx(-9.81)  # no control: free fall along q1


def test_overrides_config_validates_and_broadcasts():
    from spinbot.model import ModelOverrides

    assert ModelOverrides(damping=0.5).damping == (0.5, 0.5, 0.5)
    assert ModelOverrides(q3_range=[0.2, 0.9]).q3_range == (0.2, 0.9)
    assert ModelOverrides(m1=2.0).given() == {"m1": 2.0}
    for kw, msg in ((dict(q3_range=(0.0, 1.0)), "reaches 0"), (dict(q3_range=(0.5, 0.2)), "lo < hi"),
                    (dict(kp=(1, 2)), "1 or 3"), (dict(end_effector="hat"), "choose one of"),
                    (dict(rate=float("inf")), "rate"), (dict(rotor_inertia=-1), "rotor")):
        with pytest.raises(InputError, match=msg):
            ModelOverrides(**kw)
    with pytest.raises(InputError, match="unknown model override"):
        build_model(mass=3)
