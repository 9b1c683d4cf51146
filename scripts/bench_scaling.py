#!/usr/bin/env python
"""The motion memory against its ablation, per roadmap size: W1/W2/W3 with a phase table.

For each roadmap size (``--samples``; ``--robot uvms``: the 5-D UVMS in the tank, ``--robot
wholebody``: the 8-D whole-body UVMS, vehicle x, y, heave, yaw + arm; one roadmap per size and mode,
built once and cached in ``--cache-dir``), the three query workloads of
``scripts/bench_queries.py`` (W1 repeated goals, W2 the paper's protocol, W3 far goals) are
answered by AHMP and by its ablation (the same planner, roadmap, compiled search and motion
checks with the HMS off: ``ahmp_ompl.bench.make_ablation``), taking turns leg by leg (the order
alternates, so machine load hits both alike). The ablation is the paper's "PRM + A*"; its
``connect_k`` (``--ablation-connect-k``) should be the one that makes it fastest at 100 %
success (``--tune`` measures W2 for several values first and takes the fastest); ``--tune``
tunes AHMP the same way on the same grid and legs (after its training legs), unless
``--no-tune-ahmp`` keeps it at ``--connect-k``. On W1 the first visits (each goal's first leg,
and the first leg from the last goal back to the first) are reported apart, with the cap they
put on the ratio of the means if every other leg cost AHMP nothing.

On the whole body the ten shipped goals (``urdf/scenes/tank_wholebody_goals.yaml``, out of the
arm's reach from home, two beside the pipe and the block) are visited in an order in which each
goal's straight motion from the one before collides where one exists (:func:`search_order`), and
W2's new goals are drawn so that the straight motion from the goal before collides where a few
tries find one (:func:`workload_w2_search`): the legs need the roadmap, not the direct motion (the
sources column counts those that remain direct).

Builds (``--builds``): each size and mode is built in a fresh process that reports its wall and
CPU time, its peak RSS above the process's start (``ru_maxrss``; per milestone), and the time to
save the roadmap to an experience store and to load it back in another fresh process (``PlannerStore.load``:
what a planner opening the store pays).

``--ompl-prm`` adds OMPL's ``og.PRM`` as a second baseline (interleaved with the other two at a
drawn place per leg; on the eager roadmap of the seed, made by replay, untimed).

Reported per size and workload: build time, mean query times, ablation / AHMP ratio of
the means with a 90 % paired-bootstrap interval (``ahmp_ompl.bench.time_ratios``), success and
invalid paths (every path re-checked densely with ``PlanningContext.path_is_valid``), and with
``--phases`` the mean time per leg of each planner phase (reuse lookup, direct motion, off-ramp
choice, highway ramps, corner shortcuts, search: connections + A*, caching) — phases nest
(``ramp`` includes the searches it runs), so they do not sum to the total.

Usage: PYTHONPATH=$PWD python scripts/bench_scaling.py [--samples 10000,30000] [--roadmap eager,lazy]
       [--robot uvms|wholebody] [--builds] [--ompl-prm] [--smoke] [--phases] [--runs 3] [--ablation-connect-k 5]
       [--connect-k 5] [--tune 3,5,10] [--json OUT]
"""

from __future__ import annotations

import argparse
import gc
import json
import logging
import math
import os
import resource
import subprocess
import sys
import tempfile
import time
from collections import defaultdict
from collections.abc import Callable
from dataclasses import replace
from pathlib import Path
from typing import Any

import numpy as np
from ompl import util as ou

from ahmp_ompl import bench as ex
from ahmp_ompl.bench.planners import ahmp_leg, legs_of, ompl_prm_leg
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


def _cache_file(cache: Path | None, robot: str, samples: int, seed: int, k: int, mode: str) -> Path | None:
    tag = "" if mode == "eager" else f"_{mode}"
    name = "uvms" if robot == "uvms" else robot  # the 5-D caches keep their names
    return None if cache is None else cache / f"{name}_{samples}_s{seed}_k{k}{tag}.npz"


def build_roadmap(ctx: Any, samples: int, seed: int, k: int, mode: str) -> Roadmap:
    """The seeded roadmap of ``samples`` milestones (eager: the batched build, every edge checked;
    lazy: :func:`~ahmp_ompl.roadmap.lazy_builder.build_lazy_roadmap`)."""
    from ahmp_ompl.roadmap.batch import build_roadmap_batched  # noqa: PLC0415 - numba: not at import
    from ahmp_ompl.roadmap.lazy_builder import build_lazy_roadmap  # noqa: PLC0415

    options = RoadmapOptions(max_samples=samples, seed=seed, k_neighbors=k)
    if mode == "lazy":
        return build_lazy_roadmap(ctx, options)
    builder = build_roadmap_batched(ctx, options)
    assert builder is not None and builder.roadmap is not None
    return builder.roadmap


def load_roadmap(ctx: Any, samples: int, seed: int, k: int, cache: Path | None, mode: str = "eager",
                 robot: str = "uvms") -> tuple[Roadmap, float]:
    """The roadmap of :func:`build_roadmap`, cached as ``.npz`` in ``cache``; returns it and its
    build time (s; measured when it was built)."""
    file = _cache_file(cache, robot, samples, seed, k, mode)
    if file is not None and file.is_file():
        data = dict(np.load(file))
        build_s = float(data.pop("build_s"))
        return Roadmap.from_arrays(data), build_s
    t0 = time.perf_counter()
    rm = build_roadmap(ctx, samples, seed, k, mode)
    build_s = time.perf_counter() - t0
    if file is not None:
        file.parent.mkdir(parents=True, exist_ok=True)
        np.savez(file, build_s=np.float64(build_s), **rm.to_arrays())
    return rm, build_s


def _rss_kb() -> int:
    return int(resource.getrusage(resource.RUSAGE_SELF).ru_maxrss)


def build_child(robot: str, samples: int, seed: int, k: int, mode: str, store_dir: str) -> dict[str, Any]:
    """In this (fresh) process: build the roadmap (warm-up build of 200 milestones first: the
    kernels load), measure it, save it to a store in ``store_dir``; the store's load is timed by
    :func:`load_child` in another process."""
    from ahmp_ompl.ahmp.persistence import PlannerStore, problem_fingerprint  # noqa: PLC0415

    ctx = ex.load_uvms_problem(robot=robot)
    build_roadmap(ctx, 200, seed, k, mode)
    rss0 = _rss_kb()
    c0, t0 = time.process_time(), time.perf_counter()
    rm = build_roadmap(ctx, samples, seed, k, mode)
    wall, cpu = time.perf_counter() - t0, time.process_time() - c0
    peak = _rss_kb()
    arrays_bytes = sum(a.nbytes for a in rm.to_arrays().values())
    path = Path(store_dir) / f"{robot}_{samples}_{mode}.ahmp"
    store = PlannerStore(path, problem_fingerprint(ctx.si, ctx), None)
    t1 = time.perf_counter()
    store.save_roadmap(rm, {"max_samples": samples, "k_neighbors": k, "seed": seed, "n_vertices": rm.n_vertices,
                            "n_edges": rm.n_edges, "complete": rm.complete, "roadmap_mode": mode, "resume": None})
    save_s = time.perf_counter() - t1
    store.close()
    return {"robot": robot, "samples": samples, "mode": mode, "n_vertices": rm.n_vertices, "n_edges": rm.n_edges,
            "build_s": wall, "build_cpu_s": cpu, "peak_rss_mb": (peak - rss0) / 1024.0,
            "rss_bytes_per_milestone": 1024.0 * (peak - rss0) / rm.n_vertices,
            "array_bytes_per_milestone": arrays_bytes / rm.n_vertices, "store_save_s": save_s,
            "store_mb": path.stat().st_size / 1e6, "store": str(path), "load": os.getloadavg()[0]}


def load_child(robot: str, store: str) -> dict[str, Any]:
    """In this (fresh) process: open the store and load its roadmap as a planner does (timed)."""
    from ahmp_ompl.ahmp.persistence import PlannerStore, problem_fingerprint  # noqa: PLC0415

    ctx = ex.load_uvms_problem(robot=robot)
    fp = problem_fingerprint(ctx.si, ctx)
    c0, t0 = time.process_time(), time.perf_counter()
    loaded = PlannerStore(store, fp, None).load()
    dt, cpu = time.perf_counter() - t0, time.process_time() - c0
    assert loaded.roadmap is not None
    return {"store_load_s": dt, "store_load_cpu_s": cpu, "n_vertices": loaded.roadmap.n_vertices}


def _child(*argv: str) -> dict[str, Any]:
    proc = subprocess.run([sys.executable, __file__, *argv], capture_output=True, text=True, check=False,
                          env={**os.environ, "PYTHONPATH": os.pathsep.join(sys.path)})
    if proc.returncode != 0:
        raise RuntimeError(f"child {' '.join(argv)} failed: {proc.stderr[-2000:]}")
    return json.loads(proc.stdout.strip().splitlines()[-1])  # type: ignore[no-any-return]


def measure_builds(args: argparse.Namespace, sizes: list[int], modes: list[str]) -> list[dict[str, Any]]:
    """Build time, CPU time, peak RSS and store save / load times per size and mode, each build
    in a fresh process and each load in another one; prints one table row per build."""
    print("| robot | milestones | mode | edges | build wall s | build CPU s | peak RSS MB (B / milestone) "
          "| arrays B / milestone | store save s | store MB | store load s, wall (CPU), new process | load avg |")
    print("|---|---|---|---|---|---|---|---|---|---|---|---|", flush=True)
    out = []
    with tempfile.TemporaryDirectory(prefix="ahmp_scaling_store_") as tmp:
        for n in sizes:
            for mode in modes:
                b = _child("--build-child", args.robot, str(n), str(args.seed), str(args.k), mode, tmp)
                got = [_child("--load-child", args.robot, b["store"]) for _ in range(args.runs)]
                loads = [x["store_load_s"] for x in got]
                b["store_load_s"], b["store_load_cpu_s"] = loads, [x["store_load_cpu_s"] for x in got]
                Path(b["store"]).unlink()
                out.append(b)
                print(f"| {args.robot} | {n} | {mode} | {b['n_edges']} | {b['build_s']:.2f} | {b['build_cpu_s']:.2f} "
                      f"| {b['peak_rss_mb']:.0f} ({b['rss_bytes_per_milestone']:.0f}) | {b['array_bytes_per_milestone']:.0f} "
                      f"| {b['store_save_s']:.2f} | {b['store_mb']:.0f} | "
                      + ", ".join(f"{x:.3f} ({c:.3f})" for x, c in zip(loads, b["store_load_cpu_s"], strict=True))
                      + f" | {b['load']:.1f} |", flush=True)
    return out


#: Reachable candidates drawn per W2 goal of the whole body while looking for one whose straight
#: motion from the previous goal collides (:func:`workload_w2_search`); past it the last one is taken.
W2_DETOUR_TRIES = 20


def workload_w2_search(ctx: Any, shared: _Shared, start: np.ndarray, train_goals: np.ndarray, seed: int,
                       rounds: int) -> Any:
    """W2 (:func:`ahmp_ompl.bench.workload_w2`: train on ``train_goals`` x 2, then ``rounds``
    rounds of new goals 0.3-0.5 from the trained ones, same order) with each new goal's straight
    motion from the one before in collision where one of :data:`W2_DETOUR_TRIES` reachable
    candidates near its trained goal allows it (near some trained goals every free one is
    reached straight): the whole-body goal set on which the legs need the roadmap (the sources
    column counts the direct ones that remain)."""
    train = np.tile(train_goals, (2, 1))
    prev = train[-1]
    new = []
    for i in range(rounds * len(train_goals)):
        q = prev
        for t in range(W2_DETOUR_TRIES):
            q = ex.sample_goals(ctx, 1, seed * 100_003 + i * W2_DETOUR_TRIES + t, near=train_goals[i % len(train_goals)][None, :],
                                radius=(0.3, 0.5), roadmap=shared.roadmap, home=start)[0]
            if not ctx.si.checkMotion(ctx.state(prev), ctx.state(q)):
                break
        new.append(q)
        prev = q
    return ex.Workload("W2", start, train, np.array(new), f"W2 with straight motions between goals in collision "
                       f"where found ({len(new)} new goals)", seed)


def search_order(ctx: Any, start: np.ndarray, goals: np.ndarray) -> np.ndarray:
    """``goals`` reordered so that each goal's straight motion from the one before (the first:
    from ``start``) collides wherever an unvisited goal allows it (the nearest such goal next;
    otherwise the nearest goal): legs that need a roadmap search, not the direct motion."""
    left = list(range(len(goals)))
    order: list[int] = []
    here = np.asarray(start, dtype=float)
    while left:
        dist = [float(np.linalg.norm(goals[i] - here)) for i in left]
        by_dist = [left[j] for j in np.argsort(dist)]
        blocked = [i for i in by_dist if not ctx.path_is_valid(np.stack([here, goals[i]]))]
        nxt = blocked[0] if blocked else by_dist[0]
        order.append(nxt)
        left.remove(nxt)
        here = goals[nxt]
    return goals[order]


def interleave(ahmp: AHMP, ablation: AHMP, start: np.ndarray, goals: np.ndarray, clocks: tuple[PhaseClock, PhaseClock],
               ompl: tuple[Any, Any] | None = None) -> tuple[list[Leg], list[Leg], list[Leg]]:
    """AHMP and the ablation answer the same legs in turn; which goes first is drawn per leg
    (seeded): a fixed alternation lines up with workloads whose legs alternate in kind (W2's
    direct and highway legs), and the second planner on a leg finds shared caches warm. With
    ``ompl`` (the shared roadmap holding OMPL's ``og.PRM``, the context) OMPL's PRM answers each
    leg too, at a drawn place among the three. Returns the (AHMP, ablation, OMPL PRM) legs."""
    a: list[Leg] = []
    b: list[Leg] = []
    c: list[Leg] = []
    rng = np.random.default_rng(ORDER_SEED)
    for i, (s, g) in enumerate(legs_of(start, goals)):
        turns: list[Callable[[], None]] = []
        for planner, label, out, clock in ((ahmp, AHMP_LABEL, a, clocks[0]), (ablation, ASTAR, b, clocks[1])):
            def run(planner: AHMP = planner, label: str = label, out: list[Leg] = out, clock: PhaseClock = clock,
                    i: int = i, s: np.ndarray = s, g: np.ndarray = g) -> None:
                clock.active = True
                out.append(ahmp_leg(planner, label, i, s, g))
                clock.active = False
            turns.append(run)
        if ompl is not None:
            turns.append(lambda i=i, s=s, g=g: c.append(ompl_prm_leg(ompl[0], ompl[1], i, s, g)))
        for k in rng.permutation(len(turns)):
            turns[int(k)]()
    return a, b, c


def ompl_shared(ctx: Any, samples: int, seed: int, k: int) -> Any:
    """OMPL's ``og.PRM`` on the eager roadmap of the seed (``SharedRoadmap.build``: the batched
    build, OMPL's PRM made from it by replay when first used; OMPL 2.0.1's wheel has no LazyPRM,
    so on a lazy run OMPL's PRM answers from the eager roadmap of the same milestones)."""
    shared = ex.SharedRoadmap.build(ctx, RoadmapOptions(max_samples=samples, seed=seed, k_neighbors=k))
    _ = shared.prm  # the replay into og.PRM now, untimed
    return shared


def run_size(args: argparse.Namespace, samples: int, mode: str) -> dict[str, Any]:
    """Every workload and run at one roadmap size and mode."""
    ctx = ex.load_uvms_problem(robot=args.robot)
    home, tank_goals = ex.load_tank_goals(robot=args.robot)
    n_goals, w1_cycles, w2_rounds, w3_n = (5, 3, 1, 5) if args.smoke else (10, 10, 3, 10)
    goals = tank_goals[:n_goals]
    if args.robot != "uvms":
        goals = search_order(ctx, home, goals)
    rm, build_s = load_roadmap(ctx, samples, args.seed, args.k, args.cache_dir, mode, args.robot)
    rss_mb = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0
    rm_opts = RoadmapOptions(max_samples=samples, seed=args.seed, k_neighbors=args.k)
    shared = _Shared(rm, rm_opts, mode)
    opts = base_opts = replace(ex.AHMP_BENCH_OPTIONS, connect_k=args.connect_k)  # base_opts: W3's goal draw
    abl_k = args.ablation_connect_k
    # what OMPL's untimed setup() prepares (AHMP.setup): the compiled search, the k-d tree, the
    # motion certificate; then one untimed query of the ablation
    search.warm()
    rm.prepare()
    ctx.motions.prepare()
    make_planner(ctx, shared, opts, ablation=True).query(home, tank_goals[2])
    ompl = None
    if args.ompl_prm:  # the second baseline: OMPL's og.PRM (one untimed query first)
        ompl = (ompl_shared(ctx, samples, args.seed, args.k), ctx)
        ompl_prm_leg(ompl[0], ctx, 0, home, tank_goals[2])
    out: dict[str, Any] = {"robot": args.robot, "samples": samples, "mode": mode, "n_vertices": rm.n_vertices,
                           "n_edges": rm.n_edges,
                           "build_s": build_s, "rss_mb": rss_mb, "workloads": {}, "tune": {}}
    if args.robot == "uvms":
        w2 = ex.workload_w2(ctx, shared, home, goals, args.seed, rounds=w2_rounds)  # type: ignore[arg-type]
    else:  # the whole body: a goal set that needs search (no scored leg a direct motion)
        w2 = workload_w2_search(ctx, shared, home, goals, args.seed, w2_rounds)
    if args.tune:
        out["tune"] = tune_ablation(ctx, shared, opts, w2, args.tune)
        abl_k = _fastest(out["tune"])
        print(_tune_line("ablation", samples, abl_k, out["tune"]), flush=True)
        if not args.no_tune_ahmp:  # AHMP tuned for itself on the same grid and legs
            out["tune_ahmp"] = tune_ahmp(ctx, shared, opts, w2, args.tune)
            opts = replace(opts, connect_k=_fastest(out["tune_ahmp"]))
            print(_tune_line("AHMP", samples, opts.connect_k, out["tune_ahmp"]), flush=True)
    out["ablation_connect_k"] = abl_k
    out["ahmp_connect_k"] = opts.connect_k
    workloads = [
        ex.workload_w1(home, goals, cycles=w1_cycles),
        w2,
        ex.workload_w3(ctx, shared, home, goals, args.seed + 1, n=w3_n, options=base_opts),  # type: ignore[arg-type]
    ]
    gc.collect()
    gc.freeze()
    for w in workloads:
        if w.name not in args.workloads:
            continue
        legs_a: list[Leg] = []
        legs_b: list[Leg] = []
        legs_c: list[Leg] = []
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
            a, b, c = interleave(planner, ablation, w.test_start, w.goals, clocks, ompl)
            legs_a += a
            legs_b += b
            legs_c += c
            invalid += sum(1 for r in a + b + c if r.path is not None and not ctx.path_is_valid(r.path))
        n = len(legs_a)
        ratio = ex.time_ratios(legs_b, legs_a)
        # W1: the first visits (each goal's first leg and the first leg back from the last goal
        # to the first) against the legs a memory can answer
        first = [i for i, r in enumerate(legs_a) if r.index <= len(goals)] if w.name == "W1" else []
        rest = [i for i in range(n) if i not in set(first)]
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
            "ompl_prm": None if not legs_c else {
                "mean_s": float(np.mean([r.time_s for r in legs_c])), "ratio": ex.time_ratios(legs_c, legs_a),
                "success": sum(r.status.solved for r in legs_c) / n},
            "first_visits": None if not first else {
                "legs": len(first),
                "ahmp_mean_s": float(np.mean([legs_a[i].time_s for i in first])),
                "ablation_mean_s": float(np.mean([legs_b[i].time_s for i in first])),
                "ahmp_rest_mean_s": float(np.mean([legs_a[i].time_s for i in rest])) if rest else math.nan,
                "ablation_rest_mean_s": float(np.mean([legs_b[i].time_s for i in rest])) if rest else math.nan,
            },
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
    planners = {k: make_planner(ctx, shared, replace(opts, connect_k=k), ablation=True) for k in ks}
    return _tune(planners, w2, ASTAR)


def tune_ahmp(ctx: Any, shared: _Shared, opts: Any, w2: Any, ks: list[int]) -> dict[int, dict[str, float]]:
    """Mean W2 leg time and success of AHMP for each ``connect_k`` in ``ks``: each planner is
    trained on W2's training legs first (untimed, then ``prepare()``), as in the timed runs;
    the test legs are interleaved across the values."""
    planners = {k: make_planner(ctx, shared, replace(opts, connect_k=k)) for k in ks}
    for planner in planners.values():
        for s, g in legs_of(w2.start, w2.train_goals):
            planner.query(s, g)
        planner.prepare()
    return _tune(planners, w2, AHMP_LABEL)


def _tune(planners: dict[int, AHMP], w2: Any, label: str) -> dict[int, dict[str, float]]:
    ks = list(planners)
    times: dict[int, list[float]] = {k: [] for k in ks}
    ok: dict[int, int] = {k: 0 for k in ks}
    for i, (s, g) in enumerate(legs_of(w2.test_start, w2.goals)):
        order = ks if i % 2 == 0 else ks[::-1]
        for k in order:
            leg = ahmp_leg(planners[k], label, i, s, g)
            times[k].append(leg.time_s)
            ok[k] += int(leg.status.solved)
    n = len(w2.goals)
    return {k: {"mean_s": float(np.mean(times[k])), "success": ok[k] / n} for k in ks}


def _fastest(tuned: dict[int, dict[str, float]]) -> int:
    """The ``connect_k`` of the lowest mean leg time among those with 100 % success."""
    return min(tuned, key=lambda k: tuned[k]["mean_s"] if tuned[k]["success"] == 1 else math.inf)


def _tune_line(who: str, samples: int, k: int, tuned: dict[int, dict[str, float]]) -> str:
    return (f"  {samples}: {who} fastest at connect_k {k} (W2 means: "
            + ", ".join(f"k {kk} {1e3 * v['mean_s']:.2f} ms ({100 * v['success']:.0f}%)" for kk, v in tuned.items())
            + ")")


def print_size(r: dict[str, Any], phases: bool) -> None:
    """The rows of one size."""
    for name, w in r["workloads"].items():
        q = w["ratio"]
        print(f"| {r['samples']} {r['mode']} | {name} | {w['legs']} | {1e3 * w['ahmp_mean_s']:.2f} | {1e3 * w['ablation_mean_s']:.2f} "
              f"| {q['mean']:.2f}x [{q['mean_lo']:.2f}, {q['mean_hi']:.2f}] | {q['median']:.2f}x "
              f"| {100 * w['success_ahmp']:.0f}% / {100 * w['success_ablation']:.0f}% | {w['invalid']} "
              f"| {w['rel_cost_median']:.3f}, {w['rel_cost_max']:.3f} "
              f"| {'/'.join(str(w['sources'].get(k, 0)) for k in ('reuse', 'direct', 'highway', 'search'))} |")
    for name, w in r["workloads"].items():
        f = w.get("first_visits")
        if f:
            abl_total = f["ablation_mean_s"] * f["legs"] + f["ablation_rest_mean_s"] * (w["legs"] - f["legs"])
            print(f"    {r['samples']} {name}: {f['legs']} first visits of {w['legs']} legs: AHMP {1e3 * f['ahmp_mean_s']:.2f} ms "
                  f"/ ablation {1e3 * f['ablation_mean_s']:.2f} ms per leg; the other legs AHMP "
                  f"{1e3 * f['ahmp_rest_mean_s']:.3f} ms / ablation {1e3 * f['ablation_rest_mean_s']:.2f} ms; "
                  f"cap of the ratio of means with free reuse {abl_total / (f['ahmp_mean_s'] * f['legs']):.2f}x", flush=True)
    for name, w in r["workloads"].items():
        o = w.get("ompl_prm")
        if o:
            q = o["ratio"]
            print(f"    second baseline {r['samples']} {name}: OMPL og.PRM {1e3 * o['mean_s']:.2f} ms / AHMP "
                  f"{1e3 * w['ahmp_mean_s']:.2f} ms = {q['mean']:.2f}x [{q['mean_lo']:.2f}, {q['mean_hi']:.2f}] "
                  f"(success {100 * o['success']:.0f}%)", flush=True)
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
    ap.add_argument("--no-tune-ahmp", action="store_true",
                    help="with --tune: keep AHMP at --connect-k (default: tune AHMP on the same grid too)")
    ap.add_argument("--runs", type=int, default=1, help="fresh planners per workload (legs pooled; default 1)")
    ap.add_argument("--phases", action="store_true", help="time the planner phases")
    ap.add_argument("--cache-dir", type=Path, default=Path("/tmp/ahmp_scaling"), help="roadmap cache (.npz)")
    ap.add_argument("--smoke", action="store_true", help=f"{SMOKE_SAMPLES} samples, short workloads, seconds")
    ap.add_argument("--workloads", default="W1,W2,W3", help="workloads to run (default W1,W2,W3)")
    ap.add_argument("--robot", default="uvms", choices=("uvms", "wholebody"),
                    help="uvms: the 5-D UVMS (heave + arm); wholebody: 8-D (vehicle x, y, heave, yaw + arm)")
    ap.add_argument("--ompl-prm", action="store_true",
                    help="OMPL's og.PRM as a second baseline, interleaved (on the eager roadmap of the seed)")
    ap.add_argument("--builds", action="store_true",
                    help="measure the builds (fresh process each: time, peak RSS, store save/load) and stop")
    ap.add_argument("--json", type=Path, default=None)
    raw = list(sys.argv[1:] if argv is None else argv)
    if raw and raw[0] in ("--build-child", "--load-child"):  # the fresh processes of --builds
        fn = build_child if raw[0] == "--build-child" else load_child
        conv = [int(raw[2]), int(raw[3]), int(raw[4]), raw[5], raw[6]] if fn is build_child else [raw[2]]
        print(json.dumps(fn(raw[1], *conv), default=float))  # type: ignore[operator]
        return 0
    args = ap.parse_args(raw)
    logging.basicConfig(level=logging.WARNING, format="%(levelname)s %(name)s: %(message)s")
    ou.setLogLevel(ou.LOG_WARN)
    sizes = [SMOKE_SAMPLES] if args.smoke else [int(x) for x in args.samples.split(",") if x]
    args.tune = [int(x) for x in args.tune.split(",") if x]
    args.workloads = [x.strip() for x in args.workloads.split(",") if x.strip()]
    print(f"load: {' '.join(Path('/proc/loadavg').read_text().split()[:3])}; AHMP connect_k {args.connect_k}; "
          f"robot {args.robot}", flush=True)
    modes = [m.strip() for m in args.roadmap.split(",") if m.strip()]
    if args.builds:
        builds = measure_builds(args, sizes, modes)
        if args.json is not None:
            args.json.write_text(json.dumps({"command": " ".join(sys.argv), "builds": builds}, indent=1, default=float))
        return 0
    results = []
    print("| milestones | workload | legs | AHMP mean ms | ablation mean ms | ablation / AHMP mean [90% CI] | median "
          "| success AHMP / abl. | invalid | AHMP cost / optimum median, max | AHMP reuse/direct/highway/search |")
    print("|---|---|---|---|---|---|---|---|---|---|---|", flush=True)
    for n, mode in ((n, m) for n in sizes for m in modes):
        r = run_size(args, n, mode)
        results.append(r)
        print_size(r, args.phases)
        print(f"    {n} {mode}: {r['n_vertices']} milestones, {r['n_edges']} edges, build {r['build_s']:.1f} s, "
              f"peak RSS {r['rss_mb']:.0f} MB, ablation connect_k {r['ablation_connect_k']}, "
              f"AHMP connect_k {r['ahmp_connect_k']}", flush=True)
    if args.json is not None:
        args.json.write_text(json.dumps({"command": " ".join(sys.argv), "results": results}, indent=1, default=float))
    return 0


if __name__ == "__main__":
    sys.exit(main())
