"""Ray plumbing shared by the sweeps and the dataset generation: a session and an ordered map.

    from robokit import cluster

    with cluster.session(address) as s:          # None: a local Ray on this machine's CPUs
        results = cluster.map_ordered(work, items, num_cpus=1, desc="trials")

* :func:`session` starts a local Ray (``address=None`` and no ``RAY_ADDRESS`` in the
  environment) or joins a running cluster (``"auto"``, ``"HOST:PORT"``, ``"ray://HOST:PORT"``,
  or ``RAY_ADDRESS``). Ray's token authentication stays as Ray sets it (on by default for local
  clusters since Ray 2.59: ``ray.init`` generates a token); nothing here turns it off. Ray's
  own log lines stay off the terminal. A session opened while Ray already runs in this process
  reuses that one (its address wins over ``address``) and leaves it running, so library code
  can open a session whatever its caller did.
* :func:`map_ordered` runs ``fn(item)`` as one Ray task per item and returns the results in
  the items' order, whatever the order of completion. A task that raises or whose worker dies
  is retried by Ray ``max_retries`` times (3 by default: 4 attempts in all); an item that still
  fails raises :class:`TaskFailed`, naming it, after every other item has finished; the
  finished results stay available on the exception.

Tasks must be coarse (a trial of a sweep, a shard of a dataset): on a 2-core machine
``ray.init`` takes about 5 s and 1,000 trivial tasks about 1.3 s. What runs on a worker is the
package installed there (the same virtual environment on a local Ray), not the working tree.

Without Ray installed every entry point raises :class:`robokit.errors.InputError` saying
``pip install hw5-robot-learning[cluster]``.
"""

from __future__ import annotations

import contextlib
import inspect
import logging
import os
import socket
import time
from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass
from typing import Any

from robokit.errors import InputError

INSTALL = "pip install hw5-robot-learning[cluster]"
#: how many times Ray re-runs a failed task by default (so 4 attempts in all)
MAX_RETRIES = 3


def require_ray():
    """The ``ray`` module, or one line saying how to install it."""
    try:
        import ray
    except ImportError:
        raise InputError(f"Ray is not installed; the --ray options need it: {INSTALL}") from None
    return ray


@dataclass(frozen=True)
class Session:
    """What :func:`session` connected to."""

    address: str  # the cluster's GCS address
    cpus: float  # CPUs in the whole cluster
    nodes: int  # alive nodes
    local: bool  # True: this session started the Ray instance (and stops it at the end)
    startup_s: float  # seconds ray.init took (0 when a running session was reused)


def _resolve(address: str | None) -> str | None:
    if address is not None:
        address = address.strip()
        if not address:
            raise InputError("--ray ADDRESS: empty address; give 'auto', HOST:PORT or "
                             "ray://HOST:PORT, or no value for a local Ray")
        return address
    env = os.environ.get("RAY_ADDRESS", "").strip()
    return env or None


def _probe(address: str, timeout: float = 5.0) -> None:
    """Fail in one line if HOST:PORT does not answer (Ray itself retries for many minutes)."""
    if address == "auto" or address.startswith("local"):
        return
    hostport = address.split("://", 1)[-1]
    host, sep, port = hostport.rpartition(":")
    if not sep or not port.isdigit():
        raise InputError(f"--ray {address!r}: expected 'auto', HOST:PORT or ray://HOST:PORT")
    try:
        with socket.create_connection((host.strip("[]"), int(port)), timeout=timeout):
            pass
    except OSError as exc:
        raise InputError(f"cannot reach the Ray cluster at {address!r} ({exc.strerror or exc}); "
                         "is `ray start --head` running there, and is the port open to this "
                         "machine?") from None


@contextlib.contextmanager
def session(address: str | None = None, *, num_cpus: int | None = None,
            warm: Callable[[int], Any] | None = None) -> Iterator[Session]:
    """A Ray session for the block: local (``address`` None and no ``RAY_ADDRESS``) with
    ``num_cpus`` CPUs (default: this machine's), or joined to the cluster at ``address``.

    ``warm``: run ``warm(i)`` once per CPU of the cluster as one-CPU tasks before the block
    (e.g. import MuJoCo and compile a model in every worker process); its time is part of
    ``startup_s``, so the work in the block is timed without the workers' start-up."""
    ray = require_ray()
    if num_cpus is not None and (not isinstance(num_cpus, int) or num_cpus < 1):
        raise InputError(f"num_cpus must be an integer >= 1, got {num_cpus!r}")
    if ray.is_initialized():
        t0 = time.perf_counter()
        if warm is not None:
            cpus = int(ray.cluster_resources().get("CPU", 1))
            map_ordered(warm, range(max(cpus, 1)), progress=False, max_retries=0,
                        name=lambda i: f"warm-up task {i}")
        yield _describe(ray, local=False, startup_s=time.perf_counter() - t0)
        return
    target = _resolve(address)
    kwargs: dict[str, Any] = {"logging_level": logging.ERROR, "log_to_driver": False,
                              "include_dashboard": False}
    t0 = time.perf_counter()
    try:
        if target is None:
            ray.init(num_cpus=num_cpus or os.cpu_count() or 1, **kwargs)
        else:
            if num_cpus is not None:
                raise InputError("num_cpus is for a local Ray; a cluster has the CPUs its nodes "
                                 "were started with")
            kwargs.pop("include_dashboard")  # the cluster's head decides
            _probe(target)
            ray.init(address=target, **kwargs)
    except InputError:
        raise
    except (ConnectionError, TimeoutError, RuntimeError, ValueError) as exc:
        with contextlib.suppress(Exception):
            ray.shutdown()
        where = "a local Ray" if target is None else f"the Ray cluster at {target!r}"
        hint = ("" if target is None else "; start one with `ray start --head` (and `ray start "
                "--address=HEAD:6379` on the other nodes), or give --ray no value for a local Ray")
        raise InputError(f"cannot start or join {where}: {' '.join(str(exc).split())[:300]}"
                         f"{hint}") from exc
    try:
        if warm is not None:
            cpus = int(ray.cluster_resources().get("CPU", 1))
            map_ordered(warm, range(max(cpus, 1)), progress=False, max_retries=0,
                        name=lambda i: f"warm-up task {i}")
        yield _describe(ray, local=target is None, startup_s=time.perf_counter() - t0)
    finally:
        ray.shutdown()


def _describe(ray, *, local: bool, startup_s: float) -> Session:
    ctx = ray.get_runtime_context()
    try:
        address = ctx.gcs_address
    except AttributeError:  # pragma: no cover - older Ray
        address = ""
    nodes = [n for n in ray.nodes() if n.get("Alive")]
    return Session(address=str(address), cpus=float(ray.cluster_resources().get("CPU", 0.0)),
                   nodes=len(nodes), local=local, startup_s=startup_s)


class TaskFailed(InputError):
    """Some items of :func:`map_ordered` failed after every retry.

    Attributes: ``failed`` (index, item name, error text) per failed item; ``results`` the
    results in item order, ``None`` where the item failed."""

    def __init__(self, message: str, failed: list[tuple[int, str, str]], results: list):
        super().__init__(message)
        self.failed = failed
        self.results = results


def map_ordered(fn: Callable[[Any], Any], items: Sequence[Any], *, num_cpus: float = 1,
                max_retries: int = MAX_RETRIES, desc: str | None = None,
                progress: bool | None = None, name: Callable[[Any], str] = repr) -> list:
    """``[fn(item) for item in items]`` as Ray tasks in the current session, in item order.

    ``num_cpus``: CPUs reserved per task (give the task that many threads). ``max_retries``:
    how many times Ray re-runs a task that raised or whose worker died. ``desc``: the progress
    bar's label (the bar shows on a terminal, or as ``progress`` says). ``name``: how an item
    is named in the error message."""
    ray = require_ray()
    if not ray.is_initialized():
        raise InputError("map_ordered needs a Ray session: use it inside robokit.cluster.session()")
    if not (isinstance(max_retries, int) and max_retries >= 0):
        raise InputError(f"max_retries must be an integer >= 0, got {max_retries!r}")
    if not num_cpus > 0:
        raise InputError(f"num_cpus must be > 0, got {num_cpus!r}")
    items = list(items)
    if not inspect.isfunction(fn):  # a partial or another callable: ray.remote wants a function
        def call(item, fn=fn):
            return fn(item)
        fn = call
    remote = ray.remote(num_cpus=num_cpus, max_retries=max_retries, retry_exceptions=True)(fn)
    refs = [remote.remote(item) for item in items]
    index = {ref: i for i, ref in enumerate(refs)}
    results: list = [None] * len(items)
    failed: list[tuple[int, str, str]] = []
    from robokit.cli import progress_enabled

    bar = None
    if progress_enabled(progress) and items:
        from tqdm import tqdm

        bar = tqdm(total=len(items), unit="task", desc=desc or "tasks")
    pending = list(refs)
    try:
        while pending:
            done, pending = ray.wait(pending, num_returns=1)
            for ref in done:
                i = index[ref]
                try:
                    results[i] = ray.get(ref)
                except Exception as exc:  # noqa: BLE001 - a task's error, reported per item
                    cause = getattr(exc, "cause", None) or exc
                    text = " ".join(f"{type(cause).__name__}: {cause}".split())
                    failed.append((i, name(items[i]), text[:300]))
                if bar is not None:
                    bar.update(1)
    except BaseException:
        for ref in pending:
            with contextlib.suppress(Exception):
                ray.cancel(ref, force=True)
        raise
    finally:
        if bar is not None:
            bar.close()
    if failed:
        failed.sort()
        first = failed[0]
        more = f" (and {len(failed) - 1} more)" if len(failed) > 1 else ""
        raise TaskFailed(f"{first[1]} failed after {max_retries + 1} attempts: {first[2]}{more}; "
                         f"{len(items) - len(failed)} of {len(items)} finished", failed, results)
    return results


#: ``--ray`` absent: run on this machine without Ray
NO_RAY = False


def add_option(parser, what: str = "one task per trial") -> None:
    """``--ray [ADDRESS]`` on a command: absent -> ``False`` (no Ray); no value -> ``None``
    (a local Ray on this machine's CPUs, or ``RAY_ADDRESS``); a value -> that cluster."""
    parser.add_argument(
        "--ray", nargs="?", const=None, default=NO_RAY, metavar="ADDRESS",
        help=f"run on Ray ({what}): no value starts a local Ray on this machine's CPUs "
             "(or joins RAY_ADDRESS if set); 'auto' or HOST:PORT joins a running cluster; "
             f"results are the same bit for bit; a failed task is retried {MAX_RETRIES} times "
             f"(default: no Ray; needs {INSTALL})")
