#!/usr/bin/env python
"""What a W2 leg costs AHMP and its ablation, grouped by how AHMP answered it (highway, direct, search).

W2, the paper's protocol, as ``scripts/bench_scaling.py`` builds it (the same roadmap cache,
workload builders and benchmark options): both planners are trained on the goals, then answer
the same new-goal legs, their turns drawn per leg (seeded). Each leg is timed in CPU time of the
planning thread (``time.thread_time``: a leg preempted by other work on a shared machine is
not charged for the wait; wall-time ratios are ``bench_scaling.py``'s). Per source of AHMP's
answer the table gives the legs, both planners' mean times on them and their ratio: a highway
leg replaces the ablation's search leg on the same query, so "highway" is that comparison.

Usage: PYTHONPATH=$PWD python scripts/bench_highway.py [--samples 30000] [--roadmap eager|lazy]
       [--robot uvms|wholebody] [--ablation-connect-k 1] [--runs 3] [--smoke]
"""

from __future__ import annotations

import argparse
import gc
import logging
import sys
import time
from collections import defaultdict
from collections.abc import Callable
from dataclasses import replace
from pathlib import Path
from typing import Any

import numpy as np
from bench_scaling import (
    ORDER_SEED,
    SMOKE_SAMPLES,
    _Shared,
    load_roadmap,
    make_planner,
    search_order,
    workload_w2_search,
)
from ompl import util as ou

from ahmp_ompl import bench as ex
from ahmp_ompl.bench.planners import legs_of
from ahmp_ompl.roadmap import RoadmapOptions, search

#: Tank goals trained on (W2's), and the rounds of new goals near them (the smoke run: fewer).
GOALS, ROUNDS = 10, 3
SMOKE_GOALS, SMOKE_ROUNDS = 4, 1


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--samples", type=int, default=30000, help="roadmap milestones (default 30000)")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--roadmap", default="eager", choices=("eager", "lazy"))
    ap.add_argument("--k", type=int, default=10, help="PRM neighbours per milestone (default 10)")
    ap.add_argument("--robot", default="uvms", choices=("uvms", "wholebody"))
    ap.add_argument("--connect-k", type=int, default=ex.AHMP_BENCH_OPTIONS.connect_k, help="AHMP's connect_k")
    ap.add_argument("--ablation-connect-k", type=int, default=ex.AHMP_BENCH_OPTIONS.connect_k,
                    help="the ablation's connect_k (bench_scaling.py --tune finds its fastest)")
    ap.add_argument("--runs", type=int, default=3, help="fresh planner pairs (legs pooled; default 3)")
    ap.add_argument("--cache-dir", type=Path, default=Path("/tmp/ahmp_scaling"), help="roadmap cache (.npz)")
    ap.add_argument("--shorten", action="store_true",
                    help="both planners shorten their paths (AHMPOptions.shorten, the library's default; the "
                         "benchmark options leave it off)")
    ap.add_argument("--smoke", action="store_true", help=f"{SMOKE_SAMPLES} samples, a short workload, seconds")
    args = ap.parse_args(argv)
    logging.basicConfig(level=logging.WARNING, format="%(levelname)s %(name)s: %(message)s")
    ou.setLogLevel(ou.LOG_WARN)
    samples = SMOKE_SAMPLES if args.smoke else args.samples
    n_goals, rounds = (SMOKE_GOALS, SMOKE_ROUNDS) if args.smoke else (GOALS, ROUNDS)
    runs = 1 if args.smoke else args.runs

    ctx = ex.load_uvms_problem(robot=args.robot)
    home, tank_goals = ex.load_tank_goals(robot=args.robot)
    goals = tank_goals[:n_goals]
    if args.robot != "uvms":
        goals = search_order(ctx, home, goals)
    rm, _ = load_roadmap(ctx, samples, args.seed, args.k, args.cache_dir, args.roadmap, args.robot)
    shared = _Shared(rm, RoadmapOptions(max_samples=samples, seed=args.seed, k_neighbors=args.k), args.roadmap)
    opts = replace(ex.AHMP_BENCH_OPTIONS, connect_k=args.connect_k, shorten=args.shorten)
    search.warm()
    rm.prepare()
    ctx.motions.prepare()
    if args.robot == "uvms":
        w2 = ex.workload_w2(ctx, shared, home, goals, args.seed, rounds=rounds)  # type: ignore[arg-type]
    else:
        w2 = workload_w2_search(ctx, shared, home, goals, args.seed, rounds)
    make_planner(ctx, shared, opts, ablation=True).query(home, tank_goals[2])  # untimed first query

    times: dict[str, tuple[list[float], list[float]]] = defaultdict(lambda: ([], []))
    floors: list[float] = []  # per highway leg: AHMP's failed direct check + its two ramp checks (s)
    lengths: dict[str, tuple[list[float], list[float]]] = defaultdict(lambda: ([], []))
    rng = np.random.default_rng(ORDER_SEED)
    for _ in range(runs):
        pair = (make_planner(ctx, shared, opts),
                make_planner(ctx, shared, replace(opts, connect_k=args.ablation_connect_k), ablation=True))
        for s, g in legs_of(w2.start, w2.train_goals):
            for planner in pair:
                planner.query(s, g)
        for planner in pair:
            planner.prepare()
        checks = _MotionCheckClock(pair[0])
        gc.collect()
        gc.freeze()
        for s, g in legs_of(w2.test_start, w2.goals):
            spent = [0.0, 0.0]
            length = [0.0, 0.0]
            source = ""
            for who in rng.permutation(2).tolist():
                checks.spent = 0.0
                t0 = time.thread_time()
                res = pair[who].query(s, g)
                spent[who] = time.thread_time() - t0
                length[who] = res.length if res.solved else float("nan")
                if who == 0:
                    source = res.source.value if res.source else "unsolved"
                    if source == "highway":
                        floors.append(checks.spent)
            for who in (0, 1):
                times[source][who].append(spent[who])
                lengths[source][who].append(length[who])
        gc.unfreeze()

    print(f"load: {' '.join(Path('/proc/loadavg').read_text().split()[:3])}; {args.robot} {samples} {args.roadmap}; "
          f"AHMP connect_k {args.connect_k}, ablation connect_k {args.ablation_connect_k}; {runs} run(s); "
          f"shortening {'on' if args.shorten else 'off'}")
    print("| AHMP's answer | legs | AHMP mean CPU ms | ablation mean CPU ms | ablation / AHMP | "
          "mean path length AHMP / ablation |")
    print("|---|---|---|---|---|---|")
    for source, (a, b) in sorted(times.items()):
        la, lb = lengths[source]
        print(f"| {source} | {len(a)} | {1e3 * np.mean(a):.2f} | {1e3 * np.mean(b):.2f} | {np.mean(b) / np.mean(a):.2f}x | "
              f"{np.mean(la):.3f} / {np.mean(lb):.3f} |")
    if floors:  # the W2 floor: the motion checks a highway leg cannot do without, no bookkeeping
        abl = {src: float(np.sum(b)) for src, (_, b) in times.items()}
        best = sum(abl.values()) / (sum(v for src, v in abl.items() if src != "highway") + float(np.sum(floors)))
        print(f"floor of a highway leg (failed direct check + the two straight ramp checks, AHMP's CPU time): "
              f"{1e3 * np.mean(floors):.2f} ms; ablation {1e3 * np.mean(times['highway'][1]):.2f} ms on those legs; "
              f"best W2 ablation / AHMP of these legs with zero bookkeeping: {best:.2f}x")
    return 0


class _MotionCheckClock:
    """CPU time of ``planner``'s direct-motion check and straight ramp checks in the current
    leg (``spent``; the caller resets it): instance attributes shadow the two phases."""

    def __init__(self, planner: object) -> None:
        self.spent = 0.0
        for name in ("_direct", "_straight_ramps"):
            setattr(planner, name, self._timed(getattr(planner, name)))

    def _timed(self, fn: Callable[..., Any]) -> Callable[..., Any]:
        def run(*args: Any, **kwargs: Any) -> Any:
            t0 = time.thread_time()
            try:
                return fn(*args, **kwargs)
            finally:
                self.spent += time.thread_time() - t0

        return run


if __name__ == "__main__":
    sys.exit(main())
