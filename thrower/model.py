"""The thrower's settings and its model: :class:`ThrowConfig` (the homework's by default),
:func:`build_model` (the scene compiled with the config's overrides, through ``MjSpec`` in one
place) and :class:`ModelParameters` (what the task reads back from the compiled model).

The model (``models/thrower/scene.xml``) is the single source of truth: gains, gravity
compensation, torque limits, the timestep and the target are read from the compiled model; a
:class:`ThrowConfig` field left at ``None`` means "the model's value".
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import mujoco
import numpy as np

from robokit.config import check_fields, option
from robokit.errors import InputError
from robokit.paths import model_path
from thrower import physics as ph
from thrower.dmp import COURSE, DMP

TARGET_MEASURES = ("final", "closest", "height")
RELEASE_TIME = 0.5
"""The course's release time [s]: the weld ``hold`` is switched off at this sample."""
RELEASE_STEP = round(RELEASE_TIME / COURSE.dt)
ARM_JOINTS = ("shoulder", "elbow")
ARM_BODIES = ("upper_arm", "forearm")
REWARD_DISTANCE_WEIGHT = 1e4
"""The course's reward R = -1e4 |b_T - target|^2 - 1e-4 sum_k |u_k|^2."""
REWARD_EFFORT_WEIGHT = 1e-4
PHYSICS = ("accurate", "fast", "reference")
BACKENDS = ("cpu", "warp")
FAST_SUBSTEPS = 3
"""Substeps of ``physics='fast'``: one simulation at 0.01/3 s, the physics before issue 9."""
DEFAULT_SUBSTEPS = {"fast": FAST_SUBSTEPS, "reference": ph.REFERENCE_SUBSTEPS}
"""Substeps where ``ThrowConfig.substeps`` is None; ``accurate``: the model's timestep (0.0025 s,
4 substeps; its pairs (4, 2) and (2, 1)), chosen by measurement (``models/thrower/README.md``)."""


@dataclass(frozen=True)
class ThrowConfig:
    """Task settings (the homework's by default). ``None`` means the model's value."""

    kp: float | None = option(None, help="PD position gain of both joints", unit="N m/rad",
                              default_text="the model's value, 1400", low=0, low_open=True,
                              nullable=True)
    kd: float | None = option(None, help="PD velocity gain of both joints", unit="N m s/rad",
                              default_text="the model's value with the model's kp, else 2 sqrt(kp)",
                              low=0, nullable=True)
    gravity_compensation: bool | None = option(
        None, help="cancel gravity on the arm's links (gravcomp); the course's toy arm feels none",
        default_text="the model's value: on")
    torque_limit: float | None = option(None, help="|u| limit per joint", unit="N m",
                                        default_text="the model's value: none", low=0,
                                        low_open=True, nullable=True)
    release_step: int = option(RELEASE_STEP, help="sample index at which the ball is released "
                               f"({RELEASE_STEP} = {RELEASE_TIME:g} s at 100 Hz)", integer=True,
                               low=1)
    target: tuple[float, float] | None = option(
        None, n=2, help="target (x, z) relative to the shoulder", unit="m",
        default_text="the scene's site 'target', (2, 1)")
    measure: str = option("final", choices=TARGET_MEASURES,
                          help="target measure: ball at the last sample (course), closest "
                               "approach after the release, or where it comes down through the "
                               "target's height")
    physics: str = option(
        "accurate", choices=PHYSICS,
        help="accurate: implicitfast runs at the timestep and twice it extrapolated state by "
             "state up to 40 ms before the release, RK4 over those 40 ms, the ball's flight in "
             "closed form, and after the release a pair at twice and four times the timestep "
             "for the arm: within 1 mm and 1 percent of the reference at about 1.9x the cost of "
             "fast; fast: one run at 3 substeps, up to 8 cm off; reference: RK4 at 32 substeps, "
             "converged, about 36x the cost of fast")
    substeps: int | None = option(None, help="physics steps per control step (the physics "
                                  "timestep is the DMP's dt / substeps); accurate also runs "
                                  "max(2, substeps // 2), and after the release that and "
                                  "max(1, substeps // 4); it needs >= 3",
                                  default_text="accurate: the model's timestep, 4 (with 2, then 2 "
                                               "and 1); fast: 3; reference: 32",
                                  integer=True, low=1, nullable=True)
    threads: int = option(0, help="rollout threads of the cpu backend (0: all CPUs)",
                          integer=True, low=0)
    backend: str = option("cpu", choices=BACKENDS,
                          help="cpu: mujoco.batch; warp: MuJoCo Warp (float32, needs the [gpu] "
                               "extra and a CUDA device, or --warp-device cpu)")
    warp_device: str | None = option(None, help="Warp device of the warp backend (cuda:0, cpu)",
                                     default_text="the first CUDA device")
    dmp: DMP = option(factory=lambda: COURSE, cli=False, help="the movement primitive")

    def __post_init__(self):
        check_fields(self)
        if self.gravity_compensation is not None and not isinstance(self.gravity_compensation,
                                                                     (bool, np.bool_)):
            raise InputError(f"gravity_compensation must be True, False or None, "
                             f"got {self.gravity_compensation!r}")
        if not isinstance(self.dmp, DMP):
            raise InputError(f"dmp must be a thrower.DMP, got {type(self.dmp).__name__}")
        if not self.release_step < self.dmp.steps:
            raise InputError(f"release_step must be an integer in 1..{self.dmp.steps - 1}, "
                             f"got {self.release_step!r}")
        if self.target is not None:
            t = self.target
            if (isinstance(t, (str, bytes)) or not hasattr(t, "__len__") or len(t) != 2
                    or not all(isinstance(v, (int, float, np.number)) and not isinstance(v, bool)
                               and math.isfinite(v) for v in t)):
                raise InputError(f"target must be two finite numbers (x, z) [m], got {t!r}")
            object.__setattr__(self, "target", (float(t[0]), float(t[1])))
        for name, value, valid in (("physics", self.physics, PHYSICS),
                                   ("measure", self.measure, TARGET_MEASURES),
                                   ("backend", self.backend, BACKENDS)):
            if value not in valid:
                raise InputError(f"unknown {name} {value!r}; use {', '.join(valid)}")
        if self.physics == "accurate" and self.substeps is not None and self.substeps < 3:
            raise InputError(_accurate_substeps_message(self.substeps))


def _accurate_substeps_message(sub: int) -> str:
    return (f"physics 'accurate' needs substeps >= 3 (it extrapolates from a second run at "
            f"max(2, substeps // 2) substeps), got {sub}; use physics 'fast' for fewer")


def build_model(config: ThrowConfig | None = None) -> mujoco.MjModel:
    """Compile the thrower scene, applying the config's overrides (the fields not ``None``)."""
    config = config or ThrowConfig()
    spec = mujoco.MjSpec.from_file(str(model_path("thrower", "scene.xml")))
    substeps = config.substeps or DEFAULT_SUBSTEPS.get(config.physics)
    if substeps is not None:
        spec.option.timestep = config.dmp.dt / substeps
    if config.physics == "reference":
        spec.option.integrator = mujoco.mjtIntegrator.mjINT_RK4
    for joint in ARM_JOINTS:
        act = spec.actuator(joint)
        kp, kd = -act.biasprm[1], -act.biasprm[2]
        if config.kp is not None:
            kp = float(config.kp)
            kd = 2.0 * math.sqrt(kp)
        if config.kd is not None:
            kd = float(config.kd)
        act.biasprm = [0.0, -kp, -kd] + [0.0] * 7
        if config.torque_limit is not None:
            act.forcelimited = mujoco.mjtLimited.mjLIMITED_TRUE
            act.forcerange = [-config.torque_limit, config.torque_limit]
    if config.gravity_compensation is not None:
        for body in ARM_BODIES:
            spec.body(body).gravcomp = 1.0 if config.gravity_compensation else 0.0
    m = spec.compile()
    # the keyframe holds its pose with these gains: ctrl = kp q_home (the PD pushes
    # ctrl - kp q - kd qd), as the model's own keyframe does for the model's kp
    key = m.keyframe("home").id
    for joint in ARM_JOINTS:
        a = m.actuator(joint).id
        m.key_ctrl[key, a] = -m.actuator_biasprm[a, 1] * m.key_qpos[key, m.jnt_qposadr[m.joint(joint).id]]
    return m


@dataclass(frozen=True)
class ModelParameters:
    """What the task reads back from the compiled model."""

    kp: float  # [N m/rad]
    kd: float  # [N m s/rad]
    torque_limit: float | None  # [N m]
    gravity_compensation: bool
    timestep: float  # [s]
    substeps: int  # physics steps per control step
    target: tuple[float, float]  # (x, z) [m] from the shoulder (the site 'target')

    @classmethod
    def read(cls, m: mujoco.MjModel, dt: float) -> ModelParameters:
        acts = [m.actuator(j) for j in ARM_JOINTS]
        kp = {float(-a.biasprm[1]) for a in acts}
        kd = {float(-a.biasprm[2]) for a in acts}
        if len(kp) != 1 or len(kd) != 1:
            raise InputError(f"the thrower's actuators must share one kp and kd, got {kp}, {kd}")
        lim = None
        if all(m.actuator_forcelimited[a.id] for a in acts):
            lim = float(m.actuator_forcerange[acts[0].id][1])
        grav = bool(all(m.body_gravcomp[m.body(b).id] == 1.0 for b in ARM_BODIES))
        ratio = dt / m.opt.timestep
        sub = round(ratio)
        if sub < 1 or abs(ratio - sub) > 1e-9 * ratio:
            raise InputError(f"the model's timestep {m.opt.timestep:g} s does not divide the "
                             f"control period {dt:g} s")
        shoulder = m.site("shoulder_site").pos
        site = m.site("target").pos - shoulder
        return cls(kp=kp.pop(), kd=kd.pop(), torque_limit=lim, gravity_compensation=grav,
                   timestep=float(m.opt.timestep), substeps=sub,
                   target=(float(site[0]), float(site[2])))
