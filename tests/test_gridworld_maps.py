"""gridworld.maps: the map format, its errors, rewards per symbol."""

import numpy as np
import pytest

from gridworld import maps
from robokit.errors import InputError


@pytest.mark.parametrize("text,msg", [
    ("", "empty map"),
    ("# only a comment\n\n", "empty map"),
    ("...\n..\n", "line 2: 2 cells"),
    ("..\n.X\n", "line 2, column 2: unknown symbol 'X'"),
    ("..\n\n..\n", "blank line"),
    (".\u00e9\n", "unknown symbol"),
])
def test_bad_maps(text, msg):
    with pytest.raises(InputError, match=msg):
        maps.parse_map(text, "m.txt")


@pytest.mark.parametrize("text", [
    ". O T\nD . C\n", "# comment\n.OT\r\nD.C\r\n\n\n", "\n\n. O T\n  # indented comment\nD . C",
    "\t.\tO\tT\nD .C\n",
])
def test_fast_parser_equals_checked_parser(text):
    fast = maps._parse_fast(text)
    assert fast is not None
    np.testing.assert_array_equal(fast, maps._parse_checked(text, "m"))
    np.testing.assert_array_equal(fast, [[".", "O", "T"], ["D", ".", "C"]])
    assert fast.dtype == np.dtype("<U1")


def test_random_maps_round_trip_through_text():
    grid = maps.random_map(37, 53, np.random.default_rng(3))
    text = "\n".join(" ".join(r) for r in grid) + "\n"
    np.testing.assert_array_equal(maps.parse_map(text), grid)


def test_load_map(tmp_path):
    p = tmp_path / "m.txt"
    p.write_text("# a small flat\n. . T\nO . D\n")
    np.testing.assert_array_equal(maps.load_map(p), [[".", ".", "T"], ["O", ".", "D"]])
    assert maps.load_map(None).shape == (9, 10)
    with pytest.raises(InputError, match="no such map file"):
        maps.load_map(tmp_path / "missing.txt")
    (tmp_path / "bin.txt").write_bytes(b"\xff\xfe..")
    with pytest.raises(InputError, match="not a text file"):
        maps.load_map(tmp_path / "bin.txt")


def test_load_map_refuses_a_file_larger_than_memory(tmp_path, monkeypatch):
    from robokit import memory

    p = tmp_path / "m.txt"
    p.write_text(". " * 500 + "\n")
    monkeypatch.setattr(memory, "available_bytes", lambda: 1000)
    with pytest.raises(InputError, match="needs about .* of memory; this machine has"):
        maps.load_map(p)


def test_reward_grid():
    grid = maps.parse_map(". O D\nW C T\n")
    np.testing.assert_array_equal(maps.reward_grid(grid), [[0, -1e5, 35], [-100, -3000, 1000]])
    r = maps.reward_grid(grid, {"C": -500})
    assert r[1, 1] == -500 and r[1, 2] == 1000
    with pytest.raises(InputError, match="unknown symbol 'X' in rewards"):
        maps.reward_grid(grid, {"X": 1})
    with pytest.raises(InputError, match="finite"):
        maps.reward_grid(grid, {"T": float("inf")})
    with pytest.raises(InputError, match="unknown symbol 'Z' in the map"):
        maps.reward_grid(np.array([[".", "Z"]]))
