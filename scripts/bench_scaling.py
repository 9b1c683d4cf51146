#!/usr/bin/env python
"""The motion memory against its ablation, per roadmap size: W1/W2/W3 with a phase table.

For each roadmap size (``--samples``, 5-D UVMS tank; one roadmap per size, built once with the
batched builder and cached in ``--cache-dir``), the three query workloads of
``scripts/bench_queries.py`` (W1 repeated goals, W2 the paper's protocol, W3 far goals) are
answered by AHMP and by its ablation (the same planner, roadmap, compiled search and motion
checks with the HMS off: ``ahmp_ompl.bench.make_ablation``), taking turns leg by leg (the order
alternates, so machine load hits both alike). The ablation is the paper's "PRM + A*"; its
``connect_k`` (``--ablation-connect-k``) should be the one that makes it fastest at 100 %
success (``--tune`` measures W2 for several values first and takes the fastest).

Reported per size and workload: build time, peak RSS, mean query times, ablation / AHMP ratio of
the means with a 90 % paired-bootstrap interval (``ahmp_ompl.bench.time_ratios``), success and
invalid paths (every path re-checked densely with ``PlanningContext.path_is_valid``), and with
``--phases`` the mean time per leg of each planner phase (reuse lookup, direct motion, off-ramp
choice, highway ramps, corner shortcuts, search: connections + A*, caching) — phases nest
(``ramp`` includes the searches it runs), so they do not sum to the total.

Usage: PYTHONPATH=$PWD python scripts/bench_scaling.py [--samples 10000,30000] [--smoke] [--phases]
       [--runs 3] [--ablation-connect-k 5] [--connect-k 5] [--tune 3,5,10] [--json OUT]
"""

from __future__ import annotations

import argparse
import gc
import json
import logging
import math
import resource
import sys
import time
from collections import defaultdict
from collections.abc import Callable
from dataclasses import replace
from pathlib import Path
from typing import Any

import numpy as np
from ompl import util as ou

from ahmp_ompl import bench as ex
from ahmp_ompl.bench.planners import ahmp_leg, legs_of
from ahmp_ompl.bench.records import AHMP as AHMP_LABEL
from ahmp_ompl.bench.records import ASTAR, Leg
from ahmp_ompl.planner import AHMP
from ahmp_ompl.roadmap import Roadmap, RoadmapOptions, search

#: Planner phases timed with ``--phases`` (methods of :class:`AHMP`; inclusive times).
PHASES = ("_reuse", "_direct", "_select_ramp", "_straight_ramps", "_ramp", "_cut_ramp_corners", "_search_phase", "_connections",
          "_search", "_solved")
#: Smoke mode: a small roadmap, short workloads, one run (finishes in well under a minute).
SMOKE_SAMPLES = 2000
#: Seed of the per-leg turn order of AHMP and the ablation.
ORDER_SEED = 12345


class _Shared:
    """What the workload builders read of a shared roadmap (no OMPL PRM: AHMP and its ablation only)."""

    def __init__(self, roadmap: Roadmap, options: RoadmapOptions, mode: str) -> None:
        self.roadmap = roadmap
        self.options = options
        self.mode = mode
        self.prm = None
        self.prm_source = None  # what make_ahmp hands to AHMP.use_roadmap: no og.PRM here


def make_planner(ctx: Any, shared: _Shared, options: Any, *, ablation: bool = False) -> AHMP:
    """AHMP (or its ablation, :func:`ahmp_ompl.bench.ablation_options`) on the shared roadmap, in
    the roadmap's mode (a lazy roadmap's edges are checked when a search first uses them)."""
    opts = ex.ablation_options(options) if ablation else options
    opts = replace(opts, max_samples=shared.options.max_samples, seed=shared.options.seed,
                   k_neighbors=shared.options.k_neighbors, store=None, roadmap_mode=shared.mode)
    planner = AHMP(ctx.si, opts, context=ctx)
    planner.use_roadmap(shared.roadmap, None, edges_checked=shared.mode == "eager")
    planner.setup()  # OMPL's untimed configuration step (ompl.tools.Benchmark runs it before timing)
    return planner


class PhaseClock:
    """Inclusive wall time per planner phase, summed over the legs it is active for."""

    def __init__(self) -> None:
        self.totals: dict[str, float] = defaultdict(float)
        self.active = False

    def wrap(self, planner: AHMP) -> None:
        """Time the phases of ``planner`` (instance attributes shadow its methods)."""
        for name in PHASES:
            if hasattr(planner, name):  # phases of older versions too
                setattr(planner, name, self._timed(name, getattr(planner, name)))

    def _timed(self, name: str, fn: Callable[..., Any]) -> Callable[..., Any]:
        def run(*args: Any, **kwargs: Any) -> Any:
            if not self.active:
                return fn(*args, **kwargs)
            t0 = time.perf_counter()
            try:
                return fn(*args, **kwargs)
            finally:
                self.totals[name] += time.perf_counter() - t0

        return run


def load_roadmap(ctx: Any, samples: int, seed: int, k: int, cache: Path | None, mode: str = "eager"
                 ) -> tuple[Roadmap, float]:
    """The seeded roadmap of ``samples`` milestones (eager: the batched build, every edge checked;
    lazy: :func:`~ahmp_ompl.roadmap.lazy_builder.build_lazy_roadmap`), cached as ``.npz`` in
    ``cache``; returns it and its build time (s; measured when it was built)."""
    from ahmp_ompl.roadmap.batch import build_roadmap_batched  # noqa: PLC0415 - numba: not at import
    from ahmp_ompl.roadmap.lazy_builder import build_lazy_roadmap  # noqa: PLC0415

    tag = "" if mode == "eager" else f"_{mode}"
    file = None if cache is None else cache / f"uvms_{samples}_s{seed}_k{k}{tag}.npz"
    if file is not None and file.is_file():
        data = dict(np.load(file))
        build_s = float(data.pop("build_s"))
        return Roadmap.from_arrays(data), build_s
    t0 = time.perf_counter()
    options = RoadmapOptions(max_samples=samples, seed=seed, k_neighbors=k)
    if mode == "lazy":
        rm = build_lazy_roadmap(ctx, options)
    else:
        builder = build_roadmap_batched(ctx, options)
        assert builder is not None and builder.roadmap is not None
        rm = builder.roadmap
    build_s = time.perf_counter() - t0
    if file is not None:
        file.parent.mkdir(parents=True, exist_ok=True)
        np.savez(file, build_s=np.float64(build_s), **rm.to_arrays())
    return rm, build_s


def interleave(ahmp: AHMP, ablation: AHMP, start: np.ndarray, goals: np.ndarray, clocks: tuple[PhaseClock, PhaseClock]
               ) -> tuple[list[Leg], list[Leg]]:
    """AHMP and the ablation answer the same legs in turn; which goes first is drawn per leg
    (seeded): a fixed alternation lines up with workloads whose legs alternate in kind (W2's
    direct and highway legs), and the second planner on a leg finds shared caches warm."""
    a: list[Leg] = []
    b: list[Leg] = []
    rng = np.random.default_rng(ORDER_SEED)
    for i, (s, g) in enumerate(legs_of(start, goals)):
        turns = [(ahmp, AHMP_LABEL, a, clocks[0]), (ablation, ASTAR, b, clocks[1])]
        for planner, label, out, clock in (turns if rng.random() < 0.5 else turns[::-1]):
            clock.active = True
            out.append(ahmp_leg(planner, label, i, s, g))
            clock.active = False
    return a, b


def run_size(args: argparse.Namespace, samples: int, mode: str) -> dict[str, Any]:
    """Every workload and run at one roadmap size and mode."""
    ctx = ex.load_uvms_problem()
    home, tank_goals = ex.load_tank_goals()
    n_goals, w1_cycles, w2_rounds, w3_n = (5, 3, 1, 5) if args.smoke else (10, 10, 3, 10)
    goals = tank_goals[:n_goals]
    rm, build_s = load_roadmap(ctx, samples, args.seed, args.k, args.cache_dir, mode)
    rss_mb = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0
    rm_opts = RoadmapOptions(max_samples=samples, seed=args.seed, k_neighbors=args.k)
    shared = _Shared(rm, rm_opts, mode)
    opts = replace(ex.AHMP_BENCH_OPTIONS, connect_k=args.connect_k)
    abl_k = args.ablation_connect_k
    # what OMPL's untimed setup() prepares (AHMP.setup): the compiled search, the k-d tree, the
    # motion certificate; then one untimed query of the ablation
    search.warm()
    rm.prepare()
    ctx.motions.prepare()
    make_planner(ctx, shared, opts, ablation=True).query(home, tank_goals[2])
    out: dict[str, Any] = {"samples": samples, "mode": mode, "n_vertices": rm.n_vertices, "n_edges": rm.n_edges,
                           "build_s": build_s, "rss_mb": rss_mb, "workloads": {}, "tune": {}}
    w2 = ex.workload_w2(ctx, shared, home, goals, args.seed, rounds=w2_rounds)  # type: ignore[arg-type]
    if args.tune:
        out["tune"] = tune_ablation(ctx, shared, opts, w2, args.tune)
        abl_k = min(out["tune"], key=lambda k: out["tune"][k]["mean_s"] if out["tune"][k]["success"] == 1 else math.inf)
        print(f"  {samples}: ablation fastest at connect_k {abl_k} (W2 means: "
              + ", ".join(f"k {k} {1e3 * v['mean_s']:.2f} ms ({100 * v['success']:.0f}%)" for k, v in out["tune"].items())
              + ")", flush=True)
    out["ablation_connect_k"] = abl_k
    workloads = [
        ex.workload_w1(home, goals, cycles=w1_cycles),
        w2,
        ex.workload_w3(ctx, shared, home, goals, args.seed + 1, n=w3_n, options=opts),  # type: ignore[arg-type]
    ]
    gc.collect()
    gc.freeze()
    for w in workloads:
        if w.name not in args.workloads:
            continue
        legs_a: list[Leg] = []
        legs_b: list[Leg] = []
        clocks = (PhaseClock(), PhaseClock())
        invalid = 0
        for _run in range(args.runs):
            planner = make_planner(ctx, shared, opts)
            ablation = make_planner(ctx, shared, replace(opts, connect_k=abl_k), ablation=True)
            if args.phases:
                clocks[0].wrap(planner)
                clocks[1].wrap(ablation)
            for s, g in legs_of(w.start, w.train_goals):
                planner.query(s, g)
                ablation.query(s, g)  # untimed: the same edge verdicts and connections as AHMP's
            # between the training and the timed legs (as between a robot's tasks), the one-off work
            # of what was learned: with the network on, the cached paths' clearance features
            planner.prepare()
            ablation.prepare()
            # the trained planners live on, as in a long-running planner process: out of the
            # cyclic collector's full passes, which would otherwise land in random timed legs
            gc.collect()
            gc.freeze()
            a, b = interleave(planner, ablation, w.test_start, w.goals, clocks)
            legs_a += a
            legs_b += b
            invalid += sum(1 for r in a + b if r.path is not None and not ctx.path_is_valid(r.path))
        n = len(legs_a)
        ratio = ex.time_ratios(legs_b, legs_a)
        out["workloads"][w.name] = {
            "legs": n,
            "ahmp_mean_s": float(np.mean([r.time_s for r in legs_a])),
            "ablation_mean_s": float(np.mean([r.time_s for r in legs_b])),
            "ratio": ratio,
            "success_ahmp": sum(r.status.solved for r in legs_a) / n,
            "success_ablation": sum(r.status.solved for r in legs_b) / n,
            "invalid": invalid,
            "rel_cost_median": ex.summarize_legs(legs_a, legs_b)["rel_cost_median"],
            "rel_cost_max": ex.summarize_legs(legs_a, legs_b)["rel_cost_max"],
            "sources": dict(_count(r.source.value if r.source else "unsolved" for r in legs_a)),
            "phases_ms": {"ahmp": {k: 1e3 * v / n for k, v in clocks[0].totals.items()},
                          "ablation": {k: 1e3 * v / n for k, v in clocks[1].totals.items()}},
        }
    gc.unfreeze()
    return out


def _count(items: Any) -> dict[str, int]:
    out: dict[str, int] = defaultdict(int)
    for x in items:
        out[x] += 1
    return out


def tune_ablation(ctx: Any, shared: _Shared, opts: Any, w2: Any, ks: list[int]) -> dict[int, dict[str, float]]:
    """Mean W2 leg time and success of the ablation for each ``connect_k`` in ``ks`` (interleaved)."""
    times: dict[int, list[float]] = {k: [] for k in ks}
    ok: dict[int, int] = {k: 0 for k in ks}
    planners = {k: make_planner(ctx, shared, replace(opts, connect_k=k), ablation=True) for k in ks}
    for i, (s, g) in enumerate(legs_of(w2.test_start, w2.goals)):
        order = ks if i % 2 == 0 else ks[::-1]
        for k in order:
            leg = ahmp_leg(planners[k], ASTAR, i, s, g)
            times[k].append(leg.time_s)
            ok[k] += int(leg.status.solved)
    n = len(w2.goals)
    return {k: {"mean_s": float(np.mean(times[k])), "success": ok[k] / n} for k in ks}


def print_size(r: dict[str, Any], phases: bool) -> None:
    """The rows of one size."""
    for name, w in r["workloads"].items():
        q = w["ratio"]
        print(f"| {r['samples']} {r['mode']} | {name} | {w['legs']} | {1e3 * w['ahmp_mean_s']:.2f} | {1e3 * w['ablation_mean_s']:.2f} "
              f"| {q['mean']:.2f}x [{q['mean_lo']:.2f}, {q['mean_hi']:.2f}] | {q['median']:.2f}x "
              f"| {100 * w['success_ahmp']:.0f}% / {100 * w['success_ablation']:.0f}% | {w['invalid']} "
              f"| {w['rel_cost_median']:.3f}, {w['rel_cost_max']:.3f} "
              f"| {'/'.join(str(w['sources'].get(k, 0)) for k in ('reuse', 'direct', 'highway', 'search'))} |")
    if phases:
        for name, w in r["workloads"].items():
            for who in ("ahmp", "ablation"):
                ph = w["phases_ms"][who]
                print(f"    phases {r['samples']} {name} {who:8s} ms/leg: "
                      + ", ".join(f"{k.strip('_')} {ph[k]:.2f}" for k in PHASES if k in ph), flush=True)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--samples", default="10000,30000", help="roadmap sizes, comma-separated (default 10000,30000)")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--roadmap", default="eager", help="roadmap modes, comma-separated: eager, lazy (default eager)")
    ap.add_argument("--k", type=int, default=10, help="PRM neighbours per milestone (default 10)")
    ap.add_argument("--connect-k", type=int, default=ex.AHMP_BENCH_OPTIONS.connect_k, help="AHMP's connect_k")
    ap.add_argument("--ablation-connect-k", type=int, default=ex.AHMP_BENCH_OPTIONS.connect_k,
                    help="the ablation's connect_k (see --tune)")
    ap.add_argument("--tune", default="", help="connect_k values to try for the ablation on W2 first (e.g. 3,5,10)")
    ap.add_argument("--runs", type=int, default=1, help="fresh planners per workload (legs pooled; default 1)")
    ap.add_argument("--phases", action="store_true", help="time the planner phases")
    ap.add_argument("--cache-dir", type=Path, default=Path("/tmp/ahmp_scaling"), help="roadmap cache (.npz)")
    ap.add_argument("--smoke", action="store_true", help=f"{SMOKE_SAMPLES} samples, short workloads, seconds")
    ap.add_argument("--workloads", default="W1,W2,W3", help="workloads to run (default W1,W2,W3)")
    ap.add_argument("--json", type=Path, default=None)
    args = ap.parse_args(argv)
    logging.basicConfig(level=logging.WARNING, format="%(levelname)s %(name)s: %(message)s")
    ou.setLogLevel(ou.LOG_WARN)
    sizes = [SMOKE_SAMPLES] if args.smoke else [int(x) for x in args.samples.split(",") if x]
    args.tune = [int(x) for x in args.tune.split(",") if x]
    args.workloads = [x.strip() for x in args.workloads.split(",") if x.strip()]
    print(f"load: {' '.join(Path('/proc/loadavg').read_text().split()[:3])}; AHMP connect_k {args.connect_k}", flush=True)
    results = []
    print("| milestones | workload | legs | AHMP mean ms | ablation mean ms | ablation / AHMP mean [90% CI] | median "
          "| success AHMP / abl. | invalid | AHMP cost / optimum median, max | AHMP reuse/direct/highway/search |")
    print("|---|---|---|---|---|---|---|---|---|---|---|", flush=True)
    modes = [m.strip() for m in args.roadmap.split(",") if m.strip()]
    for n, mode in ((n, m) for n in sizes for m in modes):
        r = run_size(args, n, mode)
        results.append(r)
        print_size(r, args.phases)
        print(f"    {n} {mode}: {r['n_vertices']} milestones, {r['n_edges']} edges, build {r['build_s']:.1f} s, "
              f"peak RSS {r['rss_mb']:.0f} MB, ablation connect_k {r['ablation_connect_k']}", flush=True)
    if args.json is not None:
        args.json.write_text(json.dumps({"command": " ".join(sys.argv), "results": results}, indent=1, default=float))
    return 0


if __name__ == "__main__":
    sys.exit(main())
