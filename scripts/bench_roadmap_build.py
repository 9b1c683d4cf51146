#!/usr/bin/env python
"""Roadmap construction on the UVMS in the tank: the per-motion path against the batched one,
side by side in one run.

* old: ``RoadmapBuilder.grow`` inside ``PlanningContext.batched_motion_validation`` (OMPL's PRM
  calls one Python motion check per candidate motion; every state goes to coal);
* new: :func:`ahmp_ompl.roadmap.batch.build_roadmap_batched` (bulk sampling and neighbour
  search, the compiled free-space certificate, coal only for states it cannot clear; OMPL's PRM
  is given the roadmap by replay on first use), with ``--workers`` workers for the validation
  blocks: threads, local processes (``--executor processes``: each rebuilds the checker from a
  pickled spec) or Ray actors (``--executor ray``: a private local instance). The phases are the
  build's (``end``: the roadmap arrays and the replay's answers) and, after the build, ``prm on
  first use`` (the replay into OMPL's PRM, which the build defers).

Both give the same roadmap (checked here: vertices and edges compared). Printed per size: wall
time, motions, states checked (old: coal checks; new: states on the motions, those the
certificate evaluated, those coal decided) and states/s, and the new path's phase times. The
numba kernels are compiled (or loaded from numba's cache) before the timed runs.

    python scripts/bench_roadmap_build.py --sizes 5000 10000 30000 [--skip-old-above 10000] [--workers 1 2]
        [--executor threads|processes|ray]

One worker always runs in this thread (no pool); the load average (1 min) before and after each
build is printed with it, since the machine may be shared. With ``--executor processes`` or
``ray``, the sizes shipped are printed too: the pickled spec (once per worker), the vertices
(once per worker) and the blocks' answers (per block).
"""

from __future__ import annotations

import argparse
import os
import pickle
import time
from concurrent.futures import ThreadPoolExecutor
from typing import Any

import numpy as np

from ahmp_ompl.bench.problem import load_uvms_problem
from ahmp_ompl.roadmap import RoadmapBuilder, RoadmapOptions
from ahmp_ompl.roadmap.batch import BLOCK_MILESTONES, BatchStats, build_roadmap_batched
from ahmp_ompl.roadmap.shard import ProcessBlockExecutor, ValidationSpec

#: Milestones of the warm-up build (compiles or loads the kernels).
WARMUP_MILESTONES = 50


def _old(n: int, seed: int) -> tuple[float, object, int]:
    ctx = load_uvms_problem()
    t0 = time.perf_counter()
    builder = RoadmapBuilder(ctx.si, RoadmapOptions(max_samples=n, seed=seed))
    with ctx.batched_motion_validation():
        roadmap = builder.grow()
    return time.perf_counter() - t0, roadmap, ctx.checker.checks


def _timed_serial(cpu: list[float]) -> Any:
    """A map-like executor in this thread that records each block's CPU seconds in ``cpu``."""

    def run(fn: Any, spans: Any) -> Any:
        for span in spans:
            c0 = time.process_time()
            out = fn(span)
            cpu.append(time.process_time() - c0)
            yield out

    return run


def _executor(kind: str, workers: int, cpu: list[float]) -> tuple[Any, ThreadPoolExecutor | None]:
    """The block executor of ``--executor`` with ``workers`` (one worker: this thread, timed)."""
    if workers == 1:
        return _timed_serial(cpu), None
    if kind == "threads":
        pool = ThreadPoolExecutor(workers)
        return pool.map, pool
    if kind == "processes":
        return ProcessBlockExecutor(workers), None
    from ahmp_ompl.bench.executors import RayBlockExecutor  # noqa: PLC0415 - optional

    return RayBlockExecutor(workers=workers), None


def _new(n: int, seed: int, workers: int, kind: str = "threads") -> tuple[float, object, BatchStats, str]:
    """Wall time, roadmap, stats and a CPU note: per-block CPU seconds (one worker), or the worker
    processes' CPU seconds (start-up included) over the validate phase's wall time."""
    ctx = load_uvms_problem()
    stats = BatchStats()
    cpu: list[float] = []
    executor, pool = _executor(kind, workers, cpu)
    c0 = os.times()
    t0 = time.perf_counter()
    builder = build_roadmap_batched(ctx, RoadmapOptions(max_samples=n, seed=seed), stats=stats, executor=executor)
    elapsed = time.perf_counter() - t0
    if pool is not None:
        pool.shutdown()
    c1 = os.times()
    assert builder is not None and builder.roadmap is not None
    t1 = time.perf_counter()
    prm = builder.prm
    assert stats.seconds is not None and prm.edgeCount() == builder.roadmap.n_edges
    stats.seconds["prm on first use"] = time.perf_counter() - t1
    if cpu:
        note = f"CPU per block: mean {np.mean(cpu):.2f} s, last {cpu[-1]:.2f} s, sum {sum(cpu):.1f} s"
    elif kind == "processes":
        worker_cpu = (c1.children_user - c0.children_user) + (c1.children_system - c0.children_system)
        wall = (stats.seconds or {}).get("validate", float("nan"))
        note = f"workers' CPU {worker_cpu:.1f} s over validate {wall:.1f} s = {worker_cpu / wall:.2f} cores"
    else:
        note = ""
    return elapsed, builder.roadmap, stats, note


def _shipped(n: int, seed: int, stats: BatchStats, roadmap: Any) -> str:
    """Bytes shipped per worker (spec, vertices) and back per block (answers), pickled."""
    spec = len(pickle.dumps(ValidationSpec.from_context(load_uvms_problem(), RoadmapOptions().k_neighbors)))
    verts = len(pickle.dumps(np.asarray(roadmap.vertices)))
    per_motion = 2 * 8 + 1  # (j, i) int64 + verdict bool
    blocks = -(-n // BLOCK_MILESTONES)
    back = per_motion * stats.motions / blocks
    return f"spec {spec / 1e3:.1f} kB + vertices {verts / 1e6:.2f} MB per worker; back {back / 1e3:.0f} kB per block"


def _load() -> str:
    return f"{os.getloadavg()[0]:.1f}"


def main() -> None:
    """Run the benchmark and print the table."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--sizes", type=int, nargs="+", default=[5000, 10000, 30000])
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--workers", type=int, nargs="+", default=[1])
    ap.add_argument("--executor", choices=("threads", "processes", "ray"), default="threads",
                    help="where more than one worker runs (default threads)")
    ap.add_argument("--skip-old-above", type=int, default=None,
                    help="do not run the old path above this many milestones (it takes minutes)")
    ap.add_argument("--smoke", action="store_true", help="a run of seconds with tiny sizes (CI: the script works; no figures)")
    args = ap.parse_args()
    if args.smoke:
        args.sizes = [300]
    if args.executor == "ray":
        from ahmp_ompl.bench.executors import import_ray  # noqa: PLC0415

        import_ray(loopback_only=True)  # before ray is imported anywhere: a loopback-only instance
    _new(WARMUP_MILESTONES, args.seed, 1)
    print(f"cpus {os.cpu_count()}, load average at start {_load()}", flush=True)
    print("| milestones | path | time (s) | motions | states | evaluated | coal checks | states/s | phases (s) | load |")
    print("|---|---|---|---|---|---|---|---|---|---|")
    for n in args.sizes:
        old = None
        if args.skip_old_above is None or n <= args.skip_old_above:
            t_old, rm_old, checks = _old(n, args.seed)
            old = rm_old
            print(f"| {n} | old (per-motion, coal) | {t_old:.2f} | - | {checks} | - | {checks} | "
                  f"{checks / t_old:,.0f} | - | - |", flush=True)
        first = None
        for w in args.workers:
            load0 = _load()
            t_new, rm_new, st, note = _new(n, args.seed, w, args.executor)
            phases = ", ".join(f"{k} {v:.2f}" for k, v in (st.seconds or {}).items())
            where = "1 worker (this thread)" if w == 1 else f"{w} {args.executor}"
            print(f"| {n} | new ({where}) | {t_new:.2f} | {st.motions} | {st.states} | "
                  f"{st.evaluated} | {st.exact_checks} | {st.states / t_new:,.0f} | {phases} | {load0}-{_load()} |",
                  flush=True)
            if note:
                print(f"|   | {note} | | | | | | | | |", flush=True)
            if first is None:
                first = rm_new
                if args.executor in ("processes", "ray"):
                    print(f"|   | shipped: {_shipped(n, args.seed, st, rm_new)} | | | | | | | | |", flush=True)
            else:
                same = (np.array_equal(first.vertices, rm_new.vertices)  # type: ignore[attr-defined]
                        and np.array_equal(first.indptr, rm_new.indptr)  # type: ignore[attr-defined]
                        and np.array_equal(first.indices, rm_new.indices))  # type: ignore[attr-defined]
                print(f"|   | same roadmap as 1 worker: {same} | | | | | | | | |", flush=True)
            if old is not None:
                same = (np.array_equal(old.vertices, rm_new.vertices)  # type: ignore[attr-defined]
                        and np.array_equal(old.indptr, rm_new.indptr)  # type: ignore[attr-defined]
                        and np.array_equal(old.indices, rm_new.indices))  # type: ignore[attr-defined]
                print(f"|   | same roadmap as old: {same} | | | | | | | | |", flush=True)


if __name__ == "__main__":
    main()
