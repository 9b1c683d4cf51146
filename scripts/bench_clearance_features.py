#!/usr/bin/env python
"""First-reuse feature cost: the capped clearance along AHMP's cached paths, with and without the
free-space certificate's clearance bound (alternated in one process, fresh oracle each time;
values must be identical).

Usage: python scripts/bench_clearance_features.py [--samples 3000] [--reps 5]
"""

from __future__ import annotations

import argparse
import time

import numpy as np
import yaml

from ahmp_ompl.bench.problem import load_uvms_problem
from ahmp_ompl.planner import AHMP, AHMPOptions
from ahmp_ompl.resources import data_dir


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--samples", type=int, default=3000)
    ap.add_argument("--reps", type=int, default=5)
    ap.add_argument("--smoke", action="store_true", help="a run of seconds with tiny sizes (CI: the script works; no figures)")
    args = ap.parse_args()
    if args.smoke:
        args.samples, args.reps = 300, 1
    ctx = load_uvms_problem()
    doc = yaml.safe_load((data_dir() / "scenes" / "tank_goals.yaml").read_text())
    planner = AHMP(ctx.si, AHMPOptions(max_samples=args.samples, seed=0), context=ctx)
    current = np.asarray(doc["home"], dtype=float)
    for g in doc["goals"]:
        goal = np.asarray(g, dtype=float)
        planner.query(current, goal)
        current = goal
    prims = list(planner.hms)
    base = planner.clearance
    cap = base.cap(planner.world.version)
    assert cap is not None
    base.variant(cap=cap).path(prims[0].waypoints[:2], prims[0].vertex_ids[:2], None, 0)  # build + load the kernel
    times: dict[str, list[float]] = {"exact": [], "bound": []}
    values: dict[str, list[float]] = {}
    screened = 0
    for _ in range(args.reps):
        for name in times:
            oracle = base.variant(cap=cap, screen=name == "bound")
            t = time.perf_counter()
            v = [oracle.path(p.waypoints, p.vertex_ids, None, 0) for p in prims]
            times[name].append((time.perf_counter() - t) * 1e3)
            assert values.setdefault(name, v) == v
            screened = max(screened, oracle.screened)
    print(f"{len(prims)} cached paths, {sum(len(p.waypoints) for p in prims)} waypoints, cap {cap:.4f} m, "
          f"{screened} samples screened at the cap")
    for name, ts in times.items():
        print(f"{name}: median {np.median(ts):.2f} ms, min {min(ts):.2f} ms over all paths ({len(ts)} runs)")
    print(f"identical values: {values['exact'] == values['bound']}; "
          f"exact / bound (medians): {np.median(times['exact']) / np.median(times['bound']):.2f}x")


if __name__ == "__main__":
    main()
