"""robokit.cluster: one local Ray per test session, ordered results, retries, failures."""

import os
import subprocess
import sys
import time

import pytest

from robokit import cluster
from robokit.errors import InputError


def test_session_reuses_a_running_one(ray_session):
    assert ray_session.cpus >= 2 and ray_session.nodes >= 1 and ray_session.address
    with cluster.session() as inner:
        assert not inner.local and inner.address == ray_session.address
    import ray

    assert ray.is_initialized()  # the inner session left the outer one running


def test_results_come_back_in_item_order(ray_session):
    def slow_square(x):
        time.sleep(0.05 * (4 - x))  # later items finish first
        return x * x

    assert cluster.map_ordered(slow_square, range(5), progress=False) == [0, 1, 4, 9, 16]
    assert cluster.map_ordered(slow_square, [], progress=False) == []


def test_a_failed_task_is_retried(ray_session, tmp_path):
    def flaky(i, root=str(tmp_path)):
        attempts = os.path.join(root, f"attempts-{i}")
        with open(attempts, "a") as fh:
            fh.write("x")
        if i == 2 and os.path.getsize(attempts) == 1:
            raise RuntimeError("injected failure on the first attempt")
        return i

    assert cluster.map_ordered(flaky, range(4), progress=False) == [0, 1, 2, 3]
    assert (tmp_path / "attempts-2").read_text() == "xx"  # failed once, retried once
    assert (tmp_path / "attempts-0").read_text() == "x"


def test_a_killed_worker_is_retried(ray_session, tmp_path):
    def dies_once(i, root=str(tmp_path)):
        marker = os.path.join(root, f"died-{i}")
        if i == 1 and not os.path.exists(marker):
            open(marker, "w").close()
            os._exit(1)  # the worker process dies, as if killed
        return -i

    assert cluster.map_ordered(dies_once, range(3), progress=False) == [0, -1, -2]


def test_a_task_that_keeps_failing_is_named_and_the_others_kept(ray_session):
    def bad_item(x):
        if x == "b":
            raise ValueError("no good")
        return x.upper()

    with pytest.raises(cluster.TaskFailed) as info:
        cluster.map_ordered(bad_item, ["a", "b", "c"], max_retries=1, progress=False,
                            name=lambda x: f"item {x}")
    err = info.value
    assert isinstance(err, InputError)
    assert "item b failed after 2 attempts" in str(err) and "no good" in str(err)
    assert "2 of 3 finished" in str(err)
    assert err.results == ["A", None, "C"] and [f[0] for f in err.failed] == [1]


def test_bad_arguments(ray_session):
    with pytest.raises(InputError, match="max_retries"):
        cluster.map_ordered(abs, [1], max_retries=-1)
    with pytest.raises(InputError, match="num_cpus"):
        cluster.map_ordered(abs, [1], num_cpus=0)


def _python(code: str, **env) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                          timeout=120, env={**os.environ, **env})


def test_without_ray_the_message_says_what_to_install():
    r = _python("import sys; sys.modules['ray'] = None\n"
                "from robokit import cluster\n"
                "try:\n    cluster.require_ray()\nexcept Exception as e:\n    print(e)")
    assert "pip install hw5-robot-learning[cluster]" in r.stdout


def test_an_unreachable_cluster_is_one_line_not_a_hang():
    code = ("from robokit import cluster\n"
            "try:\n    cluster.session(ADDR).__enter__()\nexcept Exception as e:\n"
            "    print(type(e).__name__, e)")
    r = _python(code.replace("ADDR", "'127.0.0.1:1'"))
    assert r.stdout.startswith("InputError cannot reach the Ray cluster at '127.0.0.1:1'")
    r = _python(code.replace("ADDR", "None"), RAY_ADDRESS="127.0.0.1:1")  # honoured
    assert r.stdout.startswith("InputError cannot reach the Ray cluster at '127.0.0.1:1'")
    r = _python(code.replace("ADDR", "'nohost'"))
    assert "expected 'auto', HOST:PORT" in r.stdout
