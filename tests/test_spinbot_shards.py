"""Sharded datasets: Parquet shards + manifest, resume, streaming identification."""

import json

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq
import pytest

from robokit.errors import InputError
from spinbot import identify, shards
from spinbot.generation import GenerateConfig, generate_dataset
from spinbot.identification import streaming
from spinbot.identify import IdentifyConfig
from spinbot.shards import ShardConfig

GEN = GenerateConfig(samples=300, trajectories=5, seed=7, noise={"u": 0.2})
SHARDS = ShardConfig(shards=3)


def _bytes(folder):
    return {p.name: p.read_bytes() for p in sorted(folder.glob("shard-*.parquet"))}


@pytest.fixture(scope="module")
def made(tmp_path_factory):
    out = tmp_path_factory.mktemp("shards") / "ds"
    man = shards.generate_shards(out, GEN, SHARDS)
    return out, man


def test_shards_hold_the_simulation_of_their_own_seed(made):
    out, man = made
    assert man["complete"] and man["rows"] == 1500
    assert [s["trajectories"] for s in man["shards"]] == [[0, 1], [1, 3], [3, 5]]
    assert len({s["seed"] for s in man["shards"]}) == 3
    for entry in man["shards"]:
        table = pq.read_table(out / entry["file"])  # plain pyarrow, no project code
        assert table.num_rows == entry["rows"]
        assert table.column_names[:2] == ["t", "traj"]
        assert table.schema.field("u2").metadata[b"unit"] == b"N m"
        assert {"q1", "qd2", "qdd3", "u1", "q_des1", "qd_des3"} <= set(table.column_names)
        lo, hi = entry["trajectories"]
        ref = generate_dataset(GenerateConfig(samples=300, trajectories=hi - lo,
                                              seed=entry["seed"], noise={"u": 0.2}))
        np.testing.assert_array_equal(table.column("traj").to_numpy(), ref.traj + lo)
        np.testing.assert_array_equal(table.column("q2").to_numpy(), ref.q[:, 1])
        np.testing.assert_array_equal(table.column("u3").to_numpy(), ref.u[:, 2])
        np.testing.assert_array_equal(table.column("qd_des1").to_numpy(), ref.qd_des[:, 0])
        assert shards.sha256(out / entry["file"]) == entry["sha256"]
    on_disk = json.loads((out / "__spinbot__/manifest.json").read_text())
    assert on_disk["model"]["m2"] == 1.5 and on_disk["generator"]["seed"] == 7
    assert on_disk["versions"]["pyarrow"] == pa.__version__
    # no records, no lock, no staging: the shards and the manifest only
    assert sorted(str(p.relative_to(out)) for p in out.rglob("*")) == [
        "__spinbot__", "__spinbot__/manifest.json",
        "shard-00000.parquet", "shard-00001.parquet", "shard-00002.parquet"]


def test_streamed_identification_equals_in_memory_fit(made):
    out, _ = made
    ds = shards.read_all(out)
    for model, deadband in (("rigid", 0.0), ("full", 0.1)):
        cfg = IdentifyConfig(model=model, deadband=deadband)
        whole, train, test_rmse, test_files = streaming.fit_shards(out, cfg)
        ref = identify.fit(ds, model, coulomb_deadband=deadband)
        np.testing.assert_allclose(whole.theta, ref.theta, rtol=1e-10)
        np.testing.assert_allclose(whole.stderr, ref.stderr, rtol=1e-8)
        np.testing.assert_allclose(whole.rmse, ref.rmse, rtol=1e-10)
        assert test_files == ["shard-00002.parquet"]
        held = ds.traj >= 3
        ref_train = identify.fit(ds.select(~held), model, coulomb_deadband=deadband)
        # summed in another order: a parameter near zero (a friction term of 1e-4) differs
        # at 1e-14 absolute, not relative
        np.testing.assert_allclose(train.theta, ref_train.theta, rtol=1e-10, atol=1e-12)
        np.testing.assert_allclose(test_rmse, identify.evaluate(ref_train, ds.select(held)),
                                   rtol=1e-9)
    _, _, _, named = streaming.fit_shards(out, IdentifyConfig(), test="0,shard-00001")
    assert named == ["shard-00000.parquet", "shard-00001.parquet"]
    with pytest.raises(InputError, match="no shard"):
        streaming.fit_shards(out, IdentifyConfig(), test="7")


def test_resume_after_an_interruption_makes_only_the_missing_shards(made, tmp_path):
    ref_out, _ = made
    out = tmp_path / "ds"

    def interrupted(fn, tasks):  # the run dies after the first shard
        fn(tasks[0])
        raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        shards.generate_shards(out, GEN, SHARDS, mapper=interrupted)
    assert sorted(p.name for p in out.glob("*.parquet")) == ["shard-00000.parquet"]
    assert not json.loads((out / "__spinbot__/manifest.json").read_text())["complete"]
    first = (out / "shard-00000.parquet").stat().st_mtime_ns
    with pytest.raises(InputError, match="--resume"):
        shards.generate_shards(out, GEN, SHARDS)  # nothing is silently overwritten
    seen = []
    man = shards.generate_shards(out, GEN, ShardConfig(shards=3, resume=True),
                                 mapper=lambda fn, ts: [seen.append(t) or fn(t) for t in ts])
    rest = ["shard-00001.parquet", "shard-00002.parquet"]
    assert [t.file for t in seen] == rest
    assert man["made_now"] == rest
    assert (out / "shard-00000.parquet").stat().st_mtime_ns == first
    assert _bytes(out) == _bytes(ref_out)  # byte-identical to an uninterrupted run
    again = shards.generate_shards(out, GEN, ShardConfig(shards=3, resume=True))
    assert again["made_now"] == []


def test_resume_refuses_a_shard_it_did_not_write(made, tmp_path):
    import shutil

    ref_out, _ = made
    out = tmp_path / "ds"

    def interrupted(fn, tasks):
        fn(tasks[0])
        raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        shards.generate_shards(out, GEN, SHARDS, mapper=interrupted)
    # a whole, correct shard copied in with no record of this generation's: refused, kept
    shutil.copy(ref_out / "shard-00001.parquet", out / "shard-00001.parquet")
    with pytest.raises(InputError, match="not written by this generation"):
        shards.generate_shards(out, GEN, ShardConfig(shards=3, resume=True))
    assert (out / "shard-00001.parquet").exists()
    (out / "shard-00001.parquet").unlink()
    man = shards.generate_shards(out, GEN, ShardConfig(shards=3, resume=True))
    assert man["made_now"] == ["shard-00001.parquet", "shard-00002.parquet"]
    assert _bytes(out) == _bytes(ref_out)


def test_resume_after_a_kill_between_the_record_and_the_rename(made, tmp_path):
    ref_out, _ = made
    out = tmp_path / "ds"

    def killed(fn, tasks):  # shard 1's record is written, the shard not yet renamed into place
        fn(tasks[0])
        fn(tasks[1])
        (out / "shard-00001.parquet").rename(out / "__spinbot__/staging/shard-00001.parquet.part")
        raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        shards.generate_shards(out, GEN, SHARDS, mapper=killed)
    man = shards.generate_shards(out, GEN, ShardConfig(shards=3, resume=True))
    assert man["made_now"] == ["shard-00001.parquet", "shard-00002.parquet"]
    assert _bytes(out) == _bytes(ref_out)
    assert not (out / "__spinbot__/staging").exists()


def test_resume_refuses_a_changed_shard_or_a_different_command(made, tmp_path):
    import shutil

    ref_out, _ = made
    out = tmp_path / "ds"
    shutil.copytree(ref_out, out)
    with pytest.raises(InputError, match="generator.seed: 7 in the folder, 8 now"):
        shards.generate_shards(out, GenerateConfig(samples=300, trajectories=5, seed=8,
                                                   noise={"u": 0.2}),
                               ShardConfig(shards=3, resume=True))
    with pytest.raises(InputError, match="shard plan"):
        shards.generate_shards(out, GEN, ShardConfig(shards=5, resume=True))
    (out / "shard-00001.parquet").write_bytes(b"not the shard")
    with pytest.raises(InputError, match="does not match its checksum"):
        shards.generate_shards(out, GEN, ShardConfig(shards=3, resume=True))
    assert (out / "shard-00001.parquet").read_bytes() == b"not the shard"  # kept


def test_refuses_a_folder_that_is_not_a_dataset_and_bad_plans(tmp_path):
    (tmp_path / "notes.txt").write_text("mine")
    with pytest.raises(InputError, match="not empty"):
        shards.generate_shards(tmp_path, GEN, SHARDS)
    assert [p.name for p in tmp_path.iterdir()] == ["notes.txt"]
    with pytest.raises(InputError, match="at least 9 trajectories"):
        shards.plan(GEN, ShardConfig(shards=9))
    with pytest.raises(InputError, match="not both"):
        ShardConfig(shards=2, shard_samples=100)
    assert len(shards.plan(GEN, ShardConfig(shard_samples=700))) == 3  # 2 trajectories each


def _on_ray(fn, tasks):
    from robokit import cluster

    return cluster.map_ordered(fn, tasks, num_cpus=1)


def test_shards_made_on_ray_are_byte_identical_to_local_ones(made, ray_session, tmp_path):
    ref_out, ref_man = made
    out = tmp_path / "ds"
    man = shards.generate_shards(out, GEN, SHARDS, mapper=_on_ray, threads=1)
    assert _bytes(out) == _bytes(ref_out)
    assert [s["sha256"] for s in man["shards"]] == [s["sha256"] for s in ref_man["shards"]]
    cfg = IdentifyConfig(model="friction")
    local = streaming.fit_shards(ref_out, cfg)
    remote = streaming.fit_shards(out, cfg, mapper=_on_ray)
    np.testing.assert_allclose(remote[0].theta, local[0].theta, rtol=1e-12)
    np.testing.assert_allclose(remote[2], local[2], rtol=1e-12)
