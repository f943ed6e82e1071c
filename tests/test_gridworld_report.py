"""gridworld.report: terminal text, strict JSON, output files."""

import json

import numpy as np
import pytest

from gridworld import problem, report
from gridworld.config import ModelConfig, SolveConfig
from robokit.errors import InputError


@pytest.fixture(scope="module")
def apartment():
    return problem.solve(ModelConfig(stochastic=True), SolveConfig(horizon=15))


def test_small_maps_are_printed_whole(apartment):
    text = report.text(apartment)
    lines = text.splitlines()
    assert lines[0].startswith("apartment (9 x 10, noisy), value: T = 15")
    assert len(lines) == 1 + 1 + 9 + 1 + 9 + 1
    assert "action counts: down 20, right 17, up 11, left 19, stay 23" in text


def test_strict_json():
    text = report.dumps({"a": float("nan"), "b": np.array([1.0, np.inf]), "c": np.int8(3)})
    assert json.loads(text) == {"a": None, "b": [1.0, None], "c": 3}
    assert "NaN" not in text and "Infinity" not in text


def test_summary_records_every_field(apartment):
    s = report.summary(apartment)
    assert s["settings"]["config"]["model"]["stochastic"] is True
    assert s["settings"]["config"]["solve"]["horizon"] == 15
    assert s["n_ties"] == len(s["ties"])
    json.dumps(s, allow_nan=False)


def test_files_round_trip(apartment, tmp_path):
    report.write(tmp_path / "a.npz", apartment, {"command": ["gridworld", "solve"]})
    with np.load(tmp_path / "a.npz") as z:
        np.testing.assert_array_equal(z["values"], apartment.values)
        np.testing.assert_array_equal(z["policy"], apartment.policy)
        assert list(z["actions"]) == ["down", "right", "up", "left", "stay"]
    report.write(tmp_path / "a.json", apartment)
    obj = json.loads((tmp_path / "a.json").read_text())
    np.testing.assert_allclose(obj["values"], apartment.values)
    with pytest.raises(InputError, match=".npz or .json"):
        report.check_output_file(tmp_path / "a.csv")
    with pytest.raises(InputError, match="use --out FILE.npz"):
        report.check_output_file(tmp_path / "a.json", (1000, 1000))


def test_summary_holds_the_map_it_solved(apartment):
    s = report.summary(apartment)
    assert s["grid"] == ["".join(row) for row in apartment.grid]
    assert "grid" not in report.summary(apartment, grids=False)
    from gridworld import answers

    m = answers.mdp_of(s)  # the report rebuilds the run's MDP from its summary
    np.testing.assert_array_equal(m.rewards, apartment.mdp.rewards)
    assert m.noise == apartment.mdp.noise
