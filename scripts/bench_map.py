"""Benchmark: a 100k-point map update and the re-validation it triggers, local repair vs a full reset.

    python scripts/bench_map.py --samples 30000 --trials 10 --store /tmp/bench_map.db --verify

Set-up (not timed): the UVMS in the shipped tank (primitives), an AHMP roadmap of ``--samples``
milestones (kept in ``--store`` so reruns skip the build), a sonar-like scan of the tank's walls
and floor as a point-cloud map (scripts/make_tank_cloud.py's sampler) and two AHMP planners on
that roadmap, each with an HMS trained by planning the tank's goal legs. Each trial then takes in
one scan of ``--points`` points (the static walls and floor, plus a new object: a blob of
``--blob`` points at a random place in the arm's workspace; ``mode="replace"``, so the previous
trial's object is cleared) and both planners replan the HMS's legs in turn: one with the local
repair, one after a full reset (``AHMP.invalidate()``: every edge unknown, every primitive
re-checked and re-measured: the path every non-map change takes). Timed per trial: the update
(``Scene.update_map``: voxels, changed cells, the checkers' octree rebuild; shared by both) and
each planner's re-validation (the carry of roadmap flags, primitives and clearances plus the
replanned legs' lazy re-checks and features). Reported: median, p95 and mean ms, the time in
clearance queries, edge slots and primitives re-checked vs all, the ratios full / local of the
median and mean re-validation, and (``--verify``, outside the timed part) the number of replanned
paths that are invalid on the exact geometry (python-fcl).
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np

from ahmp_ompl.bench.problem import load_tank_goals
from ahmp_ompl.collision import CollisionChecker
from ahmp_ompl.octomap import pose_from_xyz_quat
from ahmp_ompl.planner import AHMP, AHMPOptions
from ahmp_ompl.roadmap.validity import UNKNOWN
from ahmp_ompl.space import load_problem, seed_ompl

sys.path.insert(0, str(Path(__file__).resolve().parent))
from make_tank_cloud import DEFAULT_SENSOR, make_cloud  # noqa: E402

#: Boxes (world frame, m) where a trial's new object appears: ``workspace`` in front of the hull,
#: where the arm works (most motions pass near it), ``tank`` anywhere in the water.
BLOB_BOXES = {
    "workspace": ((0.15, -0.45, 0.2), (0.65, 0.45, 1.3)),
    "tank": ((-1.6, -1.4, 0.1), (1.6, 1.4, 2.3)),
}


def _deadline(seconds: float) -> Any:
    end = time.perf_counter() + seconds
    return lambda: time.perf_counter() >= end


def _pct(values: list[float], q: float) -> float:
    return float(np.percentile(np.asarray(values) * 1e3, q)) if values else float("nan")


#: Seconds spent in the exact checker's clearance queries so far (:func:`_time_clearance`).
_CLEARANCE_S = [0.0]


def _time_clearance(checker: Any) -> None:
    """Count the time of ``checker.clearance`` calls in :data:`_CLEARANCE_S`."""
    inner = checker.clearance

    def timed(*args: Any, **kwargs: Any) -> float:
        t = time.perf_counter()
        try:
            return float(inner(*args, **kwargs))
        finally:
            _CLEARANCE_S[0] += time.perf_counter() - t

    checker.clearance = timed


def _clearance_seconds() -> float:
    return _CLEARANCE_S[0]


def _static_scan(scene: Any, n: int, seed: int) -> np.ndarray:
    """About ``n`` points of the tank's walls and floor (no pipe or block), world frame."""
    from ahmp_ompl.scene import Scene

    walls = Scene([o for o in scene if o.name.startswith(("wall", "floor"))], name="walls")
    pts = make_cloud(walls, sensor=pose_from_xyz_quat(DEFAULT_SENSOR), spacing=0.03, noise=0.0, dropout=0.0,
                     seed=seed)
    rng = np.random.default_rng(seed)
    return pts[rng.choice(len(pts), size=min(n, len(pts)), replace=False)]


def _planner(ctx: Any, rm: Any, args: argparse.Namespace) -> AHMP:
    planner = AHMP(ctx.si, AHMPOptions(max_samples=args.samples, seed=args.seed), context=ctx)
    planner.use_roadmap(rm)
    return planner


def _summary(t: dict[str, list[float]], stale: list[float], prim_re: list[float], solved: int, invalid: int | None,
             ) -> dict[str, Any]:
    reval, upd = t["revalidate"], t["update"]
    total = [a + b for a, b in zip(upd, reval, strict=True)]
    return {
        "update_ms_median": round(_pct(upd, 50), 1), "update_ms_p95": round(_pct(upd, 95), 1),
        "revalidate_ms_median": round(_pct(reval, 50), 1), "revalidate_ms_p95": round(_pct(reval, 95), 1),
        "revalidate_ms_mean": round(float(np.mean(reval)) * 1e3, 1),
        "total_ms_median": round(_pct(total, 50), 1), "total_ms_p95": round(_pct(total, 95), 1),
        "clearance_ms_median": round(_pct(t["clearance"], 50), 1),
        "edge_slots_marked_for_recheck_median": float(np.median(stale)),
        "primitives_rechecked_median": float(np.median(prim_re)),
        "solved": solved, "invalid_paths": invalid,
    }


def run(args: argparse.Namespace) -> dict[str, Any]:
    seed_ompl(args.seed + 1)
    problem = load_problem()
    ctx, scene = problem.context, problem.context.scene
    _time_clearance(ctx.exact_checker)
    t0 = time.perf_counter()
    builder = AHMP(ctx.si, AHMPOptions(max_samples=args.samples, seed=args.seed, store=args.store), context=ctx)
    rm = builder.ensure_roadmap()  # cached in the store; the timed planners have no store (no writes)
    build_s = time.perf_counter() - t0
    # one planner per mode, trained alike, answering the same scans in turn (machine load hits both)
    planners = {"local": _planner(ctx, rm, args), "full": _planner(ctx, rm, args)}
    rng = np.random.default_rng(args.seed)
    static = _static_scan(scene, args.points - args.blob, args.seed)
    scene.update_map(static)
    home, goals = problem.home, load_tank_goals()[1]
    legs = [(home, np.asarray(g)) for g in goals] + [
        (np.asarray(goals[i]), np.asarray(goals[(i + 1) % len(goals)])) for i in range(len(goals))
    ]
    for planner in planners.values():
        for s, g in legs:  # train the HMS (and re-validate after adding the map: not timed)
            planner.query(s, g, ptc=_deadline(args.time))
        planner.map_repair.roadmap_sweep(rm)  # the swept boxes: once per roadmap (timed apart)
    local = planners["local"]
    t_sweep = time.perf_counter()
    local.map_repair.clear()
    local.map_repair.roadmap_sweep(rm)
    sweep_s = time.perf_counter() - t_sweep
    judge = CollisionChecker(ctx.robot, scene, ctx.checker.options.verifier("fcl"), reference=ctx.checker.reference)
    out: dict[str, Any] = {"samples": rm.n_vertices, "edge_slots": int(rm.indices.size), "legs": len(legs),
                           "trials": args.trials, "points": args.points, "blob": args.blob,
                           "blob_region": args.blob_region, "roadmap_s": round(build_s, 1),
                           "sweep_boxes_s": round(sweep_s, 2),
                           "primitives": {m: len(p.hms) for m, p in planners.items()}}
    times = {m: {"update": [], "revalidate": [], "clearance": []} for m in planners}
    stale: dict[str, list[float]] = {m: [] for m in planners}
    prim_re: dict[str, list[float]] = {m: [] for m in planners}
    solved = dict.fromkeys(planners, 0)
    invalid = dict.fromkeys(planners, 0)
    for _ in range(args.trials):
        lo, hi = (np.asarray(v) for v in BLOB_BOXES[args.blob_region])
        centre = lo + (hi - lo) * rng.random(3)
        blob = centre + rng.normal(0.0, 0.04, (args.blob, 3))
        scan = np.vstack([static, blob])
        t = time.perf_counter()
        scene.update_map(scan, mode="replace")
        ctx.checker.sync()
        ctx.exact_checker.sync()
        t_upd = time.perf_counter() - t
        for mode, planner in planners.items():  # the same update, re-validated both ways
            before = dict(planner.map_repair.stats)
            t = time.perf_counter()
            if mode == "full":
                planner.invalidate()
            validity = planner.roadmap_validity()
            assert validity is not None
            unknown = float((validity.edge == UNKNOWN).sum())  # before the queries check any
            reval, clear, paths = time.perf_counter() - t, 0.0, []
            for s, g in legs:
                if not (ctx.checker.is_valid(s) and ctx.checker.is_valid(g)):
                    continue
                calls0 = _clearance_seconds()
                t = time.perf_counter()
                res = planner.query(s, g, ptc=_deadline(args.time))
                reval += time.perf_counter() - t
                clear += _clearance_seconds() - calls0
                if res.solved:
                    paths.append(res.path)
            # the independent re-check, outside the timed re-validation
            solved[mode] += len(paths)
            if args.verify:
                invalid[mode] += sum(judge.first_invalid_segment(p, 0.004) is not None for p in paths)
            times[mode]["update"].append(t_upd)
            times[mode]["revalidate"].append(reval)
            times[mode]["clearance"].append(clear)
            st = planner.map_repair.stats
            stale[mode].append(st.get("edges_stale", 0) - before.get("edges_stale", 0) if mode == "local" else unknown)
            prim_re[mode].append(st.get("primitives_rechecked", 0) - before.get("primitives_rechecked", 0))
    for mode in planners:
        out[mode] = _summary(times[mode], stale[mode], prim_re[mode], solved[mode],
                             invalid[mode] if args.verify else None)
    rl, rf = times["local"]["revalidate"], times["full"]["revalidate"]
    out["full_over_local"] = {"revalidate_median": round(float(np.median(rf) / np.median(rl)), 2),
                              "revalidate_mean": round(float(np.mean(rf) / np.mean(rl)), 2),
                              "trials": args.trials}
    return out


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--samples", type=int, default=10000, help="roadmap milestones (default 10000)")
    ap.add_argument("--trials", type=int, default=20, help="updates per mode (default 20)")
    ap.add_argument("--points", type=int, default=100_000, help="points per scan (default 100000)")
    ap.add_argument("--blob", type=int, default=2000, help="points of the new object per scan (default 2000)")
    ap.add_argument("--blob-region", choices=tuple(BLOB_BOXES), default="workspace",
                    help="where the new object appears (default workspace)")
    ap.add_argument("--store", type=Path, default=Path("bench_map.db"), help="experience store (roadmap cache)")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--time", type=float, default=2.0, help="time limit per replanned leg, s (default 2)")
    ap.add_argument("--verify", action="store_true", help="re-check every replanned path (fcl, exact)")
    ap.add_argument("--json", type=Path, default=None, help="write the result here")
    ap.add_argument("--smoke", action="store_true", help="a run of seconds with tiny sizes (CI: the script works; no figures)")
    args = ap.parse_args(argv)
    if args.smoke:
        from _smoke import SMOKE_SAMPLES, smoke_dir  # noqa: PLC0415 - scripts/ helper

        args.samples, args.trials, args.points, args.blob = SMOKE_SAMPLES, 1, 5000, 200
        args.store = smoke_dir() / "bench_map.db"
    from ompl import util as ou

    ou.setLogLevel(ou.LOG_WARN)
    res = run(args)
    text = json.dumps(res, indent=1)
    print(text)
    if args.json is not None:
        args.json.write_text(text + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
