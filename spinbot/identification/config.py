"""How to identify a dataset: :class:`IdentifyConfig`, whose fields are the ``spinbot identify``
options."""

from __future__ import annotations

from dataclasses import dataclass

from robokit.config import check_fields, option
from robokit.errors import InputError
from spinbot import sensors
from spinbot.identification.covariance import SE_KINDS
from spinbot.identification.lsq import WEIGHTS
from spinbot.identification.terms import TERMS, parse_terms

METHODS = ("ls", "iv")
#: the terms IV can simulate from an estimate
IV_TERMS = ("viscous", "rotor")


def check_iv_terms(terms) -> None:
    if any(t not in IV_TERMS for t in terms):
        raise InputError("--method iv supports the terms rigid, " + ", ".join(IV_TERMS)
                         + ": Coulomb friction and offsets are not simulated from the estimate")


@dataclass(frozen=True)
class IdentifyConfig:
    """How to identify a dataset (every field is a ``spinbot identify`` option)."""

    model: str = option("rigid", help="rigid | friction | full, or a comma list of "
                        + ",".join(TERMS), metavar="MODEL")
    method: str = option("ls", choices=METHODS,
                         help="ls: least squares; iv: instrumental variables (IDIM-IV: "
                              "instruments from a MuJoCo simulation of the current estimate "
                              "driven by the recorded reference q_des, qd_des)")
    weights: str = option("ols", choices=WEIGHTS,
                          help="ols: the homework's unweighted estimate (Phi^T Phi)^-1 Phi^T y; "
                               "joint: rows of each joint weighted by 1 / its residual variance, "
                               "iterated (feasible GLS)")
    se: str = option("iid", choices=SE_KINDS,
                     help="standard errors: iid: sandwich with one noise variance per joint; "
                          "hac: Newey-West, robust to residuals correlated along a trajectory")
    hac_lags: int | None = option(None, integer=True, low=0, nullable=True, unit="samples",
                                  default_text="floor(4 (n/100)^(2/9)), n samples per trajectory",
                                  help="--se hac: lags of the Newey-West estimate")
    deadband: float = option(0.0, unit="m/s, rad/s", finite=True, low=0,
                             help="with Coulomb terms, ignore joint rows with |qd| below this")
    differentiate: str = option("none", choices=sensors.DIFFERENTIATE,
                                help="savgol: derive qd, qdd from the logged q (Savitzky-Golay) "
                                     "before fitting, for logs of positions and torques only")
    savgol_window: int = option(21, unit="samples", integer=True, help="Savitzky-Golay window, odd")
    savgol_order: int = option(3, integer=True, help="Savitzky-Golay polynomial order")
    iv_iterations: int = option(30, integer=True, low=1,
                                help="IV: at most this many fixed-point iterations")
    iv_tol: float = option(1e-6, unit="1", finite=True, low=0, low_open=True,
                           help="IV: stop when theta changes by less than this (relative)")

    def __post_init__(self):
        check_fields(self)
        for name, valid in (("method", METHODS), ("weights", WEIGHTS), ("se", SE_KINDS)):
            if getattr(self, name) not in valid:
                raise InputError(f"--{name} must be one of {', '.join(valid)}, "
                                 f"got {getattr(self, name)!r}")
        if self.differentiate not in sensors.DIFFERENTIATE:
            raise InputError(f"--differentiate must be one of {', '.join(sensors.DIFFERENTIATE)}, "
                             f"got {self.differentiate!r}")
        sensors.check_savgol(self.savgol_window, self.savgol_order)
        terms = parse_terms(self.model)
        if self.method == "iv":
            check_iv_terms(terms)

    @property
    def terms(self) -> tuple[str, ...]:
        return parse_terms(self.model)
