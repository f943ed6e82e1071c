import numpy as np
import pytest

from robokit.errors import InputError
from spinbot import dataset
from spinbot.generation import GenerateConfig, generate, generate_dataset


@pytest.mark.parametrize("ext", [".txt", ".npz", ".csv"])
def test_round_trip(tmp_path, ext):
    ds = generate_dataset(GenerateConfig(samples=120, trajectories=2, seed=5))
    path = dataset.write(tmp_path / f"d{ext}", ds)
    back = dataset.read(path)
    np.testing.assert_allclose(back.signals, ds.signals, rtol=1e-9, atol=1e-12)
    np.testing.assert_allclose(back.desired, ds.desired, rtol=1e-9, atol=1e-12)
    if ext != ".txt":
        np.testing.assert_array_equal(back.traj, ds.traj)
        np.testing.assert_allclose(back.t, ds.t, atol=1e-9)
        assert back.meta["config"]["seed"] == 5
        assert back.meta["versions"]["mujoco"]


def test_txt_is_homework_layout(tmp_path):
    ds = generate_dataset(GenerateConfig(samples=100))
    path = dataset.write(tmp_path / "d.txt", ds)
    arr = np.loadtxt(path)
    assert arr.shape == (12, 100)
    np.testing.assert_allclose(arr[9:12].T, ds.u, rtol=1e-9)


def test_chunked_write_matches(tmp_path, monkeypatch):
    cfg = GenerateConfig(samples=200, trajectories=4)
    import spinbot.generation as sim

    monkeypatch.setattr(sim, "CHUNK_SAMPLES", 200)
    for ext in (".npz", ".txt", ".csv"):
        p = dataset.write_chunks(tmp_path / f"c{ext}", cfg.total, generate(cfg), {"k": 1})
        np.testing.assert_allclose(dataset.read(p).signals, generate_dataset(cfg).signals,
                                   rtol=1e-9, atol=1e-12)


def test_failed_write_leaves_nothing(tmp_path):
    cfg = GenerateConfig(samples=50, trajectories=2)

    def broken():
        yield from generate(cfg)
        raise RuntimeError("interrupted")

    for ext in (".npz", ".csv", ".txt"):
        with pytest.raises(RuntimeError):
            dataset.write_chunks(tmp_path / f"x{ext}", 200, broken(), {})
    assert list(tmp_path.iterdir()) == []


def test_format_detected_from_content(tmp_path):
    ds = generate_dataset(GenerateConfig(samples=30))
    p = dataset.write(tmp_path / "d.npz", ds)
    renamed = tmp_path / "d.data"
    p.rename(renamed)
    assert dataset.detect_format(renamed) == ".npz"
    np.testing.assert_allclose(dataset.read(renamed).signals, ds.signals)


@pytest.mark.parametrize("content,msg", [
    ("1 2 3\n4 5 6\n", "2 rows, expected 12"),
    ("\n".join(["1 2 3"] * 11 + ["1 x 3"]) + "\n", "non-numeric"),
    ("\n".join(["1 2 3"] * 11 + ["1 nan 3"]) + "\n", "non-finite"),
    ("\n".join(["1 2"] * 12) + "\n", "at least 3"),
    ("\n".join(["1 2 3"] * 11 + ["1 2"]) + "\n", "different lengths"),
])
def test_bad_files(tmp_path, content, msg):
    p = tmp_path / "bad.txt"
    p.write_text(content)
    with pytest.raises(InputError, match=msg) as exc:
        dataset.read(p)
    assert str(p) in str(exc.value)


def test_missing_file(tmp_path):
    with pytest.raises(InputError, match="no such file"):
        dataset.read(tmp_path / "nope.txt")


def test_dataset_without_desired_round_trips(tmp_path):
    ds = generate_dataset(GenerateConfig(samples=40))
    bare = dataset.Dataset(ds.t, ds.traj, ds.q, ds.qd, ds.qdd, ds.u, ds.meta)
    for ext in (".txt", ".npz", ".csv"):
        back = dataset.read(dataset.write(tmp_path / f"b{ext}", bare))
        assert not back.has_desired
        np.testing.assert_allclose(back.signals, ds.signals, rtol=1e-9, atol=1e-12)


def _npz(path, **changes):
    ds = generate_dataset(GenerateConfig(samples=30, trajectories=2))
    cols = {c: np.asarray(v) for c, v in zip(dataset.COLUMNS, [ds.t, ds.traj, *ds.signals.T],
                                              strict=True)}
    cols["meta"] = np.array("{}")
    cols.update(changes)
    np.savez(path, **cols)
    return path


@pytest.mark.parametrize("change,msg", [
    (dict(meta=np.array(["a", "b"])), "meta must be one JSON string"),
    (dict(meta=np.array("[1, 2]")), "must be a JSON object"),
    (dict(t=np.zeros(10)), "column t has 10 rows"),
    (dict(traj=np.zeros(60) + 0.5), "whole numbers"),
    (dict(traj=np.zeros(60) + 1j), "complex"),
    (dict(q1=np.zeros((60, 2))), "shape"),
])
def test_bad_npz(tmp_path, change, msg):
    p = _npz(tmp_path / "bad.npz", **change)
    with pytest.raises(InputError, match=msg):
        dataset.read(p)


def test_csv_with_list_metadata_or_fractional_index_is_refused(tmp_path):
    ds = generate_dataset(GenerateConfig(samples=20))
    p = dataset.write(tmp_path / "d.csv", ds)
    lines = p.read_text().splitlines()
    (tmp_path / "list.csv").write_text("\n".join(["# meta: [1, 2]"] + lines[1:]) + "\n")
    with pytest.raises(InputError, match="JSON object"):
        dataset.read(tmp_path / "list.csv")
    row = lines[2].split(",")
    row[1] = "0.5"
    (tmp_path / "frac.csv").write_text("\n".join(lines[:2] + [",".join(row)] + lines[3:]) + "\n")
    with pytest.raises(InputError, match="whole numbers"):
        dataset.read(tmp_path / "frac.csv")


def test_dataset_too_big_for_the_disk_is_refused_before_work(tmp_path):
    def never():
        raise AssertionError("no chunk may be produced")
        yield

    with pytest.raises(InputError, match="PiB on disk"):
        dataset.write_chunks(tmp_path / "big.npz", 10**15, never(), {})
    assert list(tmp_path.iterdir()) == []


def _good(n=4):
    z = np.zeros((n, 3))
    return {"t": np.arange(n) * 0.002, "traj": np.zeros(n, dtype=np.int64), "q": z, "qd": z,
            "qdd": z, "u": z}


@pytest.mark.parametrize("field,value,words", [
    ("q", np.zeros((4, 2)), "q: expected shape (N, 3)"),
    ("u", np.zeros(4), "u: expected shape (N, 3)"),
    ("qd", np.zeros((5, 3)), "qd: 5 rows, the others have 4"),
    ("t", np.zeros((4, 1)), "t: expected shape (N,)"),
    ("traj", np.zeros(4), "traj: expected integers, got float64"),
    ("traj", np.zeros(3, dtype=int), "traj: 3 rows"),
    ("qdd", np.full((4, 3), "x"), "qdd: expected numbers"),
    ("q", [[1, 2, 3], [1, 2]], "q: not an array"),
    ("q", None, "q: expected numbers"),
    ("meta", "abc", "meta must be a dict"),
    ("q_des", np.zeros((4, 3)), "both q_des and qd_des"),
])
def test_a_dataset_with_wrong_shapes_or_types_is_refused_at_the_boundary(field, value, words):
    with pytest.raises(InputError, match=words.replace("(", r"\(").replace(")", r"\)")):
        dataset.Dataset(**(_good() | {field: value}))


@pytest.mark.parametrize("sig,desired,words", [
    (np.zeros(12), None, r"signals: expected an \(N, 12\) array"),
    (np.zeros((4, 11)), None, "shape \\(4, 11\\)"),
    (np.full((4, 12), "a"), None, "<U1"),
    (np.zeros((4, 12)), np.zeros((4, 3)), r"desired: expected an \(N, 6\)"),
    (np.zeros((4, 12)), np.zeros((3, 6)), "q_des: 3 rows"),
])
def test_from_signals_checks_its_arrays(sig, desired, words):
    with pytest.raises(InputError, match=words):
        dataset.Dataset.from_signals(sig, desired=desired)


def test_a_dataset_keeps_its_arrays_and_casts_integers():
    ds = dataset.Dataset(**(_good() | {"q": np.ones((4, 3), dtype=np.int32),
                                       "traj": np.zeros(4, dtype=np.int32)}))
    assert ds.q.dtype == float and ds.traj.dtype == np.int64
    arrays = _good()
    assert dataset.Dataset(**arrays).u is arrays["u"]  # no copy of float64 arrays


def _through_fifo(tmp_path, src):
    """A FIFO fed with ``src``'s bytes (what a shell's ``<(cat src)`` is): readable once."""
    import os
    import threading

    fifo = tmp_path / f"fifo{src.suffix}"
    os.mkfifo(fifo)

    def feed():
        with open(fifo, "wb") as fh:
            fh.write(src.read_bytes())

    threading.Thread(target=feed, daemon=True).start()
    return fifo


@pytest.mark.parametrize("ext", [".csv", ".txt", ".npz"])
def test_a_pipe_is_read_once(tmp_path, ext):
    ds = generate_dataset(GenerateConfig(samples=50, trajectories=2, seed=2))
    path = dataset.write(tmp_path / f"d{ext}", ds)
    back = dataset.read(_through_fifo(tmp_path, path))
    np.testing.assert_allclose(back.signals, dataset.read(path).signals)


def test_identify_reads_a_pipe_and_a_parquet_pipe(tmp_path, in_process):
    from spinbot import shards
    from spinbot.shards import ShardConfig

    ds = generate_dataset(GenerateConfig(samples=100, trajectories=2, seed=2))
    csv = dataset.write(tmp_path / "good.csv", ds)
    rc, out, err = in_process("spinbot", "identify", _through_fifo(tmp_path, csv))
    assert rc == 0, err
    assert "200 samples" in out
    folder = tmp_path / "ds"
    shards.generate_shards(folder, GenerateConfig(samples=100, trajectories=2, seed=2),
                           ShardConfig(shards=1))
    pq_path = tmp_path / "one.parquet"
    pq_path.write_bytes((folder / "shard-00000.parquet").read_bytes())
    back = dataset.read(_through_fifo(tmp_path / "ds", pq_path))
    assert len(back) == 200 and back.meta["log_dt"] == 0.002


def test_a_parquet_file_from_elsewhere_is_read_with_its_own_types(tmp_path):
    import pyarrow as pa
    import pyarrow.parquet as pq

    ds = generate_dataset(GenerateConfig(samples=50, trajectories=2, seed=2))
    cols = {"t": ds.t.astype(np.float32), "traj": ds.traj.astype(np.int32)}
    cols |= {name: ds.signals[:, k] for k, name in enumerate(dataset.SIGNALS)}
    pq.write_table(pa.table(cols), tmp_path / "mine.parquet")
    back = dataset.read(tmp_path / "mine.parquet")
    np.testing.assert_array_equal(back.signals, ds.signals)
    assert back.traj.dtype == np.int64 and not back.has_desired
    cols["q1"] = pa.array([None] * len(ds), pa.float64())
    pq.write_table(pa.table(cols), tmp_path / "nulls.parquet")
    with pytest.raises(InputError, match="null values in column q1"):
        dataset.read(tmp_path / "nulls.parquet")
    del cols["q1"]
    pq.write_table(pa.table(cols), tmp_path / "less.parquet")
    with pytest.raises(InputError, match="missing columns q1"):
        dataset.read(tmp_path / "less.parquet")
    (tmp_path / "bad.parquet").write_bytes(b"PAR1 and then nothing")
    with pytest.raises(InputError, match="not a readable Parquet file"):
        dataset.read(tmp_path / "bad.parquet")
