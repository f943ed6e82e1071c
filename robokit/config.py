"""Options that live once: help, units and choices on config dataclass fields.

A config is a frozen dataclass whose fields are declared with :func:`option`; validation lives
in its ``__post_init__``. :func:`add_options` builds the argparse options of a command from
one or more configs and :func:`from_args` builds the configs back from the parsed arguments,
so a command line is: parse -> configs -> library call -> run folder.

    @dataclass(frozen=True)
    class TrainConfig:
        alpha: float = option(0.1, help="learning rate", unit="1")
        method: str = option("pg", help="optimizer", choices=("pg", "reps"))

    add_options(parser, TrainConfig)           # --alpha ALPHA, --method {pg,reps}
    cfg = from_args(TrainConfig, parser.parse_args())

Field metadata understood here:

* ``help`` (required for a command-line option) and ``unit`` (shown as "[unit]").
* ``choices``: the valid values (argparse refuses others in one line).
* ``n``: a comma-separated list of floats of this length (one value is broadcast).
* ``parse``: a function str -> value for anything else; ``metavar``: the help's placeholder.
* ``flag``: the option's name if not ``--field-name``; ``cli=False``: not an option.
* ``default_text``: what the help says the default is (e.g. "the model's value" for a
  ``None`` default, "no noise" for an empty dict).
* Bounds, checked by :func:`check_fields` for the Python API and the command line alike:
  ``integer`` (an int, numpy's included, never a bool), ``finite`` (a real number that is not
  inf or NaN), ``low`` / ``high`` (inclusive limits; ``low_open`` / ``high_open`` make them
  strict), ``nullable`` (``None`` is also accepted). Tuples (``n=``) are checked element-wise.

    @dataclass(frozen=True)
    class TrainConfig:
        alpha: float = option(0.1, help="learning rate", unit="1", low=0, low_open=True)
        iterations: int = option(100, help="updates", integer=True, low=1)

        def __post_init__(self):
            check_fields(self)      # every declared bound, with one message format
            ...                     # then the checks that involve several fields
"""

from __future__ import annotations

import argparse
import dataclasses
import math
import numbers
import types
import typing
from collections.abc import Callable, Iterable
from typing import Any

from robokit.errors import InputError

_MISSING = dataclasses.MISSING


def option(default: Any = _MISSING, *, factory: Callable[[], Any] | None = None, help: str,
           unit: str | None = None, choices: Iterable | None = None, n: int | None = None,
           parse: Callable[[str], Any] | None = None, metavar: str | None = None,
           flag: str | None = None, cli: bool = True, default_text: str | None = None,
           integer: bool = False, finite: bool = False, low: float | None = None,
           high: float | None = None, low_open: bool = False, high_open: bool = False,
           nullable: bool = False) -> Any:
    """A dataclass field carrying its command-line description and its bounds (see the module
    docstring)."""
    meta = {"help": help, "unit": unit, "choices": tuple(choices) if choices is not None else None,
            "n": n, "parse": parse, "metavar": metavar, "flag": flag, "cli": cli,
            "default_text": default_text,
            "bounds": bounds(integer=integer, finite=finite, low=low, high=high,
                             low_open=low_open, high_open=high_open, nullable=nullable)}
    if factory is not None:
        return dataclasses.field(default_factory=factory, metadata=meta)
    return dataclasses.field(default=default, metadata=meta)


def bounds(*, integer: bool = False, finite: bool = False, low: float | None = None,
           high: float | None = None, low_open: bool = False, high_open: bool = False,
           nullable: bool = False) -> dict:
    """A bounds record as :func:`option` stores it (a limit implies ``finite``)."""
    return {"integer": integer, "finite": finite or low is not None or high is not None,
            "low": low, "high": high, "low_open": low_open, "high_open": high_open,
            "nullable": nullable}


def check_value(name: str, x: Any, **bounds_: Any) -> Any:
    """``x`` if it satisfies the bounds (the keywords of :func:`option`), else InputError
    in the message format of :func:`check_fields`: for a function's arguments, where no config
    field declares them (``check_value("max_iter", n, integer=True, low=1)``)."""
    b = bounds(**bounds_)
    if not within(x, b):
        raise InputError(f"{name} must be {describe_bounds(b)}, got {x!r}")
    return x


def is_int(x: Any) -> bool:
    """An integer (Python or numpy), not a bool: for validating config fields."""
    return isinstance(x, numbers.Integral) and not isinstance(x, bool)


def is_real(x: Any) -> bool:
    """A real number (Python or numpy), not a bool: for validating config fields."""
    return isinstance(x, numbers.Real) and not isinstance(x, bool)


def describe_bounds(b: dict) -> str:
    """'an integer >= 1', 'a finite number in (0, 1]', ... from a field's bounds."""
    what = "an integer" if b["integer"] else ("a finite number" if b["finite"] else "a number")
    lo, hi = b["low"], b["high"]
    if lo is not None and hi is not None:
        text = (f"{what} in {'(' if b['low_open'] else '['}{lo:g}, {hi:g}"
                f"{')' if b['high_open'] else ']'}")
    elif lo is not None:
        text = f"{what} {'>' if b['low_open'] else '>='} {lo:g}"
    elif hi is not None:
        text = f"{what} {'<' if b['high_open'] else '<='} {hi:g}"
    else:
        text = what
    return text + (" (or none)" if b["nullable"] else "")


def within(x: Any, b: dict) -> bool:
    """Whether one value satisfies a field's bounds (see :func:`option`)."""
    if x is None:
        return b["nullable"]
    if b["integer"] and not is_int(x):
        return False
    if not is_real(x):
        return False
    if b["finite"] and not math.isfinite(x):
        return False
    lo, hi = b["low"], b["high"]
    if lo is not None and (x <= lo if b["low_open"] else x < lo):
        return False
    if hi is not None and (x >= hi if b["high_open"] else x > hi):
        return False
    return True


def _has_bounds(b: dict | None) -> bool:
    return bool(b) and (b["integer"] or b["finite"])


def check_fields(cfg: Any) -> None:
    """Raise :class:`InputError` for the first field of ``cfg`` outside its declared bounds.

    The message names the option as the command line spells it, the valid values and the
    value given: ``--samples must be an integer >= 1, got 0``."""
    for f in dataclasses.fields(cfg):
        b = f.metadata.get("bounds")
        if not _has_bounds(b):
            continue
        x = getattr(cfg, f.name)
        name = f.metadata.get("flag") or "--" + f.name.replace("_", "-")
        if isinstance(x, tuple | list):
            bad = [v for v in x if not within(v, b)]
            if bad:
                each = describe_bounds({**b, "nullable": False})
                raise InputError(f"{name} must hold values that are each {each}, "
                                 f"got {x!r}")
        elif not within(x, b):
            raise InputError(f"{name} must be {describe_bounds(b)}, got {x!r}")


def floats(text: str, n: int | None = None, name: str = "value") -> list[float]:
    """Parse 'a,b,c' (or one value broadcast to n) into floats."""
    try:
        vals = [float(x) for x in text.split(",") if x.strip() != ""]
    except ValueError:
        raise argparse.ArgumentTypeError(
            f"{name}: expected comma-separated numbers, got {text!r}") from None
    if n is not None:
        if len(vals) == 1:
            vals = vals * n
        if len(vals) != n:
            raise argparse.ArgumentTypeError(f"{name}: expected 1 or {n} numbers, got {len(vals)}")
    return vals


def _strip_optional(tp: Any) -> Any:
    if isinstance(tp, types.UnionType) or typing.get_origin(tp) is typing.Union:
        args = [a for a in typing.get_args(tp) if a is not type(None)]
        if len(args) == 1:
            return args[0]
    return tp


def _parser_for(name: str, tp: Any, meta: dict) -> Callable[[str], Any] | None:
    if meta["parse"] is not None:
        return meta["parse"]
    if meta["n"] is not None:
        n = meta["n"]
        return lambda s: tuple(floats(s, n, name))
    base = _strip_optional(tp)
    if base in (int, float):
        return _number(base, name)
    if base is str:
        return str
    origin = typing.get_origin(base)
    if origin is tuple:
        args = typing.get_args(base)
        if args and all(a is float for a in args if a is not Ellipsis):
            k = None if Ellipsis in args else len(args)
            return lambda s: tuple(floats(s, k, name))
    return None


def bounded(kind: type, name: str, **bounds_: Any) -> Callable[[str], Any]:
    """An argparse ``type``: text -> ``kind`` within the bounds (the keywords of
    :func:`option`), for the few options that are not config fields
    (``type=bounded(int, "--batch", integer=True, low=1)``)."""
    parse = _number(kind, name)

    def checked(s: str):
        x = parse(s)
        b = bounds(**bounds_)
        if not within(x, b):  # argparse names the option: "argument --batch: must be ..."
            raise argparse.ArgumentTypeError(f"must be {describe_bounds(b)}, got {x!r}")
        return x
    return checked


def _number(kind: type, name: str) -> Callable[[str], Any]:
    """int or float from text, with a one-line argparse error naming the option."""
    what = "an integer" if kind is int else "a number"

    def parse(s: str):
        try:
            return kind(s)
        except ValueError:
            raise argparse.ArgumentTypeError(f"{name}: expected {what}, got {s!r}") from None
    return parse


def cli_fields(cls: type) -> list[dataclasses.Field]:
    """The fields of ``cls`` that are command-line options."""
    return [f for f in dataclasses.fields(cls) if f.metadata.get("cli", False)]


def add_options(parser: argparse.ArgumentParser | argparse._ArgumentGroup, cls: type, *,
                exclude: Iterable[str] = (), only: Iterable[str] | None = None,
                defaults: dict[str, Any] | None = None) -> list[str]:
    """Add one option per command-line field of config class ``cls``; returns their names.

    ``defaults`` overrides field defaults for this command (e.g. fewer iterations)."""
    hints = typing.get_type_hints(cls)
    exclude, only = set(exclude), (set(only) if only is not None else None)
    defaults = defaults or {}
    added = []
    for f in cli_fields(cls):
        if f.name in exclude or (only is not None and f.name not in only):
            continue
        meta = f.metadata
        flag = meta["flag"] or "--" + f.name.replace("_", "-")
        if f.name in defaults:
            default = defaults[f.name]
        elif f.default is not _MISSING:
            default = f.default
        elif f.default_factory is not _MISSING:
            default = f.default_factory()
        else:
            raise TypeError(f"{cls.__name__}.{f.name}: a command-line field needs a default")
        text = meta["help"]
        if meta["unit"]:
            text += f" [{meta['unit']}]"
        if meta["default_text"]:
            text += f" (default: {meta['default_text']})"
        elif default is None:
            text += " (default: none)"
        else:
            shown = (",".join(f"{v:g}" if isinstance(v, int | float) else str(v) for v in default)
                     if isinstance(default, tuple) else default)
            text += f" (default: {shown})"
        base = _strip_optional(hints[f.name])
        kwargs: dict[str, Any] = {"dest": f.name, "default": default,
                                  "help": text.replace("%", "%%")}
        if base is bool and meta["parse"] is None:
            kwargs["action"] = argparse.BooleanOptionalAction
        else:
            conv = _parser_for(f.name, hints[f.name], meta)
            if conv is None:
                raise TypeError(f"{cls.__name__}.{f.name}: give metadata 'parse' for its type")
            kwargs["type"] = conv
            if meta["choices"] is not None:
                kwargs["choices"] = meta["choices"]
            if meta["metavar"]:
                kwargs["metavar"] = meta["metavar"]
            elif meta["n"]:
                kwargs["metavar"] = ",".join(f"{f.name.upper()}{i + 1}" for i in range(meta["n"]))
        parser.add_argument(flag, **kwargs)
        added.append(f.name)
    return added


def from_args(cls: type, ns: argparse.Namespace, **extra: Any):
    """Build config ``cls`` from parsed arguments: every command-line field present in ``ns``,
    plus ``extra`` (fields that are not options, or values computed by the command)."""
    kwargs = {f.name: getattr(ns, f.name) for f in cli_fields(cls) if hasattr(ns, f.name)}
    kwargs.update(extra)
    return cls(**kwargs)


def to_dict(cfg: Any) -> dict:
    """Every field of a config (nested configs included), JSON-ready."""
    from robokit.atomic import to_jsonable

    return to_jsonable(dataclasses.asdict(cfg))
