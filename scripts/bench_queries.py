#!/usr/bin/env python
"""Benchmark AHMP's queries against OMPL's PRM on the UVMS tank, on one shared roadmap.

The roadmap (``--samples`` milestones, ``--seed``) is built ONCE: PRM's seeded roadmap, by the
batched builder (:class:`ahmp_ompl.bench.SharedRoadmap`, build time reported), and given to an
``og.PRM`` by replay before the first OMPL query (time reported apart). Then, for each workload
(each leg starts at the previous goal):

* W1 repeated goals: the 10 tank goals cycled 10 times;
* W2 the paper's protocol: HMS training over the 10 tank goals ("virtual" goals) cycled twice,
  then 3 rounds of new goals 0.3-0.5 rad from the trained ones, visited in the same order;
* W3 after the same training, 10 new goals >= 1 rad from every cached waypoint and each other;

three planners answer the scored legs: AHMP (a fresh planner per workload, trained where the
workload says), our A* with the HMS off (the ablation; its path is the *roadmap optimum*: start and
goal connected exactly as AHMP connects them) and OMPL's PRM answering from the same ``og.PRM``
that grew the roadmap (``clearQuery`` + ``solve``; OMPL adds each start and goal as a permanent
milestone and keeps growing the roadmap until the query is solved — the milestone counts are
reported). Reported: mean / median / p95 query times, the OMPL PRM / AHMP and ablation / AHMP
ratios of the means, medians and p95s (paired bootstrap intervals), path
length over the roadmap optimum (median, max), success rates, AHMP leg sources and expansions.
Every returned path is re-checked densely with ``PlanningContext.path_is_valid``. The three
planners take turns leg by leg, so that changes of machine load hit them alike; after the build and
one untimed warm-up query per planner, the long-lived objects are frozen out of Python's garbage
collector (``gc.freeze``).

With ``--store FILE`` the roadmap is taken from an experience store (``ahmp roadmap build``) and
replayed into a fresh ``og.PRM`` instead of grown; a second ``og.PRM`` replayed from the same store
then answers the same OMPL legs instrumented (:mod:`ahmp_ompl.bench.prm_split`): the split of
OMPL PRM's query time into start/goal connection, growth and A*.

Then the value of the Bayesian network (the disturbance protocol of ``ahmp bench``,
:func:`ahmp_ompl.bench.disturbance_run`): at ``--current`` m/s, AHMP with the BN on (trained on
simulated executions), AHMP without it and PRM's shortest paths, success rates of their Ruckig
trajectories in the disturbance simulator (common random numbers) and the length overhead.

Usage: python scripts/bench_queries.py [--samples 30000] [--seed 0] [--store FILE] [--quick] [--json OUT]
"""

from __future__ import annotations

import argparse
import gc
import json
import logging
import math
import sys
import time
from dataclasses import replace
from pathlib import Path

from ompl import util as ou

from ahmp_ompl import bench as ex
from ahmp_ompl.bench.planners import legs_of
from ahmp_ompl.bench.prm_split import ompl_prm_split_leg, summarize_splits
from ahmp_ompl.jsonutil import jsonable
from ahmp_ompl.roadmap import RoadmapOptions

#: Targets, on the OMPL PRM / AHMP ratio of the mean query times (W3: of the means and of the p95s).
TARGET_W1, TARGET_W2, TARGET_W3 = 20.0, 5.0, 1.0
TARGET_COST = 1.10
#: Quick mode: a small roadmap and short workloads (finishes in well under a minute).
QUICK_SAMPLES = 3000


def _ms(x: float) -> str:
    return f"{1e3 * x:.2f}" if math.isfinite(x) else "-"


def _pct(x: float) -> str:
    return f"{100 * x:.0f}%" if math.isfinite(x) else "-"


def _ratio(r: dict[str, float], key: str) -> str:
    return f"{r[key]:.2f}x [{r[key + '_lo']:.2f}, {r[key + '_hi']:.2f}]"


def prm_split_pass(ctx: object, store: Path | None, options: RoadmapOptions, home: object, warm_goal: object,
                   workloads: list[ex.Workload], time_limit: float) -> dict[str, dict[str, float]]:
    """The split of OMPL PRM's query time (:mod:`ahmp_ompl.bench.prm_split`) on a second ``og.PRM``
    replayed from ``store``, answering the warm-up query and then the scored legs of every
    workload in the timed run's order (so its graph grows as the timed one's did); ``{}`` without
    a store."""
    if store is None:
        return {}
    second = ex.SharedRoadmap.from_store(ctx, store, options)  # type: ignore[arg-type]
    ompl_prm_split_leg(second, ctx, home, warm_goal, time_limit)  # type: ignore[arg-type]
    out = {}
    for w in workloads:
        legs = legs_of(w.test_start, w.goals)
        out[w.name] = summarize_splits([ompl_prm_split_leg(second, ctx, s, g, time_limit)  # type: ignore[arg-type]
                                        for s, g in legs])
    return out


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--samples", type=int, default=30000, help="roadmap milestones (default 30000)")
    ap.add_argument("--seed", type=int, default=0, help="roadmap and workload seed (default 0)")
    ap.add_argument("--quick", action="store_true", help=f"{QUICK_SAMPLES} samples, short workloads")
    ap.add_argument("--json", type=Path, default=None, help="write all results to this file")
    ap.add_argument("--current", type=float, default=0.6, help="high current speed, m/s (default 0.6)")
    ap.add_argument("--trials", type=int, default=30, help="simulated executions per test path")
    ap.add_argument("--tau", type=float, default=ex.AHMP_BENCH_OPTIONS.tau, help="AHMP off-ramp radius")
    ap.add_argument("--connect-k", type=int, default=ex.AHMP_BENCH_OPTIONS.connect_k,
                    help="roadmap vertices tried when connecting a start or goal")
    ap.add_argument("--ompl-time-limit", type=float, default=ex.OMPL_QUERY_TIME_LIMIT_S,
                    help="budget of one OMPL PRM query, s")
    ap.add_argument("--store", type=Path, default=None,
                    help="take the roadmap from this store (`ahmp roadmap build --samples N --seed S "
                         "--store FILE`) instead of growing it")
    ap.add_argument("--no-bn", action="store_true", help="skip the Bayesian-network experiment")
    ap.add_argument("-v", "--verbose", action="store_true")
    ap.add_argument("--smoke", action="store_true",
                    help="a run of seconds: --quick with 300 samples, no network experiment (CI: the script works)")
    args = ap.parse_args(argv)
    if args.smoke:
        args.quick, args.samples, args.no_bn, args.trials = True, 300, True, 2
    logging.basicConfig(level=logging.INFO if args.verbose else logging.WARNING,
                        format="%(levelname)s %(name)s: %(message)s")
    ou.setLogLevel(ou.LOG_WARN)
    t_all = time.perf_counter()

    samples = QUICK_SAMPLES if args.quick and args.samples == 30000 else args.samples
    n_goals, w1_cycles, w2_rounds, w3_n = (5, 4, 1, 5) if args.quick else (10, 10, 3, 10)
    options = replace(ex.AHMP_BENCH_OPTIONS, tau=args.tau, connect_k=args.connect_k)
    trials = min(args.trials, 10) if args.quick else args.trials
    bn_opts = ex.DisturbanceProtocolOptions(ahmp=options, trials=trials)
    if args.quick:
        bn_opts = replace(bn_opts, train_legs=6, test_legs=5)

    ctx = ex.load_uvms_problem()
    home, tank_goals = ex.load_tank_goals()
    goals = tank_goals[:n_goals]
    rm_options = RoadmapOptions(max_samples=samples, seed=args.seed, connect_k=args.connect_k)
    if args.store is not None:
        shared = ex.SharedRoadmap.from_store(ctx, args.store, rm_options)
        how = f"loaded from {args.store} and replayed into OMPL's PRM in {shared.build_time_s:.1f} s"
    else:
        shared = ex.SharedRoadmap.build(ctx, rm_options)
        how = f"built once in {shared.build_time_s:.1f} s (PRM's seeded roadmap, in batches)"
    rm = shared.roadmap
    print(f"roadmap: {rm.n_vertices} milestones, {rm.n_edges} edges, {rm.n_components} components, "
          f"{how}, seed {args.seed}")
    ex.warm_up(ctx, shared, home, tank_goals[2])
    if shared.prm_time_s:
        print(f"OMPL's PRM given the roadmap (replay, untimed warm-up) in {shared.prm_time_s:.1f} s")
    # what OMPL's untimed setup() prepares for AHMP (AHMP.setup): the motion certificate of the
    # scene and its compiled kernels, used by AHMP and the ablation alike
    ctx.motions.prepare()
    # The long-lived objects (roadmap, planners, OMPL wrappers) live for the whole run: freeze them
    # out of the cyclic garbage collector, whose full passes over them would otherwise land in
    # random timed queries, as a long-running planner process would do.
    gc.collect()
    gc.freeze()

    workloads = [
        ex.workload_w1(home, goals, cycles=w1_cycles),
        ex.workload_w2(ctx, shared, home, goals, args.seed, rounds=w2_rounds),
        ex.workload_w3(ctx, shared, home, goals, args.seed + 1, n=w3_n, options=options),
    ]
    results = []
    invalid: dict[str, int] = {}
    for w in workloads:
        res = ex.run_workload(ctx, shared, w, options=options, ompl_time_limit=args.ompl_time_limit)
        results.append(res)
        for rec in res.train + res.ahmp + res.ablation + res.ompl:
            if rec.path is not None and not ctx.path_is_valid(rec.path):
                invalid[rec.planner] = invalid.get(rec.planner, 0) + 1
    summaries = [r.summary() for r in results]
    splits = prm_split_pass(ctx, args.store, rm_options, home, tank_goals[2], workloads, args.ompl_time_limit)

    print()
    print("| workload | legs | AHMP mean / median / p95 ms | ablation mean / median / p95 ms "
          "| OMPL PRM mean / median / p95 ms | PRM / AHMP (median) | AHMP cost / optimum median, max | PRM cost / optimum median, max "
          "| success AHMP / A* / PRM | AHMP sources (reuse/direct/highway/search) "
          "| median expansions AHMP / A* |")
    print("|---|---|---|---|---|---|---|---|---|---|---|")
    for s in summaries:
        a, b, o = s["ahmp"], s["astar"], s["ompl_prm"]
        src = a.get("sources", {})
        srcs = "/".join(str(src.get(k, 0)) for k in ("reuse", "direct", "highway", "search"))
        print(f"| {s['workload']} | {a['n']} | {_ms(a['mean_s'])} / {_ms(a['median_s'])} / {_ms(a['p95_s'])} "
              f"| {_ms(b['mean_s'])} / {_ms(b['median_s'])} / {_ms(b['p95_s'])} "
              f"| {_ms(o['mean_s'])} / {_ms(o['median_s'])} / {_ms(o['p95_s'])} "
              f"| {s['speedup_median']:.1f}x | {a['rel_cost_median']:.3f}, {a['rel_cost_max']:.3f} "
              f"| {o['rel_cost_median']:.3f}, {o['rel_cost_max']:.3f} "
              f"| {_pct(a['success_rate'])} / {_pct(b['success_rate'])} / {_pct(o['success_rate'])} "
              f"| {srcs} | {a.get('median_expansions', 0):.0f} / {b.get('median_expansions', 0):.0f} |")
    print()
    print("Time ratios (> 1: AHMP faster), same legs, 90% paired-bootstrap interval in brackets:")
    print()
    print("| workload | OMPL PRM / AHMP mean | median | p95 | ablation / AHMP mean | median | p95 |")
    print("|---|---|---|---|---|---|---|")
    for s in summaries:
        o, b = s["vs_ompl_prm"], s["vs_ablation"]
        print(f"| {s['workload']} | {_ratio(o, 'mean')} | {_ratio(o, 'median')} | {o['p95']:.2f}x "
              f"| {_ratio(b, 'mean')} | {_ratio(b, 'median')} | {b['p95']:.2f}x |")
    print()
    for s in summaries:
        print(f"{s['workload']}: {s['description']}; OMPL PRM milestones {s['ompl_milestones_before']} -> "
              f"{s['ompl_milestones_after']}; mean-time ratio PRM / AHMP {s['speedup_mean']:.1f}x")
    print(f"paths failing the dense re-check: {invalid or 'none'}")
    if splits:
        print()
        print("Where OMPL PRM's query time goes (a second og.PRM replayed from the store answers the same legs "
              "in the same order, every check timed; means per leg, ms; states = collision checks):")
        print()
        print("| workload | instrumented total | setup | connect start + goal (states) | search: A* thread while "
              "growing | of which growth checks (states, new milestones) |")
        print("|---|---|---|---|---|---|")
        for name, sp in splits.items():
            print(f"| {name} | {_ms(sp['total_s'])} | {_ms(sp['setup_s'])} | {_ms(sp['connect_s'])} "
                  f"({sp['connect_states']:.0f}) | {_ms(sp['search_s'])} | {_ms(sp['growth_s'])} "
                  f"({sp['growth_states']:.0f}, {sp['growth_milestones']:.1f}) |")

    bn = None
    if not args.no_bn:
        bn = ex.disturbance_run(ex.Problem(ctx, shared, home, tank_goals), "high", args.current, args.seed, bn_opts)
        d = bn.summary()
        a, n, p = d[ex.DIST_BN], d[ex.DIST_NOBN], d[ex.DIST_PRM]
        print()
        print(f"BN at current {args.current} m/s ({d['test_legs']} test legs x {trials} executions, "
              f"{d['train_outcomes']} training outcomes recorded): success AHMP (BN on) "
              f"{_pct(a['success_rate'])}, AHMP (BN off) {_pct(n['success_rate'])}, PRM shortest "
              f"{_pct(p['success_rate'])}; length overhead {100 * a['length_overhead']:+.1f}%; "
              f"median min clearance {a['min_clearance_median']:.3f} vs {p['min_clearance_median']:.3f} m")

    w1, w2, w3 = summaries
    costs_ok = all(s["ahmp"]["rel_cost_median"] <= TARGET_COST for s in summaries)
    checks = [
        ("W1 AHMP >= 20x faster than OMPL PRM (ratio of means)", w1["vs_ompl_prm"]["mean"] >= TARGET_W1),
        ("W2 AHMP >= 5x faster than OMPL PRM (ratio of means)", w2["vs_ompl_prm"]["mean"] >= TARGET_W2),
        ("W3 AHMP at least as fast as OMPL PRM (ratio of means and of p95s >= 1)",
         min(w3["vs_ompl_prm"]["mean"], w3["vs_ompl_prm"]["p95"]) >= TARGET_W3),
        ("AHMP at least as fast as OMPL PRM on every workload (mean, median and p95)",
         all(min(s["vs_ompl_prm"][k] for k in ("mean", "median", "p95")) >= 1.0 for s in summaries)),
        ("AHMP path cost <= 1.10x roadmap optimum (median, each workload)", costs_ok),
        ("same success rate AHMP / OMPL PRM", all(s["ahmp"]["success_rate"] >= s["ompl_prm"]["success_rate"]
                                                  for s in summaries)),
    ]
    if bn is not None:
        checks.append(("BN on succeeds more often than PRM shortest at high current",
                       bn.success_rate(ex.DIST_BN) > bn.success_rate(ex.DIST_PRM)))
    print()
    for label, ok in checks:
        print(f"[{'met' if ok else 'MISSED'}] {label}")
    total = time.perf_counter() - t_all
    print(f"total {total:.1f} s")

    if args.json is not None:
        out = {
            "command": " ".join(["python", "scripts/bench_queries.py", *(argv if argv is not None else sys.argv[1:])]),
            "samples": samples,
            "seed": args.seed,
            "quick": args.quick,
            "options": {"tau": options.tau, "connect_k": options.connect_k, "lam": options.lam,
                        "alpha": options.alpha, "k_neighbors": options.k_neighbors},
            "roadmap": {"n_vertices": rm.n_vertices, "n_edges": rm.n_edges, "n_components": rm.n_components,
                        "build_time_s": shared.build_time_s},
            "workloads": summaries,
            "legs": {r.workload.name: {k: [x.to_dict() for x in getattr(r, k)]
                                        for k in ("train", "ahmp", "ablation", "ompl")} for r in results},
            "workload_goals": {r.workload.name: r.workload.to_dict() for r in results},
            "invalid_paths": invalid,
            "ompl_prm_split": splits,
            "bn": None if bn is None else bn.summary(),
            "targets": {label: ok for label, ok in checks},
            "total_time_s": total,
        }
        args.json.write_text(json.dumps(jsonable(out), indent=1))
        print(f"wrote {args.json}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
