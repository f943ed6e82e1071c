"""robokit.config: options declared once on config fields, argparse built from them."""

import dataclasses
from dataclasses import dataclass

import pytest

from robokit.cli import Parser
from robokit.config import add_options, check_fields, describe_bounds, from_args, option, to_dict
from robokit.errors import InputError


@dataclass(frozen=True)
class Example:
    alpha: float = option(0.1, help="learning rate", unit="1")
    count: int = option(3, help="how many")
    method: str = option("pg", help="optimizer", choices=("pg", "reps"))
    gains: tuple[float, float, float] | None = option(None, help="gains", unit="N/m", n=3,
                                                      default_text="the model's value")
    learn: bool = option(False, help="learn it")
    on: bool = option(True, help="on by default")
    hidden: dict = option(factory=dict, help="not an option", cli=False)

    def __post_init__(self):
        if self.count < 1:
            raise InputError(f"count must be >= 1, got {self.count}")


def parse(*argv):
    p = Parser(prog="t")
    add_options(p, Example)
    return p, p.parse_args(list(argv))


def test_defaults_round_trip_to_the_config():
    _, ns = parse()
    assert from_args(Example, ns) == Example()


def test_values_types_and_lists():
    _, ns = parse("--alpha", "-0.5", "--count", "7", "--method", "reps", "--gains", "1,2,3",
                  "--learn", "--no-on")
    cfg = from_args(Example, ns, hidden={"a": 1})
    assert cfg == Example(alpha=-0.5, count=7, method="reps", gains=(1.0, 2.0, 3.0), learn=True,
                          on=False, hidden={"a": 1})


def test_one_value_broadcasts_and_wrong_length_is_refused(capsys):
    _, ns = parse("--gains", "5")
    assert from_args(Example, ns).gains == (5.0, 5.0, 5.0)
    with pytest.raises(SystemExit) as e:
        parse("--gains", "1,2")
    assert e.value.code == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "expected 1 or 3 numbers, got 2" in err[0]


@pytest.mark.parametrize("argv, text", [
    (("--count", "1.5"), "count: expected an integer, got '1.5'"),
    (("--method", "sgd"), "invalid choice: 'sgd'"),
    (("--alpha", "x"), "alpha: expected a number"),
    (("--nope",), "unrecognized arguments: --nope"),
])
def test_bad_arguments_are_one_line(capsys, argv, text):
    with pytest.raises(SystemExit) as e:
        parse(*argv)
    assert e.value.code == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and text in err[0], err


def test_validation_lives_in_the_config():
    _, ns = parse("--count", "0")
    with pytest.raises(InputError, match="count must be >= 1"):
        from_args(Example, ns)


def test_help_shows_units_defaults_and_choices():
    p, _ = parse()
    text = p.format_help()
    assert "learning rate [1] (default: 0.1)" in text
    assert "gains [N/m] (default: the model's value)" in text
    assert "{pg,reps}" in text and "--no-on" in text and "--hidden" not in text


def test_negative_number_lists_are_values():
    p = Parser(prog="t")
    p.add_argument("--theta")
    assert p.parse_args(["--theta", "-1,0,2e3"]).theta == "-1,0,2e3"


def test_to_dict_records_every_field():
    d = to_dict(Example(gains=(1.0, 2.0, 3.0)))
    assert set(d) == {"alpha", "count", "method", "gains", "learn", "on", "hidden"}
    assert d["gains"] == [1.0, 2.0, 3.0]


@dataclass(frozen=True)
class Bounded:
    rate: float = option(0.5, help="a rate", unit="1", low=0, high=1, low_open=True)
    count: int = option(3, help="how many", integer=True, low=1)
    scale: float | None = option(None, help="a scale", finite=True, nullable=True)
    gains: tuple[float, float] = option((1.0, 2.0), help="gains", n=2, low=0)

    def __post_init__(self):
        check_fields(self)


@pytest.mark.parametrize("kwargs, text", [
    ({"rate": 0}, "--rate must be a finite number in (0, 1], got 0"),
    ({"rate": 1.5}, "--rate must be a finite number in (0, 1], got 1.5"),
    ({"rate": float("nan")}, "--rate must be a finite number in (0, 1], got nan"),
    ({"rate": "x"}, "--rate must be a finite number in (0, 1], got 'x'"),
    ({"count": 0}, "--count must be an integer >= 1, got 0"),
    ({"count": 2.0}, "--count must be an integer >= 1, got 2.0"),
    ({"count": True}, "--count must be an integer >= 1, got True"),
    ({"scale": float("inf")}, "--scale must be a finite number (or none), got inf"),
    ({"gains": (1.0, -1.0)}, "--gains must hold values that are each a finite number >= 0"),
])
def test_declared_bounds_are_checked_in_one_place(kwargs, text):
    with pytest.raises(InputError) as e:
        Bounded(**kwargs)
    assert str(e.value).startswith(text)


def test_declared_bounds_accept_numpy_numbers_and_none():
    import numpy as np

    cfg = Bounded(rate=np.float64(1.0), count=np.int64(2), scale=None, gains=(0.0, 3.0))
    assert cfg.count == 2
    assert describe_bounds(dataclasses.fields(Bounded)[1].metadata["bounds"]) == "an integer >= 1"
