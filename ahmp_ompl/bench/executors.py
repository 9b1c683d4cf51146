"""Where benchmark tasks run: a local pool of fresh ``spawn`` processes, or a Ray cluster.

Both executors run ``fn(item)`` once per item, **each call in a fresh process** (the local pool
with ``max_tasks_per_child=1``, Ray with ``max_calls=1``), so a task that seeds OMPL's global RNG
before any OMPL object exists gets the same result wherever it runs. They yield one
:class:`Outcome` per item as it finishes (a value, or the error that ended it) and report
:class:`TaskEvent` values on the way (started, done, failed), so the caller reports progress and
failures per task and decides what a failure means.

What is shipped to a worker is ``fn`` and one item, pickled (for ``ahmp bench``: the
:class:`~ahmp_ompl.bench.runner.Task` and the :class:`~ahmp_ompl.bench.config.BenchConfig`, a few
hundred bytes); code, robot and scene files come from the ``ahmp_ompl`` installed on the worker's
machine. What comes back is the task's return value, pickled, with the worker's host and pid.

Lost workers: Ray re-runs a task whose worker process or node died up to
:attr:`RayOptions.max_retries` times (Ray's ``max_retries``); an exception raised by the task
itself is not retried (the tasks are deterministic: it would fail again) and is reported.

Ray is an optional dependency (``pip install 'ahmp_ompl[ray]'``); :func:`import_ray` says how to
install it. A local Ray instance started here listens on the loopback interface only.

:func:`ray_map` is the map-like plug point ``executor(fn, iterable) -> iterator`` for work that
is not a benchmark task: results in input order. :class:`RayBlockExecutor` validates the blocks
of a sharded roadmap build (:mod:`ahmp_ompl.roadmap.shard`) in Ray actors, one per worker, each
holding the planning set-up it built once.
"""

from __future__ import annotations

import atexit
import contextlib
import logging
import multiprocessing as mp
import os
import socket
import sys
import time
from collections.abc import Callable, Iterable, Iterator, Sequence
from concurrent.futures import FIRST_COMPLETED, Future, ProcessPoolExecutor, wait
from dataclasses import dataclass, field, replace
from types import ModuleType
from typing import Any, Protocol

import numpy as np

from ..errors import InputError, OptionsError, RoadmapBuildError
from ..roadmap.shard import BlockResult, BlockWorker, ValidationSpec, block_name

logger = logging.getLogger(__name__)

__all__ = [
    "EXECUTORS",
    "RAY_ADDRESS_ENV",
    "RAY_INSTALL_HINT",
    "EventSink",
    "LocalExecutor",
    "Outcome",
    "RayBlockExecutor",
    "RayExecutor",
    "RayOptions",
    "RayTarget",
    "TaskEvent",
    "TaskExecutor",
    "import_ray",
    "ray_map",
]

#: Seconds between polls of the running tasks (progress events are at most this late).
POLL_S = 0.25
#: Names accepted by ``ahmp bench --executor``.
EXECUTORS = ("local", "ray")
#: What to tell a user who asked for Ray without it installed.
RAY_INSTALL_HINT = "install it with: pip install 'ahmp_ompl[ray]' (or: pip install 'ray>=2.61')"
#: Ray's switch (read when ``ray`` is imported) that makes a local instance use the loopback
#: address as its node address, so every server of the instance listens on 127.0.0.1 only.
RAY_LOOPBACK_ENV = "RAY_ENABLE_WINDOWS_OR_OSX_CLUSTER"
#: Ray's own variable naming the cluster a driver joins (honoured when ``--ray-address`` is not given).
RAY_ADDRESS_ENV = "RAY_ADDRESS"
#: Address that joins the cluster this machine belongs to (``ray start``), as in Ray.
AUTO_ADDRESS = "auto"
#: Address that starts a private local instance even with ``RAY_ADDRESS`` set, as in Ray.
LOCAL_ADDRESS = "local"
#: The address forms accepted, for messages.
ADDRESS_FORMS = "'auto', 'local' or 'HOST:PORT' (ray://HOST:PORT for Ray Client)"


@dataclass(frozen=True)
class TaskEvent:
    """Something that happened to one task.

    Attributes:
        kind: ``start`` (handed to a worker; on Ray: submitted to the scheduler), ``done`` or
            ``failed``.
        key: the task's name.
        where: ``host:pid`` of the worker, when known.
        error: what ended a failed task (one line).
    """

    kind: str
    key: str
    where: str = ""
    error: str = ""


#: Receives the events of a run.
EventSink = Callable[[TaskEvent], None]


@dataclass
class Outcome:
    """How one item ended: its ``value``, or the ``error`` that ended it (then ``value`` is None)."""

    item: Any
    key: str
    value: Any = None
    error: BaseException | None = None
    where: str = ""

    @property
    def ok(self) -> bool:
        """True if the task returned a value."""
        return self.error is None


class TaskExecutor(Protocol):
    """Runs ``fn(item)`` for every item, each call in a fresh process, and yields the outcomes as
    they finish (any order). ``fn`` and the items must pickle; ``fn`` must be importable by the
    workers (a module-level function or a ``functools.partial`` of one)."""

    @property
    def name(self) -> str:
        """``local`` or ``ray`` (recorded in the results)."""
        ...

    @property
    def workers(self) -> int:
        """How many tasks may run at once."""
        ...

    def run(self, fn: Callable[[Any], Any], items: Sequence[Any], key: Callable[[Any], str],
            on_event: EventSink | None = None) -> Iterator[Outcome]:
        """Run every item; yield one :class:`Outcome` per item."""
        ...


def _report(on_event: Callable[[TaskEvent], None] | None, out: Outcome) -> None:
    """Tell ``on_event`` that a task finished (``done``) or failed (with its error on one line)."""
    if on_event is not None:
        on_event(TaskEvent("done" if out.ok else "failed", out.key, out.where,
                           "" if out.ok else _one_line(out.error)))  # type: ignore[arg-type]


def _one_line(exc: BaseException) -> str:
    text = str(exc).strip().splitlines()
    return f"{type(exc).__name__}: {text[0] if text else ''}".rstrip(": ")


def _here() -> str:
    return f"{socket.gethostname()}:{os.getpid()}"


def _silence_stderr_at_exit() -> None:
    """Point fd 2 at /dev/null just before interpreter teardown: nanobind's 'leaked instance'
    lines about OMPL objects (harmless) are printed after atexit handlers run."""
    with contextlib.suppress(OSError):
        sys.stderr.flush()
        fd = os.open(os.devnull, os.O_WRONLY)
        os.dup2(fd, 2)


_PREPARED = False


def prepare_worker(log_level: int) -> None:
    """Logging at the caller's level; a quiet exit (once per worker process). A process pool's
    ``initializer`` (with ``initargs=(logging.getLogger().level,)``)."""
    global _PREPARED
    if _PREPARED:
        return
    _PREPARED = True
    logging.basicConfig(level=log_level, format="%(levelname)s %(name)s [worker]: %(message)s")
    atexit.register(_silence_stderr_at_exit)


# --- local: a process pool of fresh spawn processes ------------------------------------------
_EVENTS: Any = None


def _init_local_worker(events: Any, log_level: int) -> None:
    global _EVENTS
    _EVENTS = events
    prepare_worker(log_level)


def _local_call(fn: Callable[[Any], Any], key: str, item: Any) -> tuple[Any, str]:
    where = _here()
    if _EVENTS is not None:
        _EVENTS.put((key, where))
    return fn(item), where


@dataclass(frozen=True)
class LocalExecutor:
    """A pool of ``jobs`` fresh ``spawn`` processes, one task per process (also for ``jobs=1``)."""

    jobs: int = 1
    name: str = field(default="local", init=False)

    def __post_init__(self) -> None:
        if isinstance(self.jobs, bool) or not isinstance(self.jobs, int) or self.jobs < 1:
            raise OptionsError(f"LocalExecutor.jobs must be an int >= 1, got {self.jobs!r}")

    @property
    def workers(self) -> int:
        """Worker processes at once."""
        return self.jobs

    def run(self, fn: Callable[[Any], Any], items: Sequence[Any], key: Callable[[Any], str],
            on_event: EventSink | None = None) -> Iterator[Outcome]:
        """Run every item in the pool; yield outcomes as they finish. A worker process that dies
        breaks the pool: its task and the ones still queued fail (no re-run here)."""
        mpctx = mp.get_context("spawn")
        events = mpctx.Queue()

        def drain() -> None:
            while True:
                try:
                    k, where = events.get_nowait()
                except Exception:  # queue.Empty
                    return
                if on_event is not None:
                    on_event(TaskEvent("start", k, where))

        with ProcessPoolExecutor(max_workers=self.jobs, mp_context=mpctx, max_tasks_per_child=1,
                                 initializer=_init_local_worker,
                                 initargs=(events, logging.getLogger().getEffectiveLevel())) as pool:
            futures: dict[Future[Any], Any] = {pool.submit(_local_call, fn, key(it), it): it for it in items}
            pending = set(futures)
            while pending:
                finished, pending = wait(pending, timeout=POLL_S, return_when=FIRST_COMPLETED)
                drain()
                for fut in finished:
                    item = futures[fut]
                    try:
                        value, where = fut.result()
                    except Exception as exc:  # the task's own error, or a broken pool
                        out = Outcome(item, key(item), error=exc)
                    else:
                        out = Outcome(item, key(item), value=value, where=where)
                    _report(on_event, out)
                    yield out


# --- Ray ----------------------------------------------------------------------------------------
def import_ray(*, loopback_only: bool = False) -> ModuleType:
    """The ``ray`` module, or :class:`InputError` saying how to install it. With
    ``loopback_only`` (a local instance about to be started) and ``ray`` not imported yet, Ray is
    told to use the loopback address as its node address (see :data:`RAY_LOOPBACK_ENV`)."""
    if loopback_only and "ray" not in sys.modules:
        os.environ.setdefault(RAY_LOOPBACK_ENV, "0")
    elif loopback_only and os.environ.get(RAY_LOOPBACK_ENV) != "0":
        logger.warning("ray was imported before %s=0 could be set: a local Ray instance started now listens on "
                       "this machine's network address, not only on 127.0.0.1", RAY_LOOPBACK_ENV)
    try:
        import ray
    except ImportError as exc:
        raise InputError(f"--executor ray needs the 'ray' package, which is not installed; {RAY_INSTALL_HINT}") from exc
    return ray


@dataclass(frozen=True)
class RayOptions:
    """How to reach Ray and how to run tasks on it.

    Attributes:
        address: ``None`` follows Ray's convention: the cluster named by the ``RAY_ADDRESS``
            environment variable when it is set, else a private local instance started
            explicitly (``num_cpus=jobs``, no dashboard, loopback only; a ``ray start`` cluster
            on this machine is not joined unless asked for); ``"local"`` always starts the
            private instance; ``"auto"`` joins the cluster this machine belongs to
            (``ray start``); ``"HOST:PORT"`` (``ray://HOST:PORT`` for Ray Client) joins the
            cluster whose head (GCS) listens there.
        jobs: tasks in flight at once; ``None`` = every task at once (the cluster's CPUs limit
            them). Also the CPUs of a local instance (default 1 then).
        max_retries: re-runs of a task whose worker process or node died (Ray's ``max_retries``).
        cpus_per_task: CPUs a task reserves (1: the tasks are single-threaded).
    """

    address: str | None = None
    jobs: int | None = None
    max_retries: int = 3
    cpus_per_task: float = 1.0

    def __post_init__(self) -> None:
        if self.address is not None and (not isinstance(self.address, str) or not _address_ok(self.address)):
            raise OptionsError(f"RayOptions.address must be None, {ADDRESS_FORMS}, got {self.address!r}")
        if self.jobs is not None and (isinstance(self.jobs, bool) or not isinstance(self.jobs, int) or self.jobs < 1):
            raise OptionsError(f"RayOptions.jobs must be None or an int >= 1, got {self.jobs!r}")
        if isinstance(self.max_retries, bool) or not isinstance(self.max_retries, int) or self.max_retries < 0:
            raise OptionsError(f"RayOptions.max_retries must be an int >= 0, got {self.max_retries!r}")
        if not (isinstance(self.cpus_per_task, int | float) and 0 < self.cpus_per_task <= 1024):
            raise OptionsError(f"RayOptions.cpus_per_task must be in (0, 1024], got {self.cpus_per_task!r}")

    def target(self) -> RayTarget:
        """Where this run goes: :attr:`address` if given, else ``RAY_ADDRESS`` if set, else a
        private local instance.

        Raises:
            InputError: ``RAY_ADDRESS`` is set to something that is not an address.
        """
        if self.address is not None:
            join = None if self.address == LOCAL_ADDRESS else self.address
            return RayTarget(join, "--ray-address" if join is not None else "")
        env = os.environ.get(RAY_ADDRESS_ENV, "").strip()
        if not env:
            return RayTarget(None, "")
        if not _address_ok(env):
            raise InputError(f"{RAY_ADDRESS_ENV}={env!r} (environment) is not {ADDRESS_FORMS}; set it to the "
                             f"cluster's head, or unset it to start a private local Ray instance")
        if env == LOCAL_ADDRESS:
            return RayTarget(None, "")
        return RayTarget(env, RAY_ADDRESS_ENV)


@dataclass(frozen=True)
class RayTarget:
    """The cluster a run joins (``address``: ``"auto"`` or ``HOST:PORT``) and who named it
    (``source``: ``--ray-address`` or ``RAY_ADDRESS``); ``address`` ``None``: a private local
    instance started here."""

    address: str | None
    source: str

    @property
    def joins(self) -> bool:
        """True when an existing cluster is joined (its CPUs are not ours to set)."""
        return self.address is not None

    def describe(self) -> str:
        """``RAY_ADDRESS=127.0.0.1:6379``, ``--ray-address auto`` or ``a private local instance``."""
        if self.address is None:
            return "a private local instance"
        sep = "=" if self.source == RAY_ADDRESS_ENV else " "
        return f"{self.source}{sep}{self.address}"


#: Seconds to wait for a TCP connection to a cluster's head before giving up (``ray.init``
#: itself retries an unreachable address for minutes).
CONNECT_TIMEOUT_S = 5.0


def _check_reachable(address: str, named: str = "") -> None:
    """:class:`InputError` unless a TCP connection to ``HOST:PORT`` opens within
    :data:`CONNECT_TIMEOUT_S` (``named``: where the address came from, for the message)."""
    host, _, port = address.removeprefix("ray://").rpartition(":")
    try:
        with socket.create_connection((host.strip("[]"), int(port)), timeout=CONNECT_TIMEOUT_S):
            pass
    except OSError as exc:
        src = f" ({named})" if named and named != address else ""
        raise InputError(f"cannot reach the Ray head at {address}{src}: {exc.strerror or exc}; is 'ray start "
                         "--head' running there, and is the port open from this machine?") from exc


def _address_ok(address: str) -> bool:
    """``auto``, ``local``, ``HOST:PORT`` or ``ray://HOST:PORT``."""
    return address in (AUTO_ADDRESS, LOCAL_ADDRESS) or _host_port(address)


def _host_port(address: str) -> bool:
    rest = address.removeprefix("ray://")
    host, sep, port = rest.rpartition(":")
    return bool(sep and host and port.isdigit() and 0 < int(port) < 65536)


def _exit_without_teardown() -> None:
    """End a Ray worker at interpreter exit without the C++ teardown: after a task that used
    OMPL, the worker can abort in its destructors ('Mutex corrupt', SIGABRT) once Ray's core
    worker is gone. The result was delivered before; this only keeps the abort out of the logs."""
    with contextlib.suppress(Exception):
        sys.stdout.flush()
        sys.stderr.flush()
    os._exit(0)


def _ray_call(fn: Callable[[Any], Any], item: Any, log_level: int, fresh: bool) -> tuple[Any, str]:
    """The body of a Ray task (with ``fresh``, in a worker process that exits after it:
    ``max_calls=1``)."""
    prepare_worker(log_level)
    if fresh:
        atexit.register(_exit_without_teardown)  # runs before Ray's own exit handlers (LIFO)
    return fn(item), _here()


class RayExecutor:
    """Runs tasks as Ray tasks, one fresh worker process each (``max_calls=1``).

    Use as a context manager: it connects (or starts a local instance) on entry and disconnects
    on exit (a local instance it started is shut down). If Ray is already initialized in this
    process, that session is used and left running.
    """

    name = "ray"

    def __init__(self, options: RayOptions | None = None) -> None:
        self.options = options if options is not None else RayOptions()
        self._ray: ModuleType | None = None
        self._owns = False

    def __enter__(self) -> RayExecutor:
        target = self.options.target()  # InputError for a malformed RAY_ADDRESS, before any work
        if target.address not in (None, AUTO_ADDRESS):
            _check_reachable(target.address, target.describe())  # before importing ray (seconds, not minutes)
        ray = import_ray(loopback_only=not target.joins)
        self._ray = ray
        if ray.is_initialized():
            return self
        kwargs: dict[str, Any] = {"configure_logging": False, "log_to_driver": True}
        if target.address is None:  # explicitly local: neither RAY_ADDRESS nor a `ray start` cluster is joined
            kwargs.update(address=LOCAL_ADDRESS, num_cpus=self.options.jobs or 1, include_dashboard=False)
        else:
            kwargs["address"] = target.address
        try:
            ray.init(**kwargs)
        except (ConnectionError, ValueError, RuntimeError) as exc:
            hint = ("start one with 'ray start --head', or leave out --ray-address (and RAY_ADDRESS) to start "
                    "a private local instance") if target.joins else "see Ray's message above"
            raise InputError(f"cannot start or join Ray ({target.describe()}): {_one_line(exc)}; {hint}") from exc
        self._owns = True
        logger.info("ray: connected (%s), %s CPUs", target.describe(), ray.cluster_resources().get("CPU", 0))
        return self

    def __exit__(self, *exc: object) -> None:
        if self._owns and self._ray is not None:
            self._ray.shutdown()
        self._owns = False

    def _require(self) -> ModuleType:
        if self._ray is None or not self._ray.is_initialized():
            raise InputError("RayExecutor is not connected; use it as 'with RayExecutor(...) as ex:'")
        return self._ray

    @property
    def workers(self) -> int:
        """Tasks in flight at once: ``jobs``, else the cluster's CPUs over ``cpus_per_task``."""
        if self.options.jobs is not None:
            return self.options.jobs
        cpus = float(self._require().cluster_resources().get("CPU", 1))
        return max(1, int(cpus / self.options.cpus_per_task))

    def _remote(self, *, fresh: bool) -> Any:
        ray = self._require()
        opts: dict[str, Any] = {"num_cpus": self.options.cpus_per_task, "max_retries": self.options.max_retries,
                                "retry_exceptions": False}
        if fresh:
            opts["max_calls"] = 1
        return ray.remote(**opts)(_ray_call)

    def run(self, fn: Callable[[Any], Any], items: Sequence[Any], key: Callable[[Any], str],
            on_event: EventSink | None = None) -> Iterator[Outcome]:
        """Submit the items (at most :attr:`workers` in flight) and yield outcomes as they finish."""
        ray = self._require()
        remote = self._remote(fresh=True)
        log_level = logging.getLogger().getEffectiveLevel()
        todo = list(items)
        todo.reverse()  # pop() from the end keeps the given order of submission
        pending: dict[Any, Any] = {}
        cap = self.workers

        def submit() -> None:
            while todo and len(pending) < cap:
                it = todo.pop()
                pending[remote.remote(fn, it, log_level, True)] = it
                if on_event is not None:
                    on_event(TaskEvent("start", key(it)))

        submit()
        while pending:
            ready, _ = ray.wait(list(pending), num_returns=1, timeout=POLL_S)
            for ref in ready:
                item = pending.pop(ref)
                try:
                    value, where = ray.get(ref)
                except Exception as exc:  # the task's error (RayTaskError), or retries used up
                    out = Outcome(item, key(item), error=getattr(exc, "cause", None) or exc)
                else:
                    out = Outcome(item, key(item), value=value, where=where)
                _report(on_event, out)
                yield out
            submit()

    def map(self, fn: Callable[[Any], Any], iterable: Iterable[Any]) -> Iterator[Any]:
        """``fn`` over ``iterable`` as Ray tasks (workers reused), results in input order; the first
        failure raises. The map-like executor interface ``executor(fn, iterable) -> iterator``."""
        ray = self._require()
        remote = self._remote(fresh=False)
        log_level = logging.getLogger().getEffectiveLevel()
        refs = [remote.remote(fn, it, log_level, False) for it in iterable]
        for ref in refs:
            value, _ = ray.get(ref)
            yield value


def ray_map(fn: Callable[[Any], Any], iterable: Iterable[Any], *, options: RayOptions | None = None) -> Iterator[Any]:
    """The map-like plug point ``executor(fn, iterable) -> iterator`` on Ray: ``fn(x)`` for each
    ``x`` as Ray tasks, results in input order (connects to, or starts, Ray as
    :class:`RayExecutor` does, for the duration of the iteration)."""
    t0 = time.perf_counter()
    with RayExecutor(options) as ex:
        yield from ex.map(fn, iterable)
    logger.debug("ray_map: %.2f s", time.perf_counter() - t0)


# --- sharded roadmap builds: one Ray actor per worker ---------------------------------------------
class _RayBlockWorker(BlockWorker):
    """:class:`~ahmp_ompl.roadmap.shard.BlockWorker` as a Ray actor (logging set up on the worker)."""

    def __init__(self, spec: ValidationSpec, vertices: np.ndarray, log_level: int) -> None:
        prepare_worker(log_level)
        super().__init__(spec, vertices)


class RayBlockExecutor:
    """Blocks of a sharded roadmap build validated by Ray actors (a
    :class:`~ahmp_ompl.roadmap.shard.BlockExecutor`): ``workers`` actors, each building the
    planning set-up once from the spec; the vertices go into Ray's object store once
    (``ray.put``, shared by the actors of a node). Results in span order.

    A lost actor (its process or node died) is replaced by a new one, placed wherever Ray finds
    a free CPU, and the blocks it held are validated again there, up to
    ``options.max_retries`` times per block (the answers do not depend on the actor). A block
    that fails by itself (an exception in the validation) is not retried: it would fail again.

    Attributes:
        options: how to reach Ray (:class:`RayOptions`; ``None``: ``RAY_ADDRESS`` if set, else a
            private local instance with ``workers`` CPUs, loopback only). ``options.jobs`` is
            ignored: see ``workers``.
        workers: actors; ``None``: one per CPU of the cluster (over ``options.cpus_per_task``).
        in_flight: blocks queued ahead per actor.
    """

    #: The actor class (a subclass of :class:`~ahmp_ompl.roadmap.shard.BlockWorker`).
    worker_cls: type[BlockWorker] = _RayBlockWorker

    def __init__(self, options: RayOptions | None = None, workers: int | None = None, in_flight: int = 2) -> None:
        if workers is not None and (isinstance(workers, bool) or not isinstance(workers, int) or workers < 1):
            raise OptionsError(f"RayBlockExecutor.workers must be None or an int >= 1, got {workers!r}")
        if isinstance(in_flight, bool) or not isinstance(in_flight, int) or in_flight < 1:
            raise OptionsError(f"RayBlockExecutor.in_flight must be an int >= 1, got {in_flight!r}")
        opts = options if options is not None else RayOptions()
        if workers is not None and opts.jobs is None:
            opts = replace(opts, jobs=workers)  # a local instance gets one CPU per actor
        self.options = opts
        self.workers_ = workers
        self.in_flight = in_flight

    @property
    def workers(self) -> int:
        """Actors (when ``workers`` was not given: known once connected; 1 before)."""
        return self.workers_ or 1

    def validate_blocks(self, spec: ValidationSpec, vertices: np.ndarray,
                        spans: Sequence[tuple[int, int]]) -> Iterator[BlockResult]:
        """See :meth:`~ahmp_ompl.roadmap.shard.BlockExecutor.validate_blocks`; a failed block
        (or one whose actors were lost more than ``options.max_retries`` times) raises
        :class:`~ahmp_ompl.errors.RoadmapBuildError` naming it."""
        with RayExecutor(self.options) as ex:
            ray = ex._require()
            n = self.workers_ if self.workers_ is not None else ex.workers
            cpus = float(ray.cluster_resources().get("CPU", 0))
            if n * self.options.cpus_per_task > cpus:  # the extra actors would never be placed
                raise InputError(f"{n} Ray actors of {self.options.cpus_per_task:g} CPU each do not fit the "
                                 f"cluster's {cpus:g} CPUs; ask for at most {int(cpus / self.options.cpus_per_task)} "
                                 "workers (or add machines)")
            actor_cls = ray.remote(num_cpus=self.options.cpus_per_task, max_restarts=0)(self.worker_cls)
            verts_ref = ray.put(np.asarray(vertices, dtype=float))
            log_level = logging.getLogger().getEffectiveLevel()
            pool = _ActorPool(ray, lambda: actor_cls.remote(spec, verts_ref, log_level), n)
            try:
                yield from self._run(ray, pool, spans)
            finally:
                pool.kill_all()

    def _run(self, ray: ModuleType, pool: _ActorPool, spans: Sequence[tuple[int, int]]) -> Iterator[BlockResult]:
        """Hand the spans to free actors (at most ``in_flight`` queued on each), yield in order;
        the blocks of a lost actor go back to the front of the queue, on a new actor."""
        todo = list(enumerate(spans))
        todo.reverse()
        lost = ray.exceptions.RayActorError
        tries: dict[int, int] = {}
        pending: dict[Any, tuple[int, int, int, tuple[int, int]]] = {}  # ref -> (actor, generation, block, span)
        done: dict[int, BlockResult] = {}
        nxt = 0
        while nxt < len(spans):
            while todo and min(pool.load) < self.in_flight:
                a = pool.load.index(min(pool.load))
                i, span = todo.pop()
                pending[pool.actors[a].validate.remote(i, span)] = (a, pool.generation[a], i, span)
                pool.load[a] += 1
            ready, _ = ray.wait(list(pending), num_returns=1)
            for ref in ready:
                a, gen, i, span = pending.pop(ref)
                if gen == pool.generation[a]:
                    pool.load[a] -= 1
                try:
                    done[i] = ray.get(ref)
                except lost as exc:  # the actor's process or node is gone: the block goes elsewhere
                    tries[i] = tries.get(i, 0) + 1
                    if tries[i] > self.options.max_retries:
                        raise RoadmapBuildError(
                            f"{block_name(i, span)}: its Ray actor was lost {tries[i]} time{'s' if tries[i] > 1 else ''} "
                            f"({_one_line(exc)}); "
                            "out of memory, or killed? (retries: RayOptions.max_retries)") from exc
                    if gen == pool.generation[a]:
                        pool.replace(a)
                    logger.warning("%s: its Ray actor was lost (%s); validating it again on a new actor "
                                   "(retry %d of %d)", block_name(i, span), type(exc).__name__, tries[i],
                                   self.options.max_retries)
                    todo.append((i, span))
                except Exception as exc:  # RayTaskError: the block's own error
                    cause = getattr(exc, "cause", None)
                    if isinstance(cause, RoadmapBuildError):
                        raise RoadmapBuildError(str(cause)) from exc
                    raise RoadmapBuildError(f"{block_name(i, span)} failed on a Ray actor: "
                                            f"{_one_line(cause or exc)}") from exc
            while nxt in done:
                yield done.pop(nxt)
                nxt += 1


class _ActorPool:
    """The actors of one sharded build, with the blocks queued on each (``load``) and how often
    each slot's actor was replaced (``generation``: answers of a replaced actor are stale)."""

    def __init__(self, ray: ModuleType, make: Callable[[], Any], n: int) -> None:
        self.ray, self.make = ray, make
        self.actors = [make() for _ in range(n)]
        self.load = [0] * n
        self.generation = [0] * n

    def replace(self, a: int) -> None:
        """A new actor in slot ``a`` (the lost one is killed, freeing its CPU for the new one)."""
        with contextlib.suppress(Exception):
            self.ray.kill(self.actors[a])
        self.actors[a] = self.make()
        self.load[a] = 0
        self.generation[a] += 1

    def kill_all(self) -> None:
        """End every actor (the build is over, or stopped)."""
        for actor in self.actors:
            with contextlib.suppress(Exception):
                self.ray.kill(actor)
