"""Running a benchmark: its tasks (one per Fig. 6 size and seed, one Table I, one per current
level), run by an executor of :mod:`.executors` (a local pool of fresh ``spawn`` processes, or Ray;
one task per fresh process, OMPL's RNG seeded from the task key before any OMPL object exists, so
results depend neither on ``--jobs`` nor on the executor), and the collected :class:`BenchResult`
with its machine-independent :func:`deterministic_view`."""

from __future__ import annotations

import contextlib
import functools
import hashlib
import logging
import os
import platform
import socket
import time
import zlib
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from ompl import util as ou

from ..errors import BenchTaskError, InputError, OptionsError
from ..resources import data_dir
from ..space import seed_ompl
from .config import BenchConfig, pos_int
from .executors import LocalExecutor, TaskEvent, TaskExecutor
from .protocols import DisturbanceRun, Fig6Run, Table1Test, disturbance_task, fig6_run, table1_run
from .records import OMPL_PRM

logger = logging.getLogger(__name__)

__all__ = [
    "BenchResult",
    "EventCallback",
    "Task",
    "deterministic_view",
    "make_tasks",
    "run_bench",
    "run_task",
]

@dataclass(frozen=True)
class Task:
    """One independent unit of work for the pool (a fresh process each).

    Attributes:
        kind: ``fig6``, ``table1`` or ``disturbance``.
        seed: roadmap / goal seed.
        samples: roadmap size.
        level: current level name (disturbance).
        current: current speed, m/s (disturbance).
    """

    kind: str
    seed: int
    samples: int
    level: str = ""
    current: float = 0.0

    @property
    def key(self) -> str:
        """Stable name of the task (also the seed of OMPL's RNG in its process)."""
        if self.kind == "disturbance":
            return f"disturbance/{self.level}/samples={self.samples}/seed={self.seed}"
        return f"{self.kind}/samples={self.samples}/seed={self.seed}"

    @property
    def ompl_seed(self) -> int:
        """Seed of OMPL's global RNG in the task's process (derived from :attr:`key`)."""
        return zlib.crc32(self.key.encode()) & 0x7FFFFFFF

    @property
    def weight(self) -> float:
        """Rough relative cost (milestones to grow), for longest-first scheduling."""
        return float(self.samples)


def make_tasks(cfg: BenchConfig, seed: int) -> list[Task]:
    """The tasks of a configuration, longest first (so two workers finish together)."""
    tasks = [Task("fig6", seed + r, s) for s in cfg.samples for r in range(cfg.seeds_for(s))]
    tasks.append(Task("table1", seed, cfg.table_samples))
    tasks.extend(Task("disturbance", seed, cfg.disturbance_samples, lv, float(c)) for lv, c in cfg.currents)
    return sorted(tasks, key=lambda t: -t.weight)


def run_task(task: Task, cfg: BenchConfig) -> Any:
    """Run one task in this process (the pool calls it in a fresh process; OMPL's RNG must not
    have drawn yet for the tree planners' paths to be reproducible)."""
    seed_ompl(task.ompl_seed)
    ou.setLogLevel(ou.LOG_ERROR)
    if task.kind == "fig6":
        return fig6_run(cfg, task.samples, task.seed)
    if task.kind == "table1":
        return table1_run(cfg, task.seed)
    if task.kind == "disturbance":
        return disturbance_task(cfg, task.level, task.current, task.seed)
    raise InputError(f"unknown task kind {task.kind!r}; kinds: fig6, table1, disturbance")


def run_checked_task(task: Task, cfg: BenchConfig, source_sha1: str) -> Any:
    """:func:`run_task` on a worker, after checking that the worker runs the same ``ahmp_ompl``
    sources and shipped robot/scene files as the caller (digest ``source_sha1``): a cluster node
    with another version installed would measure other code."""
    here = _source_digest()
    if here != source_sha1:
        raise InputError(f"worker {socket.gethostname()} runs ahmp_ompl sources {here}, the caller {source_sha1}: "
                         "install the same ahmp_ompl on every node (pip install of one commit or wheel)")
    return run_task(task, cfg)


@dataclass
class BenchResult:
    """Everything one ``ahmp bench`` run measured."""

    config: BenchConfig
    seed: int
    jobs: int
    fig6: list[Fig6Run] = field(default_factory=list)
    table1: list[Table1Test] = field(default_factory=list)
    disturbance: list[DisturbanceRun] = field(default_factory=list)
    wall_time_s: float = 0.0
    machine: dict[str, Any] = field(default_factory=dict)
    command: str = ""
    task_times: dict[str, float] = field(default_factory=dict)
    executor: str = "local"
    task_workers: dict[str, str] = field(default_factory=dict)
    #: Tasks that failed (key -> their error on one line); ``ahmp bench --resume`` runs them.
    failed: dict[str, str] = field(default_factory=dict)


def _source_digest() -> str:
    """SHA-1 over the package's Python sources and the shipped robot and scene files: which code a
    run measured (the working tree may differ from any commit)."""
    h = hashlib.sha1()
    root = Path(__file__).resolve().parent.parent  # the ahmp_ompl package
    files = [(p.relative_to(root).as_posix(), p) for p in sorted(root.rglob("*.py"))]
    files += [(p.name, p) for p in sorted(p for p in data_dir().rglob("*") if p.is_file())]
    for name, p in files:
        h.update(name.encode())
        h.update(p.read_bytes())
    return h.hexdigest()[:12]


def _machine_info() -> dict[str, Any]:
    info: dict[str, Any] = {"cpus": os.cpu_count(), "hostname": socket.gethostname(),
                            "python": platform.python_version(), "platform": platform.platform()}
    with contextlib.suppress(OSError):
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                info["cpu"] = line.split(":", 1)[1].strip()
                break
    with contextlib.suppress(OSError):
        info["load_start"] = [round(x, 2) for x in os.getloadavg()]
    info["source_sha1"] = _source_digest()
    import importlib.metadata as md

    for pkg in ("ompl", "pin", "coal", "ruckig", "numpy"):
        with contextlib.suppress(md.PackageNotFoundError):
            info[pkg] = md.version(pkg)
    return info


#: ``on_event(kind, key, done, total, running)``: ``kind`` is ``start``, ``done`` or ``failed``;
#: ``done`` counts finished tasks (failed ones included).
EventCallback = Callable[[str, str, int, int, list[str]], None]


def run_bench(cfg: BenchConfig, *, seed: int = 0, jobs: int = 1, on_event: EventCallback | None = None,
              command: str = "", executor: TaskExecutor | None = None,
              resume: BenchResult | None = None) -> BenchResult:
    """Run every task of ``cfg`` on ``executor`` (default: a local pool of ``jobs`` fresh
    ``spawn`` processes, one task per process, also for ``jobs=1``); the results depend on
    neither. A failed task is reported (``on_event("failed", ...)``, a logged error) and the
    others go on; then :class:`~ahmp_ompl.errors.BenchTaskError` names every failed task and
    carries the result of the others (``failed`` names the failed ones).

    ``resume``: an earlier result of the same configuration and seed; its finished tasks are
    taken from it, and only the others run (the result is the one of a run without failures).

    Raises:
        OptionsError: bad ``jobs`` or ``seed``, or ``resume`` of another configuration or seed.
    """
    if executor is None:
        pos_int("jobs", jobs)
    ex: TaskExecutor = executor if executor is not None else LocalExecutor(jobs)
    if isinstance(seed, bool) or not isinstance(seed, int) or seed < 0:
        raise OptionsError(f"seed must be an int >= 0, got {seed!r}")
    t0 = time.perf_counter()
    tasks = make_tasks(cfg, seed)
    machine = _machine_info()
    result = BenchResult(cfg, seed, ex.workers, machine=machine, command=command, executor=ex.name)
    running: set[str] = set()
    done = 0
    outputs: dict[Task, Any] = _finished_outputs(resume, cfg, seed, tasks) if resume is not None else {}
    if resume is not None:
        result.task_workers.update({t.key: resume.task_workers.get(t.key, "") for t in outputs})
        logger.info("resuming: %d of %d tasks finished before, %d to run", len(outputs), len(tasks),
                    len(tasks) - len(outputs))
    todo = [t for t in tasks if t not in outputs]
    failures: list[str] = []

    def event(ev: TaskEvent) -> None:
        nonlocal done
        if ev.kind == "start":
            running.add(ev.key)
        else:
            running.discard(ev.key)
            done += 1
            if ev.kind == "failed":
                logger.error("bench task %s failed%s: %s", ev.key, f" on {ev.where}" if ev.where else "", ev.error)
        if on_event is not None:
            on_event(ev.kind, ev.key, done, len(tasks), sorted(running))

    fn = functools.partial(run_checked_task, cfg=cfg, source_sha1=machine["source_sha1"])
    for out in ex.run(fn, todo, key=lambda t: t.key, on_event=event) if todo else ():
        if out.ok:
            outputs[out.item] = out.value
            result.task_workers[out.key] = out.where
        else:
            lines = str(out.error).strip().splitlines() or [""]
            result.failed[out.key] = f"{type(out.error).__name__}: {lines[0]}"
            failures.append(f"{out.key}: {result.failed[out.key]}")
    _collect(result, cfg, outputs)
    result.wall_time_s = time.perf_counter() - t0 + (resume.wall_time_s if resume is not None else 0.0)
    with contextlib.suppress(OSError):
        result.machine["load_end"] = [round(x, 2) for x in os.getloadavg()]
    if failures:
        raise BenchTaskError(f"{len(failures)} of {len(tasks)} bench tasks failed ({ex.name} executor): "
                             + "; ".join(failures), result=result)
    return result


def _finished_outputs(resume: BenchResult, cfg: BenchConfig, seed: int, tasks: list[Task]) -> dict[Task, Any]:
    """The outputs of the tasks ``resume`` finished (by task key), checked to be of this run."""
    if resume.config != cfg or resume.seed != seed:
        raise OptionsError(f"the saved result is of config {resume.config.name!r} seed {resume.seed}, this run "
                           f"{cfg.name!r} seed {seed} (or the configuration changed); resume with the same "
                           "--config and --seed, or run without --resume")
    out: dict[Task, Any] = {}
    for task in tasks:
        if task.key not in resume.task_times or task.key in resume.failed:
            continue
        if task.kind == "fig6":
            run = next((r for r in resume.fig6 if (r.samples, r.seed) == (task.samples, task.seed)), None)
            if run is not None:
                out[task] = run
        elif task.kind == "table1":
            if resume.table1:
                out[task] = list(resume.table1)
        else:
            dist = next((d for d in resume.disturbance if d.level == task.level), None)
            if dist is not None:
                out[task] = dist
    return out


def _collect(result: BenchResult, cfg: BenchConfig, outputs: dict[Task, Any]) -> None:
    """Put the tasks' outputs into ``result`` (in a fixed order: independent of finishing order)."""
    for task in sorted(outputs, key=lambda t: (t.kind, t.samples, t.seed, t.level)):
        out = outputs[task]
        if task.kind == "fig6":
            result.fig6.append(out)
            result.task_times[task.key] = out.task_time_s
        elif task.kind == "table1":
            result.table1.extend(out)
            result.task_times[task.key] = sum(t.task_time_s for t in out)
        else:
            result.disturbance.append(out)
            result.task_times[task.key] = out.task_time_s
    order = {lv: i for i, (lv, _) in enumerate(cfg.currents)}
    result.disturbance.sort(key=lambda d: order[d.level])


def deterministic_view(result: BenchResult) -> dict[str, Any]:
    """Everything in ``result`` that must not depend on ``--jobs``: no timings, and none of OMPL
    PRM's timing-dependent output (its background growth races its solution check)."""
    fig6 = []
    for run in sorted(result.fig6, key=lambda r: (r.samples, r.seed)):
        legs: dict[str, list[Any]] = {}
        for p, ls in run.legs.items():
            if p == OMPL_PRM:
                legs[p] = [leg.solved for leg in ls]
            else:
                legs[p] = [(leg.solved, round(leg.length, 9), leg.digest, leg.source, leg.expansions,
                            leg.iterations, leg.valid) for leg in ls]
        fig6.append({"samples": run.samples, "seed": run.seed, "vertices": run.n_vertices,
                     "edges": run.n_edges, "components": run.n_components, "goals": run.goals_digest,
                     "train_legs": run.train_legs, "legs": legs})
    table1 = [{"test": t.test, "legs": t.legs,
               "digests": {k: v for k, v in t.digests.items() if k != "prm"}} for t in result.table1]
    dist = [{"level": d.level, "successes": d.successes, "lengths": {k: [round(x, 9) for x in v]
             for k, v in d.lengths.items()}, "digests": d.digests, "sources": d.sources,
             "train_outcomes": d.train_outcomes, "skipped": d.skipped_legs} for d in result.disturbance]
    return {"fig6": fig6, "table1": table1, "disturbance": dist}
