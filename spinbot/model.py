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

from robokit.config import check_fields, option
from robokit.errors import InputError
from robokit.paths import model_path

JOINTS = ("q1", "q2", "q3")
#: the joint-force motors, named after their joints
ACTUATORS = JOINTS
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
      kp: gains of the digital PD per joint [N/m, N m/rad, N/m] (custom numeric "kp").
      kd: velocity gains per joint [N s/m, N m s/rad, N s/m] (custom numeric "kd").
      timestep: physics timestep = control and logging period [s].
    """

    m1: float
    m2: float
    g: float
    damping: tuple[float, float, float] = (0.0, 0.0, 0.0)
    friction: tuple[float, float, float] = (0.0, 0.0, 0.0)
    rotor_inertia: float = 0.0
    kp: tuple[float, float, float] = (1000.0, 30.0, 1000.0)
    kd: tuple[float, float, float] = (100.0, 7.0, 77.0)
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
        kp=tuple(float(v) for v in model.numeric("kp").data),
        kd=tuple(float(v) for v in model.numeric("kd").data),
        timestep=float(model.opt.timestep),
    )


def _opt_vec(n: int, name: str):
    """Normalize an optional n-vector field (one value broadcasts); None stays None."""
    def conv(v):
        if v is None:
            return None
        try:
            arr = np.asarray(v, dtype=float).reshape(-1)
        except (TypeError, ValueError):
            raise InputError(f"{name} needs 1 or {n} numbers, got {v!r}") from None
        if arr.size == 1:
            arr = np.repeat(arr, n)
        if arr.size != n:
            raise InputError(f"{name} needs 1 or {n} values, got {arr.size}")
        return tuple(float(x) for x in arr)
    return conv


def _effector_names() -> tuple[str, ...]:
    from spinbot.effectors import available

    return tuple(available())


@dataclass(frozen=True)
class ModelOverrides:
    """Changes to the Spinbot model, applied through MjSpec. ``None`` keeps the model's value.

    Validation lives here only: every override that reaches :func:`apply_overrides` is valid.
    """

    m1: float | None = option(None, help="point mass at joint 2", unit="kg",
                              default_text="the model's value, 1.0", low=0, low_open=True,
                              nullable=True)
    m2: float | None = option(None, help="point mass at E", unit="kg",
                              default_text="the model's value, 1.5", low=0, low_open=True,
                              nullable=True)
    g: float | None = option(None, help="gravitational acceleration (positive, along -z)",
                             unit="m/s^2", flag="--gravity",
                             default_text="the model's value, 9.81", low=0, nullable=True)
    damping: tuple[float, float, float] | None = option(
        None, help="viscous damping per joint", unit="N s/m, N m s/rad, N s/m", n=3,
        metavar="D1,D2,D3", default_text="the model's value, 0", low=0, nullable=True)
    friction: tuple[float, float, float] | None = option(
        None, help="Coulomb friction per joint", unit="N, N m, N", n=3, metavar="F1,F2,F3",
        default_text="the model's value, 0", low=0, nullable=True)
    rotor_inertia: float | None = option(None, help="rotor inertia of joint q2", unit="kg m^2",
                                         default_text="the model's value, 0", low=0,
                                         nullable=True)
    kp: tuple[float, float, float] | None = option(
        None, help="PD position gains (> 0: without position feedback a joint drifts off its "
        "trajectory)", unit="N/m, N m/rad, N/m", n=3, metavar="K1,K2,K3",
        default_text="the model's value", low=0, low_open=True, nullable=True)
    kd: tuple[float, float, float] | None = option(
        None, help="PD velocity gains", unit="N s/m, N m s/rad, N s/m", n=3, metavar="K1,K2,K3",
        default_text="the model's value", low=0, nullable=True)
    rate: float | None = option(None, help="logging and control rate = 1 / control period",
                                unit="Hz", default_text="the model's value, 500", low=0,
                                low_open=True, nullable=True)
    q3_range: tuple[float, float] | None = option(
        None, help="range of the radial joint q3, both > 0", unit="m", n=2, metavar="LO,HI",
        default_text="the model's value, 0.1,1.0")
    end_effector: str | None = option(
        None, help="mount an end effector at E: gripper (0.4 kg point mass) or racket (0.25 kg with "
             "rotational inertia); see models/gripper, models/racket",
        parse=str, metavar="NAME", default_text="none")

    def __post_init__(self):
        for name, n in (("damping", 3), ("friction", 3), ("kp", 3), ("kd", 3), ("q3_range", 2)):
            object.__setattr__(self, name, _opt_vec(n, name)(getattr(self, name)))
        check_fields(self)
        if self.q3_range is not None:
            lo, hi = self.q3_range
            if not (math.isfinite(lo) and math.isfinite(hi) and lo < hi):
                raise InputError(
                    f"q3 range must be two finite values lo < hi [m], got {list(self.q3_range)}")
            if lo <= 0:
                raise InputError(
                    f"q3 range [{lo}, {hi}] m reaches 0: the inertia about q2 (m2 q3^2) vanishes"
                    " there; give lo > 0")
        if self.end_effector is not None:
            names = _effector_names()
            if self.end_effector not in names:
                raise InputError(f"unknown end effector {self.end_effector!r}; choose one of "
                                 f"{', '.join(names)}")

    @classmethod
    def coerce(cls, value: ModelOverrides | dict | None) -> ModelOverrides:
        """A ModelOverrides from itself, a dict of its fields (e.g. a dataset's metadata)
        or None; unknown keys are refused."""
        if value is None:
            return cls()
        if isinstance(value, cls):
            return value
        if not isinstance(value, dict):
            raise InputError(f"model overrides must be a mapping, got {type(value).__name__}")
        known = {f.name for f in dataclasses.fields(cls)}
        bad = sorted(set(value) - known)
        if bad:
            raise InputError(f"unknown model override {', '.join(bad)}; valid: "
                             f"{', '.join(sorted(known))}")
        return cls(**value)

    def given(self) -> dict:
        """The overrides that are set (not None)."""
        return {k: v for k, v in dataclasses.asdict(self).items() if v is not None}


def apply_overrides(spec: mujoco.MjSpec, overrides: ModelOverrides | None = None,
                    **kwargs) -> mujoco.MjSpec:
    """Edit ``spec`` in place (MjSpec API) and return it; see :class:`ModelOverrides`.

    ``rate`` is the logging rate [Hz]: the model's timestep becomes 1 / rate. Keyword
    arguments are the fields of ModelOverrides (validated there). The end effector is mounted
    by :func:`build_model`.
    """
    ov = ModelOverrides.coerce(overrides) if not kwargs else ModelOverrides(**kwargs)
    if ov.q3_range is not None:
        spec.joint("q3").range = list(ov.q3_range)
    if ov.rate is not None:
        spec.option.timestep = 1.0 / float(ov.rate)
    if ov.m1 is not None:
        spec.body(CARRIAGE).mass = float(ov.m1)
    if ov.m2 is not None:
        spec.body(EFFECTOR).mass = float(ov.m2)
    if ov.g is not None:
        spec.option.gravity = [0.0, 0.0, -float(ov.g)]
    for attr, vals in (("damping", ov.damping), ("frictionloss", ov.friction)):
        if vals is not None:
            for j, v in zip(JOINTS, vals, strict=True):
                cur = getattr(spec.joint(j), attr)
                if np.ndim(cur):  # MjSpec stores damping per dof as a vector
                    cur = np.array(cur, dtype=float)
                    cur[0] = v
                    v = cur
                setattr(spec.joint(j), attr, v)
    if ov.rotor_inertia is not None:
        spec.joint("q2").armature = float(ov.rotor_inertia)
    for name, vals in (("kp", ov.kp), ("kd", ov.kd)):
        if vals is not None:
            spec.numeric(name).data = [float(v) for v in vals]
    return spec


def build_model(overrides: ModelOverrides | dict | None = None, *, scene: bool = True,
                **kwargs) -> mujoco.MjModel:
    """Compile the Spinbot with optional overrides (a :class:`ModelOverrides`, a dict of its
    fields, or its fields as keywords).

    ``end_effector`` (a name from :mod:`spinbot.effectors`) mounts an effector at site E;
    ``scene=False`` compiles the robot without floor, light and cameras.
    """
    if kwargs:
        if overrides is not None:
            raise InputError("give model overrides as one ModelOverrides or as keywords, not both")
        overrides = ModelOverrides.coerce(kwargs)
    ov = ModelOverrides.coerce(overrides)
    spec = load_spec(scene=scene)
    if ov.end_effector:
        from spinbot.effectors import mount

        mount(spec, ov.end_effector)
    apply_overrides(spec, ov)
    try:
        return spec.compile()
    except ValueError as exc:  # pragma: no cover - the shipped model compiles
        raise InputError(f"spinbot model does not compile: {exc}") from exc


def joint_ranges(model: mujoco.MjModel) -> np.ndarray:
    """Joint ranges (3, 2) in [m, rad, m]."""
    return np.array([model.jnt_range[model.joint(j).id] for j in JOINTS], dtype=float)
