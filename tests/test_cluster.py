"""robokit.cluster: one Backend (here or Ray), ordered results, retries, failures, the
--ray option, addresses checked before Ray starts."""

import argparse
import contextlib
import os
import socket
import subprocess
import sys
import threading
import time

import pytest

from robokit import cluster
from robokit.cluster import LOCAL, Backend
from robokit.errors import ClusterError, InputError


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
    assert isinstance(err, ClusterError) and not isinstance(err, InputError)
    assert err.exit_status == 4
    assert "item b failed after 2 attempts" in str(err) and "no good" in str(err)
    assert "2 of 3 finished" in str(err)
    assert err.partial == ("A", None, "C") == err.results and [f[0] for f in err.failed] == [1]
    with pytest.raises(AttributeError):
        err.partial = ()  # the finished results are frozen


def test_backend_map_is_the_same_here_and_on_ray(ray_session):
    def square(x):
        time.sleep(0.02 * (3 - x))
        return x * x

    here = LOCAL.map(square, range(4), progress=False)
    on_ray = Backend(ray=True).map(square, range(4), num_cpus=0.5, progress=False)
    assert here == on_ray == [0, 1, 4, 9]
    with Backend(ray=True).session() as s:  # a session held across maps reuses the running one
        assert s.address == ray_session.address
    # per-task resources are checked and passed to Ray (num_cpus=0.5 above ran)
    with pytest.raises(InputError, match="num_gpus"):
        Backend(ray=True).map(abs, [1], num_gpus=-1)


def test_backend_map_here_runs_in_order_and_propagates_errors():
    seen = []
    assert LOCAL.map(lambda x: seen.append(x) or -x, [3, 1, 2], num_gpus=1) == [-3, -1, -2]
    assert seen == [3, 1, 2]
    with pytest.raises(ZeroDivisionError):
        LOCAL.map(lambda x: 1 / x, [1, 0])
    with pytest.raises(InputError, match="num_cpus"):
        LOCAL.map(abs, [1], num_cpus=0)
    assert LOCAL.mapper()(abs, [-1, -2]) == [1, 2]
    with LOCAL.session() as s:
        assert s is None


def test_backend_of_every_spelling():
    assert Backend.of(False) == LOCAL and not LOCAL.ray and str(LOCAL) == "local"
    assert Backend.of(True) == Backend.of(None) == Backend(ray=True)
    assert Backend.of(" 10.0.0.1:6379 ") == Backend(ray=True, address="10.0.0.1:6379")
    assert Backend.of(Backend(ray=True)) == Backend(ray=True)
    with pytest.raises(InputError, match="expected a Backend"):
        Backend.of(3)
    with pytest.raises(InputError, match="runs on Ray"):
        Backend(address="auto")


@pytest.mark.parametrize("argv, expected", [
    ([], LOCAL), (["--ray"], Backend(ray=True)), (["--ray", "auto"], Backend(ray=True, address="auto")),
    (["--ray", "ray://h:10001"], Backend(ray=True, address="ray://h:10001")),
    (["--ray=10.1.2.3:6379"], Backend(ray=True, address="10.1.2.3:6379")),
])
def test_the_ray_option_gives_a_backend(argv, expected):
    p = argparse.ArgumentParser()
    cluster.add_option(p)
    assert p.parse_args(argv).ray == expected


@pytest.mark.parametrize("bad", ["nohost", "h:0", "h:99999", ":6379", "h:port", " "])
def test_a_malformed_address_is_refused_as_the_arguments_are_parsed(bad, capsys):
    from robokit.cli import Parser

    p = Parser(prog="tool")
    cluster.add_option(p)
    with pytest.raises(SystemExit) as info:
        p.parse_args(["--ray", bad])
    err = capsys.readouterr().err
    assert info.value.code == 2 and len(err.strip().splitlines()) == 1
    assert "--ray" in err and ("expected 'auto'" in err or "empty address" in err)


def test_a_port_that_is_not_ray_fails_fast():
    """Something listens but speaks no gRPC: one line within seconds, before Ray starts."""
    srv = socket.socket()
    srv.bind(("127.0.0.1", 0))
    srv.listen()
    port = srv.getsockname()[1]

    def answer():  # an HTTP/1 server: reads and answers nonsense
        with contextlib.suppress(OSError):
            conn, _ = srv.accept()
            conn.recv(100)
            conn.sendall(b"HTTP/1.1 400 Bad Request\r\n\r\n")
            conn.close()

    threading.Thread(target=answer, daemon=True).start()
    t0 = time.monotonic()
    with pytest.raises(InputError, match="is not a Ray cluster"):
        cluster._probe(f"127.0.0.1:{port}")
    assert time.monotonic() - t0 < 5
    srv.close()


def test_ray_s_gcs_speaks_grpc(ray_session):
    cluster._probe(ray_session.address)  # the real thing passes the probe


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
    r = _python(code.replace("ADDR", "None"), RAY_ADDRESS="nohost")
    assert "RAY_ADDRESS 'nohost': expected 'auto', HOST:PORT" in r.stdout
    assert "expected 'auto', HOST:PORT" in r.stdout


_INIT_CHILD = """
import os, signal, sys
import ray
from robokit import cluster, signals
signals.install()
log = []

def init(**kwargs):  # Ray's: its own SIGTERM handler first, then seconds of start-up
    ray._private.utils.set_sigterm_handler(lambda s, f: sys.exit(s))
    os.kill(os.getpid(), signal.SIG{name})  # midway through the start-up
    log.append("init finished")

ray.init = init
ray.is_initialized = lambda: False
ray.shutdown = lambda: log.append("shutdown")
try:
    with cluster.session(num_cpus=1):
        log.append("in the session")
except (KeyboardInterrupt, signals.Terminated) as exc:
    log.append(type(exc).__name__)
print(",".join(log))
"""


@pytest.mark.parametrize("name,raised", [("INT", "KeyboardInterrupt"), ("TERM", "Terminated")])
def test_a_signal_during_ray_init_waits_for_it_then_shuts_the_session_down(name, raised):
    """Interrupted midway, ray.init leaves a half-made C++ core worker that crashed the exit
    (SIGSEGV after the one line). The signal waits for init to finish, Ray's own SIGTERM handler
    (sys.exit wherever init is) stays out, and the session is shut down before it propagates."""
    r = subprocess.run([sys.executable, "-c", _INIT_CHILD.replace("{name}", name)],
                       capture_output=True, text=True, timeout=120)
    assert r.returncode == 0, r.stderr
    assert r.stdout.strip() == f"init finished,shutdown,{raised}", r.stdout
