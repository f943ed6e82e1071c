"""The error corpus of sharded datasets (issue 19): each damage is refused with status 2 and one
line naming it, before any fitting, and nothing is left behind or deleted."""

import json
import shutil

import pyarrow as pa
import pyarrow.parquet as pq
import pytest

from spinbot import shards
from spinbot.generation import GenerateConfig
from spinbot.manifest import MANIFEST, sha256
from spinbot.shards import ShardConfig

GEN = GenerateConfig(samples=100, trajectories=4, seed=5)


@pytest.fixture(scope="module")
def good(tmp_path_factory):
    base = tmp_path_factory.mktemp("damage")
    out = base / "good"
    shards.generate_shards(out, GEN, ShardConfig(shards=2))
    other = base / "other-seed"
    shards.generate_shards(other, GenerateConfig(samples=100, trajectories=4, seed=6),
                           ShardConfig(shards=2))
    return out, other


def _table(ds, name="shard-00001.parquet"):
    return pq.read_table(ds / name)


def _write(ds, table, name="shard-00001.parquet"):
    pq.write_table(table, ds / name)


def _manifest(ds):
    return json.loads((ds / MANIFEST).read_text())


def _edit_manifest(ds, fn):
    man = _manifest(ds)
    fn(man)
    (ds / MANIFEST).write_text(json.dumps(man))


def _reseal(ds):
    """Record the shards' current bytes in the manifest (damage that the checksums miss)."""
    def seal(man):
        for s in man["shards"]:
            if (ds / s["file"]).exists():
                s["sha256"], s["bytes"] = sha256(ds / s["file"]), (ds / s["file"]).stat().st_size
    _edit_manifest(ds, seal)


def _replace_column(ds, name, array):
    t = _table(ds)
    i = t.schema.get_field_index(name)
    _write(ds, t.set_column(i, pa.field(name, array.type), array))


def _other_seed(ds, other):
    shutil.copy(other / "shard-00001.parquet", ds / "shard-00001.parquet")


def _rows(ds, n):
    t = _table(ds)
    _write(ds, t.slice(0, n))


def _null_traj(ds):
    t = _table(ds)
    _replace_column(ds, "traj", pa.array([None] * t.num_rows, pa.int64()))


def _int32_q1(ds):
    _replace_column(ds, "q1", pa.array([0] * _table(ds).num_rows, pa.int32()))


def _string_t(ds):
    _replace_column(ds, "t", pa.array(["0.1"] * _table(ds).num_rows))


def _list_q2(ds):
    _replace_column(ds, "q2", pa.array([[1.0]] * _table(ds).num_rows))


def _set(key, value):
    def edit(ds):
        _edit_manifest(ds, lambda man: man.__setitem__(key, value))
    return edit


def _shard_field(key, value):
    def edit(ds):
        _edit_manifest(ds, lambda man: man["shards"][1].__setitem__(key, value))
    return edit


def _old_layout(ds):
    (ds / "shards").mkdir()
    for p in ds.glob("*.parquet"):
        p.rename(ds / "shards" / p.name)
    (ds / MANIFEST).rename(ds / "manifest.json")
    (ds / "__spinbot__").rmdir()


#: (case, damage(folder, other-seed folder), reseal the checksums after it, words of the message)
IDENTIFY_CASES = [
    ("shard of another seed", lambda d, o: _other_seed(d, o), False, "checksum"),
    ("shard of another seed, resealed", lambda d, o: _other_seed(d, o), True,
     "recorded seed, trajectories or configuration"),
    ("0-row shard", lambda d, o: _rows(d, 0), False, "checksum"),
    ("0-row shard, resealed", lambda d, o: _rows(d, 0), True, "0 rows, the manifest has 200"),
    ("half-row shard, resealed", lambda d, o: _rows(d, 100), True, "100 rows"),
    ("null trajectory", lambda d, o: _null_traj(d), False, "checksum"),
    ("null trajectory, resealed", lambda d, o: _null_traj(d), True, "null values in column traj"),
    ("int32 q1, resealed", lambda d, o: _int32_q1(d), True, "column q1 holds int32"),
    ("string t, resealed", lambda d, o: _string_t(d), True, "column t holds string"),
    ("list column, resealed", lambda d, o: _list_q2(d), True, "column q2 holds list"),
    ("extra column, resealed", lambda d, o: _write(d, _table(d).append_column("x", pa.array(
        [1.0] * 200))), True, "expected t, traj"),
    ("columns reordered, resealed", lambda d, o: _write(d, _table(d).select(
        ["traj", "t", *_table(d).column_names[2:]])), True, "expected t, traj"),
    ("not Parquet, resealed", lambda d, o: (d / "shard-00001.parquet").write_bytes(b"x" * 99),
     True, "not a readable Parquet shard"),
    ("missing shard", lambda d, o: (d / "shard-00001.parquet").unlink(), False, "missing shard"),
    ("stray Parquet file", lambda d, o: shutil.copy(d / "shard-00000.parquet", d / "x.parquet"),
     False, "x.parquet, which is not in its manifest"),
    ('"shards": "x"', lambda d, o: _set("shards", "x")(d), False, "shards must be a non-empty"),
    ("shards: []", lambda d, o: _set("shards", [])(d), False, "shards must be a non-empty"),
    ("rows a string", lambda d, o: _set("rows", "7")(d), False, "rows must be an integer"),
    ("wrong total rows", lambda d, o: _set("rows", 5)(d), False, "the shards hold 400 rows"),
    ("log_dt NaN", lambda d, o: _set("log_dt", float("nan"))(d), False, "log_dt must be"),
    ("generator not an object", lambda d, o: _set("generator", 3)(d), False, "generator must be"),
    ("incomplete", lambda d, o: _set("complete", False)(d), False, "incomplete"),
    ("file outside the folder", lambda d, o: _shard_field("file", "../x.parquet")(d), False,
     "must be file shard-00001.parquet"),
    ("seed changed", lambda d, o: _shard_field("seed", 1)(d), False, "is not shard 1's"),
    ("trajectories overlap", lambda d, o: _shard_field("trajectories", [1, 4])(d), False,
     "trajectories must be [2, hi)"),
    ("sha256 not hex", lambda d, o: _shard_field("sha256", "zz")(d), False, "64 hex digits"),
    ("manifest not JSON", lambda d, o: (d / MANIFEST).write_text("{"), False,
     "cannot read the manifest"),
    ("manifest a list", lambda d, o: (d / MANIFEST).write_text("[]"), False, "not a spinbot-shards"),
    ("older layout", lambda d, o: _old_layout(d), False, "older layout"),
]


@pytest.mark.parametrize("case,damage,reseal,words", IDENTIFY_CASES,
                         ids=[c[0] for c in IDENTIFY_CASES])
def test_damaged_folder_is_refused_before_fitting(good, tmp_path, in_process, case, damage,
                                                  reseal, words):
    out, other = good
    ds = tmp_path / "ds"
    shutil.copytree(out, ds)
    damage(ds, other)
    if reseal:
        _reseal(ds)
    before = _snapshot(ds)
    rc, stdout, err = in_process("spinbot", "identify", ds)
    assert rc == 2, (case, stdout, err)
    assert err.count("\n") == 1 and err.startswith("spinbot: error: "), err
    assert words in err, err
    assert _snapshot(ds) == before  # nothing changed, nothing deleted


def _snapshot(path):
    if not path.exists():
        return None
    return {str(p.relative_to(path)): (p.read_bytes() if p.is_file() else None)
            for p in sorted(path.rglob("*"))}


def _user_lock(d):
    d.mkdir()
    (d / ".lock").write_text("mine")


def _user_file(d):
    d.mkdir()
    (d / "notes.txt").write_text("mine")


def _dataset_there(d):
    shards.generate_shards(d, GEN, ShardConfig(shards=2))


def _copied_shard(d, good):
    def interrupted(fn, tasks):
        fn(tasks[0])
        raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        shards.generate_shards(d, GEN, ShardConfig(shards=2), mapper=interrupted)
    shutil.copy(good / "shard-00001.parquet", d / "shard-00001.parquet")


SMALL = ["--samples", "100", "--trajectories", "4", "--seed", "5"]
#: (case, prepare(folder, good folder), arguments, words of the message)
GENERATE_CASES = [
    ("too many samples", None, ["--samples", "100000000000000", "--trajectories", "2",
                                "--shards", "2"], "GiB available"),
    ("trajectories not an integer", None, ["--trajectories", "1e15"], "expected an integer"),
    ("too many shards", None, ["--trajectories", "1000000000000000", "--shard-samples",
                               "1000000"], "more than 100000"),
    ("too many trajectories", None, ["--trajectories", "1000000000000000", "--shards", "2"],
     "on disk"),
    ("unstable excitation", None, ["--fmax", "240", "--margin", "0", "--trajectories", "2",
                                   "--shards", "2"], "left its range"),
    ("more than the disk", None, ["--shards", "1000", "--samples", "5000", "--trajectories",
                                  "20000000"], "on disk"),
    ("only a user's .lock", lambda d, g: _user_lock(d), SMALL + ["--shards", "2"], ".lock"),
    ("a user's file", lambda d, g: _user_file(d), SMALL + ["--shards", "2"], "notes.txt"),
    ("a dataset already there", lambda d, g: _dataset_there(d), SMALL + ["--shards", "2"],
     "add --resume"),
    ("resume with a copied shard", _copied_shard, SMALL + ["--shards", "2", "--resume"],
     "not written by this generation"),
    ("resume of another command", lambda d, g: _dataset_there(d),
     ["--samples", "100", "--trajectories", "4", "--seed", "9", "--shards", "2", "--resume"],
     "holds a different dataset"),
]


@pytest.mark.parametrize("case,prepare,args,words", GENERATE_CASES,
                         ids=[c[0] for c in GENERATE_CASES])
def test_refused_generation_leaves_nothing(good, tmp_path, in_process, case, prepare, args,
                                           words):
    ds = tmp_path / "ds"
    if prepare is not None:
        prepare(ds, good[0])
    before = _snapshot(ds)
    rc, stdout, err = in_process("spinbot", "generate", "--out", ds, *args)
    assert rc == 2, (case, stdout, err)
    assert err.count("\n") == 1 and err.startswith("spinbot") and ": error: " in err, err
    assert words in err, err
    assert _snapshot(ds) == before  # nothing written, nothing deleted
    assert sorted(p.name for p in tmp_path.iterdir()) == (["ds"] if before is not None else [])


def test_corrected_rerun_after_a_refusal_works(tmp_path, in_process):
    ds = tmp_path / "ds"
    rc, _, err = in_process("spinbot", "generate", "--out", ds, "--fmax", "240", "--margin", "0",
                            "--trajectories", "2", "--shards", "2")
    assert rc == 2 and not ds.exists(), err
    rc, stdout, err = in_process("spinbot", "generate", "--out", ds, "--trajectories", "2",
                                 "--shards", "2")
    assert rc == 0, err
    assert "2 Parquet shards" in stdout


def test_a_killed_workers_staged_file_does_not_survive_resume(good, tmp_path):
    ds = tmp_path / "ds"

    def interrupted(fn, tasks):
        fn(tasks[0])
        staging = ds / "__spinbot__/staging"  # what a Ray worker killed mid-write leaves
        (staging / ".shard-00001.parquet.part.abc123.tmp").write_bytes(b"PAR1 half")
        raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        shards.generate_shards(ds, GEN, ShardConfig(shards=2), mapper=interrupted)
    assert list((ds / "__spinbot__/staging").iterdir())
    shards.generate_shards(ds, GEN, ShardConfig(shards=2, resume=True))
    assert sorted(str(p.relative_to(ds)) for p in ds.rglob("*")) == [
        "__spinbot__", "__spinbot__/manifest.json", "shard-00000.parquet", "shard-00001.parquet"]
    assert _snapshot(ds) == {k: v for k, v in _snapshot(good[0]).items()} | {
        "__spinbot__/manifest.json": (ds / MANIFEST).read_bytes()}


def test_stopped_before_any_shard_is_whole_leaves_nothing(tmp_path):
    ds = tmp_path / "ds"

    def stopped(fn, tasks):
        raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        shards.generate_shards(ds, GEN, ShardConfig(shards=2), mapper=stopped)
    assert not ds.exists()
    (tmp_path / "empty").mkdir()
    with pytest.raises(KeyboardInterrupt):
        shards.generate_shards(tmp_path / "empty", GEN, ShardConfig(shards=2), mapper=stopped)
    assert list((tmp_path / "empty").iterdir()) == []  # the user's folder stays, empty


def test_a_generation_in_progress_is_refused_and_untouched(good, tmp_path):
    from robokit.runfolder import exclusive_lock

    ds = tmp_path / "ds"
    (ds / "__spinbot__").mkdir(parents=True)
    shutil.copy(good[0] / "shard-00000.parquet", ds / "shard-00000.parquet")
    (ds / "__spinbot__/manifest.json").write_text("{}")
    with exclusive_lock(ds / "__spinbot__/lock", "busy", remove=False):
        before = _snapshot(ds)
        with pytest.raises(Exception, match="another generation is writing"):
            shards.generate_shards(ds, GEN, ShardConfig(shards=2, resume=True))
        assert _snapshot(ds) == before


@pytest.mark.parametrize("kwargs,words", [
    ({"shards": 0}, "shards"), ({"shards": True}, "shards"), ({"shards": 2.5}, "shards"),
    ({"shards": 100_001}, "shards"), ({"shard_samples": 0}, "shard-samples"),
    ({"shards": 2, "shard_samples": 100}, "not both"),
])
def test_shard_options_are_bounded(kwargs, words):
    from robokit.errors import InputError

    with pytest.raises(InputError, match=words):
        ShardConfig(**kwargs)


@pytest.mark.parametrize("args", [(None, ShardConfig()), (GEN, None), (GEN, {"shards": 2})])
def test_generate_shards_checks_its_arguments(tmp_path, args):
    from robokit.errors import InputError

    with pytest.raises(InputError, match="GenerateConfig and a ShardConfig"):
        shards.generate_shards(tmp_path / "ds", *args)
    assert not (tmp_path / "ds").exists()


def _paths(obj, prefix=()):
    """Every key path of a JSON object (lists by index)."""
    items = obj.items() if isinstance(obj, dict) else enumerate(obj) if isinstance(obj, list) \
        else []
    for k, v in items:
        yield (*prefix, k)
        yield from _paths(v, (*prefix, k))


def test_any_edit_of_the_manifest_is_refused_in_one_line_never_an_internal_error(good, tmp_path):
    from hypothesis import HealthCheck, given, settings
    from hypothesis import strategies as st

    from robokit.errors import InputError

    out, _ = good
    man = _manifest(out)
    paths = list(_paths(man))
    json_values = st.recursive(
        st.none() | st.booleans() | st.integers(-2**70, 2**70) | st.floats(allow_nan=False)
        | st.text(max_size=8), lambda inner: st.lists(inner, max_size=3)
        | st.dictionaries(st.text(max_size=5), inner, max_size=3), max_leaves=6)
    ds = tmp_path / "ds"
    shutil.copytree(out, ds)

    @settings(max_examples=150, deadline=None, suppress_health_check=list(HealthCheck))
    @given(st.sampled_from(paths), json_values, st.booleans())
    def edit(path, value, delete):
        edited = json.loads(json.dumps(man))
        node = edited
        for k in path[:-1]:
            node = node[k]
        if delete:
            del node[path[-1]]
        else:
            node[path[-1]] = value
        (ds / MANIFEST).write_text(json.dumps(edited))
        try:
            shards.verify(ds)
        except InputError as exc:
            assert "\n" not in str(exc)
        else:  # accepted: only edits that change nothing verify checks
            assert edited["complete"] is True

    edit()
