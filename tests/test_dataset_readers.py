"""A sharded dataset folder opens in every Parquet reader as users type it (docs/datasets.md):
every row, nothing else, the same numbers; one shard alone describes itself."""

import json

import numpy as np
import pyarrow.parquet as pq
import pytest

from spinbot import shards
from spinbot.generation import GenerateConfig
from spinbot.shards import ShardConfig

GEN = GenerateConfig(samples=200, trajectories=6, seed=3, noise={"u": 0.1})


@pytest.fixture(scope="module")
def folder(tmp_path_factory):
    out = tmp_path_factory.mktemp("readers") / "ds"
    man = shards.generate_shards(out, GEN, ShardConfig(shards=3))
    return out, man, shards.read_all(out)


def _check(n_rows, traj, q2, ref):
    """A reader's rows, in any order, are the dataset's."""
    assert n_rows == len(ref)
    order = np.lexsort((np.asarray(q2), np.asarray(traj)))
    ref_order = np.lexsort((ref.q[:, 1], ref.traj))
    np.testing.assert_array_equal(np.asarray(traj)[order], ref.traj[ref_order])
    np.testing.assert_allclose(np.asarray(q2)[order], ref.q[ref_order, 1], rtol=0, atol=1e-13)


def test_pandas_reads_the_folder(folder):
    import pandas as pd

    out, _, ref = folder
    df = pd.read_parquet(out)
    assert list(df.columns[:3]) == ["t", "traj", "q1"]
    _check(len(df), df["traj"], df["q2"], ref)


def test_pyarrow_dataset_reads_the_folder(folder):
    import pyarrow.dataset as pds

    out, _, ref = folder
    table = pds.dataset(out).to_table()
    _check(table.num_rows, table["traj"], table["q2"], ref)
    assert table.schema.field("qdd1").metadata[b"unit"] == b"m/s^2"


@pytest.mark.parametrize("pattern", ["*.parquet", "**/*.parquet"])
def test_polars_reads_the_documented_glob(folder, pattern):
    import polars as pl

    out, _, ref = folder
    df = pl.scan_parquet(f"{out}/{pattern}").collect()
    _check(df.height, df["traj"].to_numpy(), df["q2"].to_numpy(), ref)


@pytest.mark.parametrize("pattern", ["*.parquet", "**/*.parquet"])
def test_duckdb_reads_the_glob(folder, pattern):
    import duckdb

    out, _, ref = folder
    con = duckdb.connect()
    traj, q2 = con.sql(f"SELECT traj, q2 FROM read_parquet('{out}/{pattern}')").fetchnumpy().values()
    _check(len(traj), traj, q2, ref)


def test_hugging_face_datasets_reads_the_folder(folder, tmp_path):
    import datasets

    out, _, ref = folder
    datasets.disable_progress_bars()
    d = datasets.load_dataset("parquet", data_dir=str(out), cache_dir=str(tmp_path / "hf"))
    train = d["train"]
    _check(train.num_rows, train["traj"], train["q2"], ref)


def test_ray_data_reads_the_folder(folder, ray_session):
    import ray

    out, _, ref = folder
    rows = ray.data.read_parquet(str(out)).select_columns(["traj", "q2"]).take_all()
    _check(len(rows), [r["traj"] for r in rows], [r["q2"] for r in rows], ref)


def test_one_shard_alone_describes_itself_and_identifies(folder, tmp_path, in_process):
    import shutil

    out, man, _ = folder
    alone = tmp_path / "copied.parquet"
    shutil.copy(out / "shard-00001.parquet", alone)
    sch = pq.read_schema(alone)
    for name in ("t", "traj", "q3", "u2", "qd_des1"):
        assert {b"unit", b"description"} <= set(sch.field(name).metadata)
    assert sch.field("u2").metadata[b"unit"] == b"N m"
    meta = json.loads(sch.metadata[b"spinbot"])
    entry = man["shards"][1]
    assert meta["shard"]["seed"] == entry["seed"] and meta["shard"]["trajectories"] == [2, 4]
    assert meta["config"]["seed"] == entry["seed"] and meta["config"]["trajectories"] == 2
    assert meta["dataset"]["generator"] == man["generator"]
    assert meta["params"]["m2"] == 1.5 and meta["log_dt"] == man["log_dt"]
    rc, stdout, err = in_process("spinbot", "identify", alone, "--json")
    assert rc == 0, err
    result = json.loads(stdout)
    assert result["n_samples"] == entry["rows"]
    assert abs(result["m2"] - 1.5) < 0.05
