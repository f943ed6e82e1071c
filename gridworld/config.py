"""The gridworld's configurations: every option's help, unit and valid values live here, once.

The command line is generated from these dataclasses (:mod:`robokit.config`) and validation
lives only in their ``__post_init__``: the Python API and the command line refuse the same
values with the same messages.
"""

from __future__ import annotations

import argparse
import math
from dataclasses import dataclass
from pathlib import Path

from gridworld.maps import SYMBOLS
from gridworld.mdp import Noise
from robokit.config import option
from robokit.errors import InputError

METHODS = ("value", "policy", "policy-iterative", "qlearning")
TIE_TOL = 1e-9
#: --json and .json outputs hold whole grids up to this many cells (use .npz above)
JSON_MAX_CELLS = 100_000


def _is_number(x) -> bool:
    return isinstance(x, (int, float)) and not isinstance(x, bool)


def _is_int(x) -> bool:
    return isinstance(x, int) and not isinstance(x, bool)


def _need(ok: bool, message: str) -> None:
    if not ok:
        raise InputError(message)


def _finite(x) -> bool:
    return _is_number(x) and math.isfinite(x)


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
                                "|value| of the best count as tied, in [0, 1)", unit="1")


def _check_tie_tol(x) -> None:
    _need(_finite(x) and 0 <= x < 1, f"--tie-tol must be a number in [0, 1), got {x!r}")


@dataclass(frozen=True)
class ModelConfig:
    """The MDP: map, rewards and transition model."""

    map: Path | None = option(None, help="map file: one symbol per cell (. O D W C T)",
                              parse=Path, metavar="FILE", default_text="the homework's apartment")
    stochastic: bool = option(False, help="noisy actions: intended move, perpendicular slips "
                                          "or no move (--p-intended, --p-perpendicular, --p-stay)")
    p_intended: float = option(0.7, help="noisy model: probability of the intended move",
                               unit="1")
    p_perpendicular: float = option(0.1, help="noisy model: probability of each of the two "
                                              "perpendicular moves", unit="1")
    p_stay: float = option(0.1, help="noisy model: probability of not moving", unit="1")
    rewards: tuple[tuple[str, float], ...] = option(
        (), help="override a symbol's reward, e.g. C=-500 (repeatable)", parse=parse_reward,
        metavar="SYM=VALUE", flag="--reward", cli=False)

    def __post_init__(self):
        if self.map is not None and not isinstance(self.map, Path):
            _need(isinstance(self.map, str), f"map must be a path or None, got {self.map!r}")
            object.__setattr__(self, "map", Path(self.map))
        _need(isinstance(self.stochastic, bool),
              f"stochastic must be True or False, got {self.stochastic!r}")
        self.noise_model()  # validates the probabilities (also when --stochastic is off)
        rewards = tuple(tuple(r) for r in self.rewards)
        object.__setattr__(self, "rewards", rewards)
        for pair in rewards:
            _need(len(pair) == 2, f"a reward override is (SYMBOL, VALUE), got {pair!r}")
            sym, val = pair
            _need(sym in SYMBOLS, f"--reward: unknown symbol {sym!r}; valid: "
                                  f"{' '.join(SYMBOLS)} ({', '.join(SYMBOLS.values())})")
            _need(_finite(val), f"--reward {sym}: the reward must be a finite number, got {val!r}")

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
                                 unit="steps", default_text="none; give --horizon or --gamma")
    gamma: float | None = option(None, help="discount factor in [0, 1)", unit="1",
                                 default_text="none; give --horizon or --gamma")
    method: str = option("value", choices=METHODS,
                         help="solver: value iteration, policy iteration (exact sparse solve "
                              "or iterative evaluation), Q-learning; finite horizons: value")
    tol: float = option(1e-8, help="value iteration: stop when the sup-norm change of V is "
                                   "below this (> 0)", unit="value units")
    max_iter: int = option(100_000, help="value and policy iteration: the iteration cap; "
                                         "stopping there is reported as not converged (exit "
                                         "status 3)")
    sweeps: int = option(3000, help="Q-learning: sweeps over all (state, action) pairs")
    seed: int = option(0, help="Q-learning: seed of the sampled transitions (>= 0)")
    steps_left: int | None = option(None, help="finite horizon: report the policy with this "
                                               "many steps left, in 1..T", unit="steps",
                                    default_text="T")
    tie_tol: float = _tie_tol()

    def __post_init__(self):
        h, g = self.horizon, self.gamma
        _need((h is None) != (g is None),
              "give exactly one of --horizon (finite) and --gamma (discounted)")
        if h is not None:
            _need(_is_int(h) and h >= 1, f"--horizon must be an integer >= 1, got {h!r}")
            _need(self.method == "value", f"--method {self.method} is for discounted problems; "
                                          "finite horizons use value")
            k = self.steps_left
            _need(k is None or (_is_int(k) and 1 <= k <= h),
                  f"--steps-left must be an integer in 1..{h} (the horizon), got {k!r}")
        else:
            _need(_finite(g) and 0 <= g < 1, f"--gamma must be in [0, 1), got {g!r}")
            _need(self.steps_left is None, "--steps-left is for finite horizons (--horizon)")
        _need(self.method in METHODS, f"--method must be one of {', '.join(METHODS)}, "
                                      f"got {self.method!r}")
        _need(_finite(self.tol) and self.tol > 0,
              f"--tol must be a finite number > 0, got {self.tol!r}")
        _need(_is_int(self.max_iter) and self.max_iter >= 1,
              f"--max-iter must be an integer >= 1, got {self.max_iter!r}")
        _need(_is_int(self.sweeps) and self.sweeps >= 1,
              f"--sweeps must be an integer >= 1, got {self.sweeps!r}")
        _need(_is_int(self.seed) and self.seed >= 0,
              f"--seed must be an integer >= 0, got {self.seed!r}")
        _check_tie_tol(self.tie_tol)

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
    max_horizon: int = option(30, help="largest T swept", unit="steps")
    tie_tol: float = _tie_tol()

    def __post_init__(self):
        st = self.state
        _need(isinstance(st, tuple) and len(st) == 2 and all(_is_int(x) for x in st),
              f"--state must be ROW,COL (two integers counted from 1), got {st!r}")
        _need(_is_int(self.max_horizon) and self.max_horizon >= 1,
              f"--max-horizon must be an integer >= 1, got {self.max_horizon!r}")
        _check_tie_tol(self.tie_tol)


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

    size: int = option(1000, help="the map is SIZE x SIZE cells")
    horizon: int = option(15, help="T", unit="steps")
    repeats: int = option(3, help="timings are the best of this many runs (>= 1)")
    seed: int = option(0, help="seed of the random map (>= 0)")

    def __post_init__(self):
        for name in ("size", "horizon", "repeats"):
            v = getattr(self, name)
            _need(_is_int(v) and v >= 1, f"--{name} must be an integer >= 1, got {v!r}")
        _need(_is_int(self.seed) and self.seed >= 0,
              f"--seed must be an integer >= 0, got {self.seed!r}")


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

    rows: int = option(1000, help="rows of the map", unit="cells")
    cols: int = option(1000, help="columns of the map", unit="cells")
    seed: int = option(0, help="seed of the random symbols (>= 0)")
    out: Path | None = option(None, help="the map file to write (replaced atomically)",
                              parse=Path, metavar="FILE", default_text="required")

    def __post_init__(self):
        for name in ("rows", "cols"):
            v = getattr(self, name)
            _need(_is_int(v) and v >= 1, f"--{name} must be an integer >= 1, got {v!r}")
        _need(_is_int(self.seed) and self.seed >= 0,
              f"--seed must be an integer >= 0, got {self.seed!r}")
        _need(self.out is not None, "gridworld random-map needs --out FILE")
