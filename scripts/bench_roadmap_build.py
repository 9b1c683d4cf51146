#!/usr/bin/env python
"""Roadmap construction on the UVMS in the tank: the per-motion path against the batched one,
side by side in one run.

* old: ``RoadmapBuilder.grow`` inside ``PlanningContext.batched_motion_validation`` (OMPL's PRM
  calls one Python motion check per candidate motion; every state goes to coal);
* new: :func:`ahmp_ompl.roadmap_batch.build_roadmap_batched` (bulk sampling and neighbour
  search, the compiled free-space certificate, coal only for states it cannot clear; OMPL's PRM
  is given the roadmap by replay on first use), with ``--workers`` threads for the validation
  blocks. The phases are the build's (``end``: the roadmap arrays and the replay's answers) and,
  after the build, ``prm on first use`` (the replay into OMPL's PRM, which the build defers).

Both give the same roadmap (checked here: vertices and edges compared). Printed per size: wall
time, motions, states checked (old: coal checks; new: states on the motions, those the
certificate evaluated, those coal decided) and states/s, and the new path's phase times. The
numba kernels are compiled (or loaded from numba's cache) before the timed runs.

    python scripts/bench_roadmap_build.py --sizes 5000 10000 30000 [--skip-old-above 10000] [--workers 1 2]
"""

from __future__ import annotations

import argparse
import time
from concurrent.futures import ThreadPoolExecutor

import numpy as np

from ahmp_ompl.bench.problem import load_uvms_problem
from ahmp_ompl.roadmap import RoadmapBuilder, RoadmapOptions
from ahmp_ompl.roadmap_batch import BatchStats, build_roadmap_batched

#: Milestones of the warm-up build (compiles or loads the kernels).
WARMUP_MILESTONES = 50


def _old(n: int, seed: int) -> tuple[float, object, int]:
    ctx = load_uvms_problem()
    t0 = time.perf_counter()
    builder = RoadmapBuilder(ctx.si, RoadmapOptions(max_samples=n, seed=seed))
    with ctx.batched_motion_validation():
        roadmap = builder.grow()
    return time.perf_counter() - t0, roadmap, ctx.checker.checks


def _new(n: int, seed: int, workers: int) -> tuple[float, object, BatchStats]:
    ctx = load_uvms_problem()
    stats = BatchStats()
    pool = ThreadPoolExecutor(workers) if workers > 1 else None
    t0 = time.perf_counter()
    builder = build_roadmap_batched(ctx, RoadmapOptions(max_samples=n, seed=seed), stats=stats,
                                    executor=pool.map if pool is not None else None)
    elapsed = time.perf_counter() - t0
    if pool is not None:
        pool.shutdown()
    assert builder is not None and builder.roadmap is not None
    t1 = time.perf_counter()
    prm = builder.prm
    assert stats.seconds is not None and prm.edgeCount() == builder.roadmap.n_edges
    stats.seconds["prm on first use"] = time.perf_counter() - t1
    return elapsed, builder.roadmap, stats


def main() -> None:
    """Run the benchmark and print the table."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--sizes", type=int, nargs="+", default=[5000, 10000, 30000])
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--workers", type=int, nargs="+", default=[1])
    ap.add_argument("--skip-old-above", type=int, default=None,
                    help="do not run the old path above this many milestones (it takes minutes)")
    args = ap.parse_args()
    _new(WARMUP_MILESTONES, args.seed, 1)
    print("| milestones | path | time (s) | motions | states | evaluated | coal checks | states/s | phases (s) |")
    print("|---|---|---|---|---|---|---|---|---|")
    for n in args.sizes:
        old = None
        if args.skip_old_above is None or n <= args.skip_old_above:
            t_old, rm_old, checks = _old(n, args.seed)
            old = rm_old
            print(f"| {n} | old (per-motion, coal) | {t_old:.2f} | - | {checks} | - | {checks} | "
                  f"{checks / t_old:,.0f} | - |", flush=True)
        for w in args.workers:
            t_new, rm_new, st = _new(n, args.seed, w)
            phases = ", ".join(f"{k} {v:.2f}" for k, v in (st.seconds or {}).items())
            print(f"| {n} | new ({w} thread{'s' if w > 1 else ''}) | {t_new:.2f} | {st.motions} | {st.states} | "
                  f"{st.evaluated} | {st.exact_checks} | {st.states / t_new:,.0f} | {phases} |", flush=True)
            if old is not None:
                same = (np.array_equal(old.vertices, rm_new.vertices)  # type: ignore[attr-defined]
                        and np.array_equal(old.indptr, rm_new.indptr)  # type: ignore[attr-defined]
                        and np.array_equal(old.indices, rm_new.indices))  # type: ignore[attr-defined]
                print(f"|   | same roadmap as old: {same} | | | | | | | |", flush=True)


if __name__ == "__main__":
    main()
