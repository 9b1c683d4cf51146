#!/usr/bin/env python
"""Where a sharded roadmap build spends its time, against the build in this thread: the
validation phase of one build per executor (in this thread; 1 and 2 local worker processes;
optionally 1 and 2 Ray actors on a private local instance), taking turns size by size so that
machine load hits them alike, and the fixed cost of one worker: a fresh ``spawn`` process that
imports ahmp_ompl, rebuilds the planning set-up and its certificate from the spec and validates
one tiny block (numba's kernels loaded from its cache).

    PYTHONPATH=$PWD python scripts/bench_shard_overhead.py --sizes 5000 10000 [--ray]

Printed: load, the worker set-up seconds, and per size the validation seconds of each executor
with its ratio to the build in this thread (> 1: the executor is faster).
"""

from __future__ import annotations

import argparse
import os
import time
from concurrent.futures import ProcessPoolExecutor
from multiprocessing import get_context
from typing import Any


def _worker_setup(spec: Any, vertices: Any) -> tuple[float, float, float]:
    """In a fresh process: seconds to import, to build the worker, to validate a 10-milestone block."""
    t0 = time.perf_counter()
    from ahmp_ompl.roadmap.shard import BlockWorker  # noqa: PLC0415

    t1 = time.perf_counter()
    worker = BlockWorker(spec, vertices)
    t2 = time.perf_counter()
    worker.validate(0, (0, 10))
    return t1 - t0, t2 - t1, time.perf_counter() - t2


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--sizes", type=int, nargs="+", default=[5000, 10000])
    ap.add_argument("--ray", action="store_true", help="also Ray actors (1 and 2) on a private local instance")
    ap.add_argument("--smoke", action="store_true", help="one 300-milestone size, processes only (seconds)")
    args = ap.parse_args(argv)
    if args.smoke:
        args.sizes, args.ray = [300], False

    import numpy as np  # noqa: PLC0415

    from ahmp_ompl.bench.problem import load_uvms_problem  # noqa: PLC0415
    from ahmp_ompl.roadmap import RoadmapOptions  # noqa: PLC0415
    from ahmp_ompl.roadmap.batch import BatchStats, build_roadmap_batched  # noqa: PLC0415
    from ahmp_ompl.roadmap.shard import ProcessBlockExecutor, ValidationSpec  # noqa: PLC0415

    ctx = load_uvms_problem()
    build_roadmap_batched(ctx, RoadmapOptions(max_samples=300, seed=99))  # kernels loaded here
    spec = ValidationSpec.from_context(ctx, RoadmapOptions().k_neighbors)
    verts = build_roadmap_batched(ctx, RoadmapOptions(max_samples=200, seed=98)).roadmap.vertices  # type: ignore[union-attr]
    print(f"load {os.getloadavg()[0]:.1f} (2 cores here: {os.cpu_count()})")
    with ProcessPoolExecutor(1, mp_context=get_context("spawn")) as pool:
        imp, setup, block = pool.submit(_worker_setup, spec, np.asarray(verts)).result()
    print(f"one worker's fixed cost: import {imp:.2f} s, set-up (context, checker, certificate) {setup:.2f} s, "
          f"first tiny block {block:.2f} s (numba kernels from the cache)")

    executors: dict[str, Any] = {"this thread": None, "1 process": ProcessBlockExecutor(1),
                                 "2 processes": ProcessBlockExecutor(2)}
    if args.ray:
        from ahmp_ompl.bench.executors import RayBlockExecutor, RayOptions  # noqa: PLC0415

        executors["1 Ray actor"] = RayBlockExecutor(RayOptions(address="local"), workers=1)
        executors["2 Ray actors"] = RayBlockExecutor(RayOptions(address="local"), workers=2)
    for n in args.sizes:
        opts = RoadmapOptions(max_samples=n, seed=1)
        times: dict[str, float] = {}
        edges: set[int] = set()
        for name, ex in executors.items():
            st = BatchStats()
            t = time.perf_counter()
            b = build_roadmap_batched(ctx, opts, executor=ex, stats=st)
            total = time.perf_counter() - t
            assert b is not None and b.roadmap is not None and st.seconds is not None
            edges.add(b.roadmap.n_edges)
            times[name] = st.seconds["validate"]
            print(f"  {n:>7} {name:>13}: validate {st.seconds['validate']:7.2f} s, whole build {total:7.2f} s "
                  f"(load {os.getloadavg()[0]:.1f})", flush=True)
        assert len(edges) == 1, f"executors disagree: {edges}"
        base = times["this thread"]
        print(f"{n:>7} milestones: " + ", ".join(f"{k} {base / v:.2f}x" for k, v in times.items()))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
