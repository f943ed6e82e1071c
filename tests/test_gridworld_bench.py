"""gridworld.bench and robokit.memory: the benchmark's record, memory estimates."""

import pytest

from gridworld import bench
from gridworld.config import BenchConfig
from robokit import memory
from robokit.errors import InputError


def test_bench_record():
    r = bench.run(BenchConfig(size=50, horizon=5, repeats=1))
    assert r["states"] == 2500 and r["horizon"] == 5
    for key in ("parse_s", "build_s", "solve_s", "summary_s", "bare_gather_s", "bare_stencil_s"):
        assert r[key] > 0
    assert r["pipeline_s"] >= r["solve_s"]
    assert r["solve_over_gather"] == pytest.approx(r["solve_s"] / r["bare_gather_s"])
    assert 0 < r["solve_peak_bytes"] < 2500 * 400
    assert "solver / bare gather" in bench.text(r)


def test_too_big_is_refused_before_allocating():
    with pytest.raises(InputError, match=r"bench on a 1000000 x 1000000 map needs about .* TiB"):
        bench.run(BenchConfig(size=1_000_000))


def test_memory_helpers(monkeypatch):
    assert memory.fmt_bytes(512) == "512 B" and memory.fmt_bytes(3 * 2**30) == "3 GiB"
    assert memory.available_bytes() > 2**20
    monkeypatch.setattr(memory, "available_bytes", lambda: 1000)
    memory.check(700, "small work")
    with pytest.raises(InputError, match="big work needs about 2 KiB of memory; this machine "
                                         "has 1000 B available"):
        memory.check(2048, "big work")
