"""The gridworld's configurations: every option's help, unit and valid values live here, once.

The command line is generated from these dataclasses (:mod:`robokit.config`) and validation
lives only in their ``__post_init__``: the Python API and the command line refuse the same
values with the same messages.
"""

from __future__ import annotations

import argparse
from dataclasses import dataclass
from pathlib import Path

from gridworld.maps import SYMBOLS
from gridworld.mdp import Noise
from robokit.config import bounds, check_fields, is_int, option, within
from robokit.errors import InputError

METHODS = ("value", "policy", "policy-iterative", "qlearning")
TIE_TOL = 1e-9
#: --json and .json outputs hold whole grids up to this many cells (use .npz above)
JSON_MAX_CELLS = 100_000


def _need(ok: bool, message: str) -> None:
    if not ok:
        raise InputError(message)


def parse_reward(text: str) -> tuple[str, float]:
    """'C=-500' -> ('C', -500.0) (argparse type of ``--reward``)."""
    sym, eq, val = text.partition("=")
    try:
        if not eq:
            raise ValueError
        return sym.strip(), float(val)
    except ValueError:
        raise argparse.ArgumentTypeError(
            f"reward: expected SYMBOL=VALUE such as C=-500, got {text!r}") from None


def _tie_tol():
    return option(TIE_TOL, help="actions whose values are within this fraction of the largest "
                                "|value| of the best count as tied, in [0, 1)", unit="1",
                  low=0, high=1, high_open=True)


def _seed(text: str):
    return option(0, help=text, integer=True, low=0)


def _count(default: int, text: str, unit: str | None = None):
    return option(default, help=text, unit=unit, integer=True, low=1)


@dataclass(frozen=True)
class ModelConfig:
    """The MDP: map, rewards and transition model."""

    map: Path | None = option(None, help="map file: one symbol per cell (. O D W C T)",
                              parse=Path, metavar="FILE", default_text="the homework's apartment")
    stochastic: bool = option(False, help="noisy actions: intended move, perpendicular slips "
                                          "or no move (--p-intended, --p-perpendicular, --p-stay)")
    p_intended: float = option(0.7, help="noisy model: probability of the intended move",
                               unit="1", low=0, high=1)
    p_perpendicular: float = option(0.1, help="noisy model: probability of each of the two "
                                              "perpendicular moves", unit="1", low=0, high=1)
    p_stay: float = option(0.1, help="noisy model: probability of not moving", unit="1", low=0,
                           high=1)
    rewards: tuple[tuple[str, float], ...] = option(
        (), help="override a symbol's reward, e.g. C=-500 (repeatable)", parse=parse_reward,
        metavar="SYM=VALUE", flag="--reward", cli=False)

    def __post_init__(self):
        if self.map is not None and not isinstance(self.map, Path):
            _need(isinstance(self.map, str), f"map must be a path or None, got {self.map!r}")
            object.__setattr__(self, "map", Path(self.map))
        _need(isinstance(self.stochastic, bool),
              f"stochastic must be True or False, got {self.stochastic!r}")
        check_fields(self)
        self.noise_model()  # validates the probabilities (also when --stochastic is off)
        rewards = tuple(tuple(r) for r in self.rewards)
        object.__setattr__(self, "rewards", rewards)
        for pair in rewards:
            _need(len(pair) == 2, f"a reward override is (SYMBOL, VALUE), got {pair!r}")
            sym, val = pair
            _need(sym in SYMBOLS, f"--reward: unknown symbol {sym!r}; valid: "
                                  f"{' '.join(SYMBOLS)} ({', '.join(SYMBOLS.values())})")
            _need(within(val, bounds(finite=True)),
                  f"--reward {sym}: the reward must be a finite number, got {val!r}")

    def noise_model(self) -> Noise:
        return Noise(self.p_intended, self.p_perpendicular, self.p_stay)

    @property
    def noise(self) -> Noise | None:
        """The transition noise, or None for deterministic actions."""
        return self.noise_model() if self.stochastic else None

    @property
    def map_name(self) -> str:
        return str(self.map) if self.map is not None else "apartment"


@dataclass(frozen=True)
class SolveConfig:
    """The problem and its solver: finite horizon (--horizon) or discounted (--gamma)."""

    horizon: int | None = option(None, help="finite horizon T: the number of rewards collected",
                                 unit="steps", default_text="none; give --horizon or --gamma",
                                 integer=True, low=1, nullable=True)
    gamma: float | None = option(None, help="discount factor in [0, 1)", unit="1",
                                 default_text="none; give --horizon or --gamma", low=0, high=1,
                                 high_open=True, nullable=True)
    method: str = option("value", choices=METHODS,
                         help="solver: value iteration, policy iteration (exact sparse solve "
                              "or iterative evaluation), Q-learning; finite horizons: value")
    tol: float = option(1e-8, help="value iteration: stop when the sup-norm change of V is "
                                   "below this (> 0)", unit="value units", low=0, low_open=True)
    max_iter: int = _count(100_000, "value and policy iteration: the iteration cap; stopping "
                                    "there is reported as not converged (exit status 3)")
    sweeps: int = _count(3000, "Q-learning: sweeps over all (state, action) pairs")
    seed: int = _seed("Q-learning: seed of the sampled transitions (>= 0)")
    steps_left: int | None = option(None, help="finite horizon: report the policy with this "
                                               "many steps left, in 1..T", unit="steps",
                                    default_text="T", integer=True, low=1, nullable=True)
    tie_tol: float = _tie_tol()

    def __post_init__(self):
        h, g = self.horizon, self.gamma
        _need((h is None) != (g is None),
              "give exactly one of --horizon (finite) and --gamma (discounted)")
        check_fields(self)
        if h is not None:
            _need(self.method == "value", f"--method {self.method} is for discounted problems; "
                                          "finite horizons use value")
            k = self.steps_left
            _need(k is None or k <= h,
                  f"--steps-left must be an integer in 1..{h} (the horizon), got {k!r}")
        else:
            _need(self.steps_left is None, "--steps-left is for finite horizons (--horizon)")
        _need(self.method in METHODS, f"--method must be one of {', '.join(METHODS)}, "
                                      f"got {self.method!r}")

    @property
    def finite(self) -> bool:
        return self.horizon is not None

    @property
    def shown_step(self) -> int | None:
        """Steps left at which the policy is reported (finite horizons)."""
        return None if self.horizon is None else (self.steps_left or self.horizon)

    @property
    def label(self) -> str:
        if self.finite:
            return f"T={self.horizon}, {self.shown_step} left"
        return f"gamma={self.gamma:g}, {self.method}"


@dataclass(frozen=True)
class HorizonConfig:
    """The state and the horizons swept (question 5.2a)."""

    state: tuple[int, int] = option(
        (9, 4), help="the state ROW,COL, rows and columns counted from 1 (as the homework)",
        parse=lambda s: parse_state(s), metavar="ROW,COL")
    max_horizon: int = _count(30, "largest T swept", unit="steps")
    tie_tol: float = _tie_tol()

    def __post_init__(self):
        st = self.state
        _need(isinstance(st, tuple) and len(st) == 2 and all(is_int(x) for x in st),
              f"--state must be ROW,COL (two integers counted from 1), got {st!r}")
        check_fields(self)


def parse_state(text: str) -> tuple[int, int]:
    try:
        r, c = (int(x) for x in text.split(","))
    except ValueError:
        raise argparse.ArgumentTypeError(
            f"--state must be ROW,COL (counted from 1), got {text!r}") from None
    return r, c


@dataclass(frozen=True)
class BenchConfig:
    """The benchmark: finite-horizon value iteration on a random noisy map."""

    size: int = _count(1000, "the map is SIZE x SIZE cells")
    horizon: int = _count(15, "T", unit="steps")
    repeats: int = _count(3, "timings are the best of this many runs (>= 1)")
    seed: int = _seed("seed of the random map (>= 0)")

    def __post_init__(self):
        check_fields(self)


@dataclass(frozen=True)
class OutputConfig:
    """Outputs."""

    json: bool = option(False, help="print one JSON object instead of text (whole grids for "
                                    f"maps up to {JSON_MAX_CELLS:,} cells)")
    out: Path | None = option(None, help="write values and policy to FILE: .npz (any map) or "
                                         f".json (up to {JSON_MAX_CELLS:,} cells); replaced "
                                         "atomically", parse=Path, metavar="FILE",
                              default_text="none")
    plot: Path | None = option(None, help="write the figures and run.json into the run folder "
                                          "DIR (an existing DIR is replaced as a whole)",
                               parse=Path, metavar="DIR", default_text="none")

    def __post_init__(self):
        if self.out is not None:
            _need(self.out.suffix in (".npz", ".json"),
                  f"--out {self.out}: the file name must end in .npz or .json")


@dataclass(frozen=True)
class PlotConfig:
    """The run folder of the figures."""

    out: Path | None = option(None, help="the run folder: figures, summary.json and run.json; "
                                         "an existing folder is replaced as a whole",
                              parse=Path, metavar="DIR", default_text="required")

    def __post_init__(self):
        _need(self.out is not None, "gridworld plot needs --out DIR (the run folder)")


@dataclass(frozen=True)
class RandomMapConfig:
    """The random map: the apartment's symbol frequencies, independent per cell."""

    rows: int = _count(1000, "rows of the map", unit="cells")
    cols: int = _count(1000, "columns of the map", unit="cells")
    seed: int = _seed("seed of the random symbols (>= 0)")
    out: Path | None = option(None, help="the map file to write (replaced atomically)",
                              parse=Path, metavar="FILE", default_text="required")

    def __post_init__(self):
        check_fields(self)
        _need(self.out is not None, "gridworld random-map needs --out FILE")
