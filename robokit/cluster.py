"""Where work runs: one :class:`Backend`, here or on Ray, with an ordered ``map``.

How a command uses it (one convention for every ``--ray`` option)::

    from robokit import cluster

    cluster.add_option(parser, "one task per trial")   # --ray [ADDRESS]
    ...
    backend = args.ray                  # a Backend: absent -> here, bare -> a local Ray or
                                        # RAY_ADDRESS, a value -> the cluster at that address
    with backend.session():             # optional: hold one Ray session for several maps
        results = backend.map(work, items, num_cpus=1, desc="trials")

How library code takes one: a ``backend`` argument that accepts a :class:`Backend` (or the
older spellings, through :meth:`Backend.of`: ``False`` here; ``True`` / ``None`` a local Ray or
``RAY_ADDRESS``; a string an address)::

    def sweep(configs, *, backend=cluster.LOCAL):
        backend = cluster.Backend.of(backend)
        return backend.map(run_one, configs, num_cpus=1, name=lambda c: c.name)

* :meth:`Backend.map` is ``[fn(item) for item in items]``, in the items' order whatever the
  order of completion. Here it runs one item after the other in this process (a held Ctrl-C is
  raised between items); on Ray it runs one task per item with the resources asked for
  (``num_cpus``, ``num_gpus``, ``memory``, custom ``resources``), opening a session for the call
  if none is open. ``backend.map`` has the shape of the ``mapper(fn, items)`` that
  ``spinbot.shards`` takes (``backend.mapper(...)`` binds the options).
* :func:`session` (and :meth:`Backend.session`) starts a local Ray (no address and no
  ``RAY_ADDRESS`` in the environment) or joins a running cluster (``"auto"``,
  ``"HOST:PORT"``, ``"ray://HOST:PORT"``, or ``RAY_ADDRESS``). What can be checked before Ray
  starts is checked first: the address's form, that it answers, and that it speaks gRPC (a
  port that is not Ray fails in one line within seconds instead of Ray's 90 s of retries).
  Ray's token authentication stays as Ray sets it. Ray's own log lines and its signal
  handlers stay off the terminal: after ``ray.init`` SIGINT / SIGTERM are this project's
  again (130 / 143 and one line). A session opened while Ray already runs in this process
  reuses that one (its address wins) and leaves it running.
* A task that raises or whose worker dies is retried by Ray ``max_retries`` times (3 by
  default: 4 attempts in all); an item that still fails raises :class:`TaskFailed` (a
  :class:`robokit.errors.ClusterError`, exit status 4), naming it, after every other item has
  finished; the finished results travel on it as the frozen tuple ``partial``.

Tasks must be coarse (a trial of a sweep, a shard of a dataset): on a 2-core machine
``ray.init`` takes about 5 s and 1,000 trivial tasks about 1.3 s. What runs on a worker is the
package installed there (the same virtual environment on a local Ray), not the working tree.

Without Ray installed, Ray entry points raise :class:`robokit.errors.InputError` saying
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
from dataclasses import dataclass, field
from typing import Any

from robokit import signals
from robokit.errors import ClusterError, InputError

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
        address = check_address(address)
        return address
    env = os.environ.get("RAY_ADDRESS", "").strip()
    return check_address(env, what="RAY_ADDRESS") if env else None


def check_address(address: str, what: str = "--ray ADDRESS") -> str:
    """``address`` stripped, if it has the form of a Ray address ('auto', 'local', HOST:PORT,
    ray://HOST:PORT); one line otherwise. Nothing is contacted."""
    address = address.strip()
    if not address:
        raise InputError(f"{what}: empty address; give 'auto', HOST:PORT or ray://HOST:PORT, "
                         "or no value for a local Ray")
    if address in ("auto", "local"):
        return address
    hostport = address.split("://", 1)[-1]
    host, sep, port = hostport.rpartition(":")
    if not sep or not host or not port.isdigit() or not 0 < int(port) < 65536:
        raise InputError(f"{what} {address!r}: expected 'auto', HOST:PORT or ray://HOST:PORT")
    return address


#: the HTTP/2 client preface and an empty SETTINGS frame: a gRPC server (Ray's GCS and the Ray
#: Client server) answers with its own SETTINGS frame
_H2_PREFACE = b"PRI * HTTP/2.0\r\n\r\nSM\r\n\r\n" + b"\x00\x00\x00\x04\x00\x00\x00\x00\x00"


def _probe(address: str, timeout: float = 5.0) -> None:
    """Fail in one line if HOST:PORT does not answer, or answers but is not a gRPC server
    (Ray itself retries for 90 s, printing its C++ log)."""
    if address in ("auto", "local"):
        return
    host, _, port = address.split("://", 1)[-1].rpartition(":")
    try:
        sock = socket.create_connection((host.strip("[]"), int(port)), timeout=timeout)
    except OSError as exc:
        raise InputError(f"cannot reach the Ray cluster at {address!r} ({exc.strerror or exc}); "
                         "is `ray start --head` running there, and is the port open to this "
                         "machine?") from None
    head = b""
    with sock, contextlib.suppress(OSError):  # a timeout or a reset: not a gRPC server
        sock.sendall(_H2_PREFACE)
        while len(head) < 9:
            chunk = sock.recv(9 - len(head))
            if not chunk:
                break
            head += chunk
    if len(head) < 9 or head[3] != 0x04:  # not an HTTP/2 SETTINGS frame
        raise InputError(f"{address!r} answers but is not a Ray cluster (no gRPC server on that "
                         "port); give the head's GCS port (6379 by default) or ray://HOST:10001")


@contextlib.contextmanager
def session(address: str | None = None, *, num_cpus: int | None = None,
            warm: Callable[[int], Any] | None = None) -> Iterator[Session]:
    """A Ray session for the block: local (``address`` None and no ``RAY_ADDRESS``) with
    ``num_cpus`` CPUs (default: this machine's), or joined to the cluster at ``address``.

    ``warm``: run ``warm(i)`` once per CPU of the cluster as one-CPU tasks before the block
    (e.g. import MuJoCo and compile a model in every worker process); its time is part of
    ``startup_s``, so the work in the block is timed without the workers' start-up."""
    if num_cpus is not None and (isinstance(num_cpus, bool) or not isinstance(num_cpus, int)
                                 or num_cpus < 1):
        raise InputError(f"num_cpus must be an integer >= 1, got {num_cpus!r}")
    # Ray's C++ core installs a failure signal handler that prints a stack dump on SIGTERM and
    # aborts (status 134); this project's handlers answer signals (read when Ray is imported)
    os.environ.setdefault("RAY_DISABLE_FAILURE_SIGNAL_HANDLER", "1")
    ray = require_ray()
    if ray.is_initialized():
        t0 = time.perf_counter()
        _warm_up(warm)
        yield _describe(ray, local=False, startup_s=time.perf_counter() - t0)
        return
    target = _resolve(address)
    if target is not None and num_cpus is not None:
        raise InputError("num_cpus is for a local Ray; a cluster has the CPUs its nodes "
                         "were started with")
    kwargs: dict[str, Any] = {"logging_level": logging.ERROR, "log_to_driver": False}
    if target is None:
        kwargs.update(num_cpus=num_cpus or os.cpu_count() or 1, include_dashboard=False)
    else:
        _probe(target)  # before Ray starts: one line within seconds
        kwargs["address"] = target
    t0 = time.perf_counter()
    try:
        _init(ray, **kwargs)
    except (ConnectionError, TimeoutError, RuntimeError, ValueError) as exc:
        with contextlib.suppress(Exception):
            ray.shutdown()
        where = "a local Ray" if target is None else f"the Ray cluster at {target!r}"
        hint = ("" if target is None else "; start one with `ray start --head` (and `ray start "
                "--address=HEAD:6379` on the other nodes), or give --ray no value for a local Ray")
        raise ClusterError(f"cannot start or join {where}: {' '.join(str(exc).split())[:300]}"
                           f"{hint}") from exc
    except BaseException:
        with contextlib.suppress(Exception):
            ray.shutdown()
        raise
    try:
        _warm_up(warm)
        yield _describe(ray, local=target is None, startup_s=time.perf_counter() - t0)
    finally:
        with signals.held(raise_at_end=False):  # the shutdown finishes, then a signal counts
            ray.shutdown()


def _init(ray, **kwargs) -> None:
    """``ray.init`` with SIGINT / SIGTERM held until it returns (a signal then counts, and the
    caller shuts the whole session down). Interrupted midway, Ray leaves its driver's C++ core
    worker half made, and the interpreter's exit crashes in it (SIGSEGV in
    ``CoreWorker::RecordMetrics`` after the one line: measured, 6 of 20 SIGINTs during a start-up
    slowed by two busy cores). Ray's own SIGTERM handler (``sys.exit`` wherever init is) is kept
    out for the call, so both signals wait; Ctrl-C waits for the start-up (seconds)."""
    utils = getattr(getattr(ray, "_private", None), "utils", None)
    setter = getattr(utils, "set_sigterm_handler", None)
    if setter is not None:
        utils.set_sigterm_handler = lambda handler: None  # this project's handler stays
    try:
        with signals.held():
            signals.restore_after(ray.init, **kwargs)
    finally:
        if setter is not None:
            utils.set_sigterm_handler = setter


def _warm_up(warm: Callable[[int], Any] | None) -> None:
    if warm is None:
        return
    import ray

    cpus = int(ray.cluster_resources().get("CPU", 1))
    map_ordered(warm, range(max(cpus, 1)), progress=False, max_retries=0,
                name=lambda i: f"warm-up task {i}")


def _describe(ray, *, local: bool, startup_s: float) -> Session:
    ctx = ray.get_runtime_context()
    try:
        address = ctx.gcs_address
    except AttributeError:  # pragma: no cover - older Ray
        address = ""
    nodes = [n for n in ray.nodes() if n.get("Alive")]
    return Session(address=str(address), cpus=float(ray.cluster_resources().get("CPU", 0.0)),
                   nodes=len(nodes), local=local, startup_s=startup_s)


class TaskFailed(ClusterError):
    """Some items of :func:`map_ordered` failed after every retry (exit status 4).

    Attributes: ``failed`` a tuple of (index, item name, error text) per failed item;
    ``partial`` (also ``results``) the results in item order, ``None`` where the item failed:
    frozen tuples."""

    def __init__(self, message: str, failed: Sequence[tuple[int, str, str]],
                 results: Sequence[Any]):
        super().__init__(message, partial=tuple(results))
        self._failed = tuple(tuple(f) for f in failed)

    @property
    def failed(self) -> tuple[tuple[int, str, str], ...]:
        return self._failed

    @property
    def results(self) -> tuple:
        return self.partial

    def __reduce__(self):
        return (type(self), (str(self), self._failed, self.partial))


def _options(num_cpus: float, num_gpus: float, memory: int | None,
             resources: dict[str, float] | None) -> dict[str, Any]:
    """Ray's per-task resource options, checked."""
    if not (isinstance(num_cpus, (int, float)) and num_cpus > 0):
        raise InputError(f"num_cpus must be > 0, got {num_cpus!r}")
    if not (isinstance(num_gpus, (int, float)) and num_gpus >= 0):
        raise InputError(f"num_gpus must be >= 0, got {num_gpus!r}")
    out: dict[str, Any] = {"num_cpus": num_cpus}
    if num_gpus:
        out["num_gpus"] = num_gpus
    if memory is not None:
        if not (isinstance(memory, int) and memory > 0):
            raise InputError(f"memory must be a number of bytes > 0, got {memory!r}")
        out["memory"] = memory
    if resources:
        out["resources"] = dict(resources)
    return out


def map_ordered(fn: Callable[[Any], Any], items: Sequence[Any], *, num_cpus: float = 1,
                num_gpus: float = 0, memory: int | None = None,
                resources: dict[str, float] | None = None,
                max_retries: int = MAX_RETRIES, desc: str | None = None,
                progress: bool | None = None, name: Callable[[Any], str] = repr) -> list:
    """``[fn(item) for item in items]`` as Ray tasks in the current session, in item order.

    ``num_cpus``, ``num_gpus``, ``memory`` (bytes), ``resources`` (custom): what each task
    reserves (give the task that many threads). ``max_retries``: how many times Ray re-runs a
    task that raised or whose worker died. ``desc``: the progress bar's label (the bar shows
    on a terminal, or as ``progress`` says). ``name``: how an item is named in the error."""
    ray = require_ray()
    if not ray.is_initialized():
        raise InputError("map_ordered needs a Ray session: use it inside robokit.cluster.session()")
    if isinstance(max_retries, bool) or not (isinstance(max_retries, int) and max_retries >= 0):
        raise InputError(f"max_retries must be an integer >= 0, got {max_retries!r}")
    opts = _options(num_cpus, num_gpus, memory, resources)
    items = list(items)
    if not inspect.isfunction(fn):  # a partial or another callable: ray.remote wants a function
        def call(item, fn=fn):
            return fn(item)
        fn = call
    remote = ray.remote(max_retries=max_retries, retry_exceptions=True, **opts)(fn)
    refs = [remote.remote(item) for item in items]
    index = {ref: i for i, ref in enumerate(refs)}
    results: list = [None] * len(items)
    failed: list[tuple[int, str, str]] = []
    bar = _bar(len(items), desc, progress)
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
        with signals.held(raise_at_end=False):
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


def _bar(total: int, desc: str | None, progress: bool | None):
    from robokit.cli import progress_enabled

    if not (progress_enabled(progress) and total):
        return None
    from tqdm import tqdm

    return tqdm(total=total, unit="task", desc=desc or "tasks")


@dataclass(frozen=True)
class Backend:
    """Where :meth:`map` runs: here (``ray=False``, the default) or on Ray (``ray=True``) at
    ``address`` (None: a local Ray on this machine's CPUs, or ``RAY_ADDRESS`` when set)."""

    ray: bool = False
    address: str | None = None
    #: CPUs of a local Ray (None: this machine's)
    num_cpus: int | None = field(default=None, compare=False)

    def __post_init__(self):
        if self.address is not None:
            if not self.ray:
                raise InputError("a Backend with an address runs on Ray: Backend(ray=True, ...)")
            object.__setattr__(self, "address", check_address(self.address))

    @classmethod
    def of(cls, value: Backend | bool | str | None) -> Backend:
        """A Backend from any spelling callers use: a Backend; ``False`` here; ``True`` or
        ``None`` a local Ray (or ``RAY_ADDRESS``); a string the cluster at that address."""
        if isinstance(value, Backend):
            return value
        if value is False:
            return cls()
        if value is True or value is None:
            return cls(ray=True)
        if isinstance(value, str):
            return cls(ray=True, address=value)
        raise InputError(f"expected a Backend, False, True, None or a Ray address, got {value!r}")

    def __str__(self) -> str:
        if not self.ray:
            return "local"
        return f"ray at {self.address}" if self.address else "ray (local or RAY_ADDRESS)"

    @contextlib.contextmanager
    def session(self, *, warm: Callable[[int], Any] | None = None) -> Iterator[Session | None]:
        """Hold one Ray session for the block (yields its :class:`Session`); here: None."""
        if not self.ray:
            yield None
            return
        with session(self.address, num_cpus=self.num_cpus if self.address is None else None,
                     warm=warm) as s:
            yield s

    def map(self, fn: Callable[[Any], Any], items: Sequence[Any], *, num_cpus: float = 1,
            num_gpus: float = 0, memory: int | None = None,
            resources: dict[str, float] | None = None, max_retries: int = MAX_RETRIES,
            desc: str | None = None, progress: bool | None = None,
            name: Callable[[Any], str] = repr) -> list:
        """``[fn(item) for item in items]`` in the items' order: here one after the other (the
        resources are Ray's and ignored; an item's error propagates as raised), or as Ray
        tasks (see :func:`map_ordered`; a session is opened for the call if none is)."""
        if not self.ray:
            _options(num_cpus, num_gpus, memory, resources)  # the same arguments are valid
            items = list(items)
            bar = _bar(len(items), desc, progress)
            out = []
            try:
                for item in items:
                    signals.check()
                    out.append(fn(item))
                    if bar is not None:
                        bar.update(1)
            finally:
                if bar is not None:
                    bar.close()
            return out
        opts = dict(num_cpus=num_cpus, num_gpus=num_gpus, memory=memory, resources=resources,
                    max_retries=max_retries, desc=desc, progress=progress, name=name)
        ray = require_ray()
        if ray.is_initialized():
            return map_ordered(fn, items, **opts)
        with self.session():
            return map_ordered(fn, items, **opts)

    def mapper(self, **options: Any) -> Callable[[Callable[[Any], Any], Sequence[Any]], list]:
        """``mapper(fn, items)`` = ``self.map(fn, items, **options)`` (spinbot.shards' shape)."""
        def mapper(fn, items):
            return self.map(fn, items, **options)
        return mapper


#: run here, without Ray (the value of an absent ``--ray``)
LOCAL = Backend()
#: the previous spelling of LOCAL's option value; kept for callers not yet on Backend
NO_RAY = False


def _parse_option(text: str) -> Backend:
    import argparse

    try:
        return Backend(ray=True, address=text)
    except InputError as exc:
        raise argparse.ArgumentTypeError(str(exc).removeprefix("--ray ADDRESS").lstrip(": ")) \
            from None


def add_option(parser, what: str = "one task per trial") -> None:
    """``--ray [ADDRESS]`` on a command, its value a :class:`Backend`: absent -> here (LOCAL);
    no value -> a local Ray on this machine's CPUs, or ``RAY_ADDRESS``; a value -> the
    cluster at that address (its form is checked as the arguments are parsed)."""
    parser.add_argument(
        "--ray", nargs="?", const=Backend(ray=True), default=LOCAL, type=_parse_option,
        metavar="ADDRESS",
        help=f"run on Ray ({what}): no value starts a local Ray on this machine's CPUs "
             "(or joins RAY_ADDRESS if set); 'auto' or HOST:PORT joins a running cluster; "
             f"results are the same bit for bit; a failed task is retried {MAX_RETRIES} times "
             f"(default: no Ray; needs {INSTALL})")
