"""The terms of the Spinbot's linear inverse-dynamics model and its regressors (5.1c).

The homework's (rigid) model is linear in theta = [m1, m2, (m1 + m2) g]:

    u = phi(q, qd, qdd) theta,   phi = [[qdd1, qdd1, 1],
                                        [0, 2 qd3 qd2 q3 + q3^2 qdd2, 0],
                                        [0, qdd3 - q3 qd2^2, 0]]

Stacking N samples gives Phi (3N x 3) and y (3N). Grey-box terms add columns; one table,
:data:`TERM_TABLE`, gives each term's parameter names, units and feature columns:

* ``viscous``: b_j qd_j on joint j (3 parameters),
* ``coulomb``: F_j sign(qd_j) on joint j (3 parameters),
* ``rotor``:   I2 qdd2 on joint 2 (1 parameter),
* ``offset``:  a constant c_j on joints 2 and 3 (joint 1's constant is (m1+m2) g already).
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np

from robokit.errors import InputError
from spinbot.dataset import Dataset


def _joint_cols(n: int, j1=0.0, j2=0.0, j3=0.0) -> np.ndarray:
    c = np.zeros((n, 3))
    c[:, 0], c[:, 1], c[:, 2] = j1, j2, j3
    return c


def _rigid(q, qd, qdd):
    n = len(q)
    q3, qd2, qd3 = q[:, 2], qd[:, 1], qd[:, 2]
    return np.stack([
        _joint_cols(n, j1=qdd[:, 0]),
        _joint_cols(n, j1=qdd[:, 0], j2=2 * qd3 * qd2 * q3 + q3**2 * qdd[:, 1],
                    j3=qdd[:, 2] - q3 * qd2**2),
        _joint_cols(n, j1=1.0),
    ], axis=-1)


def _per_joint(values: np.ndarray) -> np.ndarray:
    """Column k acts on joint k only: (N, 3) values -> (N, 3 joints, 3 columns)."""
    return values[:, :, None] * np.eye(3)


@dataclass(frozen=True)
class Term:
    """One block of the linear model: its parameters and their feature columns.

    ``columns(q, qd, qdd)`` returns (N, 3 joints, len(params)): u[n] += columns[n] @ params.
    """

    name: str
    params: tuple[str, ...]
    units: tuple[str, ...]
    help: str
    columns: Callable[[np.ndarray, np.ndarray, np.ndarray], np.ndarray]
    dissipative: bool = False  # parameters that should be >= 0


#: every term of the model, in the order of theta; the rigid body always comes first
TERM_TABLE: dict[str, Term] = {t.name: t for t in (
    Term("rigid", ("m1", "m2", "(m1+m2)g"), ("kg", "kg", "N"),
         "the homework's point-mass model", _rigid),
    Term("viscous", ("b1", "b2", "b3"), ("N s/m", "N m s/rad", "N s/m"),
         "viscous friction b_j qd_j", lambda q, qd, qdd: _per_joint(qd), dissipative=True),
    Term("coulomb", ("F1", "F2", "F3"), ("N", "N m", "N"),
         "Coulomb friction F_j sign(qd_j)", lambda q, qd, qdd: _per_joint(np.sign(qd)),
         dissipative=True),
    Term("rotor", ("I2",), ("kg m^2",), "rotor inertia I2 qdd2 on joint 2",
         lambda q, qd, qdd: _joint_cols(len(q), j2=qdd[:, 1])[:, :, None], dissipative=True),
    Term("offset", ("c2", "c3"), ("N m", "N"), "constant offsets on joints 2 and 3",
         lambda q, qd, qdd: _per_joint(np.ones_like(q))[:, :, 1:]),
)}
#: the grey-box terms (everything but the rigid body)
TERMS = tuple(n for n in TERM_TABLE if n != "rigid")
MODELS = {
    "rigid": (),
    "friction": ("viscous", "coulomb"),
    "full": ("viscous", "coulomb", "rotor", "offset"),
}


def parse_terms(model: str | Sequence[str]) -> tuple[str, ...]:
    """A model name (rigid, friction, full) or a comma list of TERMS -> the term tuple."""
    if isinstance(model, str):
        if model in MODELS:
            return MODELS[model]
        parts = [p.strip() for p in model.split(",") if p.strip()]
    else:
        parts = list(model)
    bad = [p for p in parts if p not in TERMS]
    if bad or (isinstance(model, str) and not parts):
        raise InputError(
            f"unknown model {model!r}; use one of {', '.join(MODELS)} or a comma list of "
            f"{', '.join(TERMS)}"
        )
    twice = sorted({p for p in parts if parts.count(p) > 1})
    if twice:
        raise InputError(f"model {model!r} names {', '.join(twice)} twice; name each term once")
    return tuple(t for t in TERMS if t in parts)


def model_name(terms: Sequence[str]) -> str:
    for name, t in MODELS.items():
        if t == tuple(terms):
            return name
    return ",".join(terms)


def blocks(terms: Sequence[str]) -> list[Term]:
    return [TERM_TABLE["rigid"], *(TERM_TABLE[t] for t in terms)]


def param_names(terms: Sequence[str]) -> list[str]:
    return [p for term in blocks(terms) for p in term.params]


def param_units(terms: Sequence[str]) -> list[str]:
    return [u for term in blocks(terms) for u in term.units]


def features(q: np.ndarray, qd: np.ndarray, qdd: np.ndarray, terms: Sequence[str] = ()) -> np.ndarray:
    """Feature blocks phi, shape (N, 3, p): u[n] = phi[n] @ theta."""
    q, qd, qdd = (np.atleast_2d(np.asarray(a, dtype=float)) for a in (q, qd, qdd))
    with np.errstate(over="ignore", invalid="ignore"):
        return np.concatenate([term.columns(q, qd, qdd) for term in blocks(terms)], axis=-1)


def design_matrix(ds: Dataset, terms: Sequence[str] = ()) -> tuple[np.ndarray, np.ndarray]:
    """Phi (3N, p) and y (3N,), rows ordered sample by sample (u1, u2, u3 of sample 0, ...)."""
    phi = features(ds.q, ds.qd, ds.qdd, terms)
    return phi.reshape(-1, phi.shape[-1]), ds.u.reshape(-1)
