"""The Spinbot MJCF model: loading, parameters read from the compiled model, overrides.

``models/spinbot/spinbot.xml`` is the single source of truth for masses, gains, damping and
friction. Overrides are applied with MuJoCo's model-editing API (``mujoco.MjSpec``) and the
parameters used by Python are always read back from the compiled ``MjModel``.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Sequence
from dataclasses import dataclass

import mujoco
import numpy as np

from robokit.errors import InputError
from robokit.paths import model_path

JOINTS = ("q1", "q2", "q3")
ACTUATORS = ("u1", "u2", "u3")
CARRIAGE, EFFECTOR = "carriage", "effector"
#: Logging period of the homework, seconds (500 Hz). The model's timestep equals it.
LOG_DT = 0.002


def _vec3(x: float | Sequence[float], name: str) -> tuple[float, float, float]:
    arr = np.broadcast_to(np.asarray(x, dtype=float), (3,))
    if not np.all(np.isfinite(arr)):
        raise InputError(f"{name} must be finite, got {list(arr)}")
    return tuple(float(v) for v in arr)


@dataclass(frozen=True)
class SpinbotParams:
    """Physical and controller parameters of a compiled Spinbot model.

    Attributes:
      m1: point mass at the second joint [kg].
      m2: point mass at the end effector E [kg].
      g: gravitational acceleration, positive [m/s^2].
      damping: viscous damping per joint [N s/m, N m s/rad, N s/m].
      friction: Coulomb friction per joint [N, N m, N] (MuJoCo ``frictionloss``).
      rotor_inertia: rotor inertia on joint q2 (MuJoCo ``armature``) [kg m^2].
      kp: PD position gains per joint [N/m, N m/rad, N/m].
      kd: PD velocity gains per joint [N s/m, N m s/rad, N s/m].
      timestep: physics timestep [s].
    """

    m1: float
    m2: float
    g: float
    damping: tuple[float, float, float] = (0.0, 0.0, 0.0)
    friction: tuple[float, float, float] = (0.0, 0.0, 0.0)
    rotor_inertia: float = 0.0
    kp: tuple[float, float, float] = (1000.0, 200.0, 1000.0)
    kd: tuple[float, float, float] = (100.0, 18.0, 77.0)
    timestep: float = LOG_DT

    def __post_init__(self):
        for name in ("m1", "m2", "g", "rotor_inertia", "timestep"):
            v = getattr(self, name)
            if not math.isfinite(v):
                raise InputError(f"{name} must be finite, got {v}")
        if self.m1 <= 0 or self.m2 <= 0:
            raise InputError(f"masses must be positive, got m1={self.m1}, m2={self.m2} kg")
        if self.g < 0:
            raise InputError(f"gravity must be >= 0 m/s^2, got {self.g}")
        if self.rotor_inertia < 0:
            raise InputError(f"rotor inertia must be >= 0 kg m^2, got {self.rotor_inertia}")
        if self.timestep <= 0:
            raise InputError(f"timestep must be positive, got {self.timestep} s")
        for name in ("damping", "friction", "kp", "kd"):
            vals = _vec3(getattr(self, name), name)
            if any(v < 0 for v in vals):
                raise InputError(f"{name} must be >= 0 per joint, got {list(vals)}")
            object.__setattr__(self, name, vals)

    def as_dict(self) -> dict:
        return dataclasses.asdict(self)


def load_spec(scene: bool = True) -> mujoco.MjSpec:
    """A fresh MjSpec of the Spinbot scene (robot + floor, light, cameras), or of the robot
    alone (``scene=False``: what data generation simulates, a little faster)."""
    return mujoco.MjSpec.from_file(str(model_path("spinbot", "scene.xml" if scene else
                                                  "spinbot.xml")))


def read_params(model: mujoco.MjModel) -> SpinbotParams:
    """Read the parameters from a compiled model (masses, g, joint terms, PD gains)."""
    jids = [model.joint(j).id for j in JOINTS]
    dofs = [int(model.jnt_dofadr[j]) for j in jids]
    aids = [model.actuator(a).id for a in ACTUATORS]
    # the effector subtree carries m2; bodies of a mounted end effector count with it
    eff = model.body(EFFECTOR).id
    m2 = float(model.body_subtreemass[eff])
    m1 = float(model.body_subtreemass[model.body(CARRIAGE).id] - m2)
    return SpinbotParams(
        m1=m1,
        m2=m2,
        g=float(-model.opt.gravity[2]),
        damping=tuple(float(model.dof_damping[d]) for d in dofs),
        friction=tuple(float(model.dof_frictionloss[d]) for d in dofs),
        rotor_inertia=float(model.dof_armature[dofs[1]]),
        kp=tuple(float(-model.actuator_biasprm[a, 1]) for a in aids),
        kd=tuple(float(-model.actuator_biasprm[a, 2]) for a in aids),
        timestep=float(model.opt.timestep),
    )


def apply_overrides(
    spec: mujoco.MjSpec,
    *,
    m1: float | None = None,
    m2: float | None = None,
    g: float | None = None,
    damping: Sequence[float] | None = None,
    friction: Sequence[float] | None = None,
    rotor_inertia: float | None = None,
    kp: Sequence[float] | None = None,
    kd: Sequence[float] | None = None,
    rate: float | None = None,
    q3_range: Sequence[float] | None = None,
) -> mujoco.MjSpec:
    """Edit ``spec`` in place (MjSpec API) and return it. ``None`` keeps the model's value.

    ``rate`` is the logging rate [Hz]; the physics timestep is set to 1 / rate (one logged
    sample per step). ``q3_range`` (lo, hi) [m] must stay > 0: at q3 = 0 the inertia about
    q2 is zero and the simulation is singular.
    """
    if q3_range is not None:
        lo, hi = (float(v) for v in q3_range)
        if not (math.isfinite(lo) and math.isfinite(hi) and lo < hi):
            raise InputError(f"q3 range must be two finite values lo < hi, got {list(q3_range)}")
        if lo <= 0:
            raise InputError(
                f"q3 range [{lo}, {hi}] m reaches 0: the inertia about q2 (m2 q3^2) vanishes there"
            )
        spec.joint("q3").range = [lo, hi]
    if rate is not None:
        if not (math.isfinite(rate) and rate > 0):
            raise InputError(f"rate must be a positive frequency [Hz], got {rate}")
        spec.option.timestep = 1.0 / float(rate)
    if m1 is not None:
        if not m1 > 0:
            raise InputError(f"m1 must be positive, got {m1} kg")
        spec.body(CARRIAGE).mass = float(m1)
    if m2 is not None:
        if not m2 > 0:
            raise InputError(f"m2 must be positive, got {m2} kg")
        spec.body(EFFECTOR).mass = float(m2)
    if g is not None:
        if not (math.isfinite(g) and g >= 0):
            raise InputError(f"gravity must be a finite value >= 0 m/s^2, got {g}")
        spec.option.gravity = [0.0, 0.0, -float(g)]
    for attr, vals, unit in (("damping", damping, "N s/m"), ("frictionloss", friction, "N")):
        if vals is not None:
            vals = _vec3(vals, attr)
            if any(v < 0 for v in vals):
                raise InputError(f"{attr} must be >= 0 per joint, got {list(vals)} ({unit})")
            for j, v in zip(JOINTS, vals, strict=True):
                cur = getattr(spec.joint(j), attr)
                if np.ndim(cur):  # MjSpec stores damping per dof as a vector
                    cur = np.array(cur, dtype=float)
                    cur[0] = v
                    v = cur
                setattr(spec.joint(j), attr, v)
    if rotor_inertia is not None:
        if not (math.isfinite(rotor_inertia) and rotor_inertia >= 0):
            raise InputError(f"rotor inertia must be >= 0 kg m^2, got {rotor_inertia}")
        spec.joint("q2").armature = float(rotor_inertia)
    for idx, vals, name in ((1, kp, "kp"), (2, kd, "kd")):
        if vals is not None:
            vals = _vec3(vals, name)
            if any(v < 0 for v in vals):
                raise InputError(f"{name} must be >= 0 per joint, got {list(vals)}")
            for a, v in zip(ACTUATORS, vals, strict=True):
                bias = np.array(spec.actuator(a).biasprm)
                bias[idx] = -v
                spec.actuator(a).biasprm = bias
    return spec


def build_model(**overrides) -> mujoco.MjModel:
    """Compile the Spinbot scene with optional overrides (see :func:`apply_overrides`).

    ``end_effector`` (a name from :mod:`spinbot.effectors`) mounts an effector at site E;
    ``scene=False`` compiles the robot without floor, light and cameras.
    """
    effector = overrides.pop("end_effector", None)
    spec = load_spec(scene=overrides.pop("scene", True))
    if effector:
        from spinbot.effectors import mount

        mount(spec, effector)
    apply_overrides(spec, **overrides)
    try:
        return spec.compile()
    except ValueError as exc:  # pragma: no cover - the shipped model compiles
        raise InputError(f"spinbot model does not compile: {exc}") from exc


def joint_ranges(model: mujoco.MjModel) -> np.ndarray:
    """Joint ranges (3, 2) in [m, rad, m]."""
    return np.array([model.jnt_range[model.joint(j).id] for j in JOINTS], dtype=float)
