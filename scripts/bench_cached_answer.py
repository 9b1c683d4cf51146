#!/usr/bin/env python
"""The cost of a cached answer (a repeated query, answered from AHMP's motion memory) in one warm
process, on the roadmap of a store: through ``planner.query`` and through OMPL's
``SimpleSetup.solve(ob.timedPlannerTerminationCondition(1.0))``, for a planner that keeps
everything in memory (``AHMPOptions(roadmap=...)``) and for one backed by the store (each answer
writes the path's use count and the highway weights to it; the store is a copy).

The four ways take turns call by call (``--calls`` each, after two untimed calls that cache the
path), so that changes of machine load hit them alike; mean, median and p95 are reported.

Usage: python scripts/bench_cached_answer.py --store FILE [--samples 30000] [--calls 400]
"""

from __future__ import annotations

import argparse
import gc
import os
import shutil
import sys
import tempfile
import time
from pathlib import Path

#: Budget of one ss.solve (s): generous, a cached answer takes well under a millisecond.
SOLVE_BUDGET_S = 1.0


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--store", type=Path, default=None, help="store holding the roadmap (ahmp roadmap build)")
    ap.add_argument("--samples", type=int, default=30000, help="max_samples the store's roadmap was built with")
    ap.add_argument("--calls", type=int, default=400, help="timed calls per way (default 400)")
    ap.add_argument("--smoke", action="store_true", help="a run of seconds with tiny sizes (CI: the script works; no figures)")
    args = ap.parse_args(argv)
    if args.smoke:
        from _smoke import SMOKE_SAMPLES, smoke_store  # noqa: PLC0415 - scripts/ helper

        args.store, args.samples, args.calls = smoke_store(), SMOKE_SAMPLES, 5
    if args.store is None:
        ap.error("--store is required (or --smoke)")

    import numpy as np  # noqa: PLC0415 - after argument parsing
    from ompl import base as ob  # noqa: PLC0415
    from ompl import geometric as og  # noqa: PLC0415
    from ompl import util as ou  # noqa: PLC0415

    from ahmp_ompl import AHMP, AHMPOptions, load_problem  # noqa: PLC0415
    from ahmp_ompl.ahmp.persistence import problem_fingerprint  # noqa: PLC0415
    from ahmp_ompl.bench import load_tank_goals  # noqa: PLC0415
    from ahmp_ompl.roadmap import Roadmap  # noqa: PLC0415
    from ahmp_ompl.store import ExperienceStore  # noqa: PLC0415

    ou.setLogLevel(ou.LOG_WARN)
    ctx = load_problem().context
    home, goals = load_tank_goals()
    with ExperienceStore(args.store, problem_fingerprint(ctx.si, ctx), create=False) as st:
        stored = st.load_roadmap()
    if stored is None:
        print(f"{args.store} holds no roadmap", file=sys.stderr)
        return 2
    rm = Roadmap.from_arrays(stored[0])
    with tempfile.TemporaryDirectory() as tmp:
        copy = Path(tmp) / args.store.name
        shutil.copyfile(args.store, copy)
        planners = {
            "in memory": AHMP(ctx.si, AHMPOptions(roadmap=rm, connect_k=5), context=ctx),
            "with a store": AHMP(ctx.si, AHMPOptions(store=copy, max_samples=args.samples, connect_k=5), context=ctx),
        }
        setups = {}
        for name, planner in planners.items():
            ss = og.SimpleSetup(ctx.si)
            ss.setPlanner(planner)
            ss.setStartAndGoalStates(ctx.state(home), ctx.state(goals[0]))
            ss.setup()
            for _ in range(2):  # the first call plans and caches, the second reuses
                ss.solve(ob.timedPlannerTerminationCondition(SOLVE_BUDGET_S))
            assert planner.last_result is not None and planner.last_result.source is not None
            if planner.last_result.source.value != "reuse":
                print(f"{name}: the repeated query was not answered from memory", file=sys.stderr)
                return 1
            setups[name] = ss
        gc.collect()
        gc.freeze()
        times: dict[tuple[str, str], list[float]] = {(n, w): [] for n in planners for w in ("query", "ss.solve")}
        for _ in range(args.calls):
            for name, planner in planners.items():
                ss = setups[name]
                ss.getProblemDefinition().clearSolutionPaths()
                t0 = time.perf_counter()
                ss.solve(ob.timedPlannerTerminationCondition(SOLVE_BUDGET_S))
                times[(name, "ss.solve")].append(time.perf_counter() - t0)
                t0 = time.perf_counter()
                planner.query(home, goals[0])
                times[(name, "query")].append(time.perf_counter() - t0)
        load = os.getloadavg()[0]
        print(f"cached answer home -> goal 0, roadmap {rm.n_vertices} milestones, {args.calls} calls each, "
              f"load average {load:.1f}:")
        print()
        print("| planner | way | mean ms | median ms | p95 ms |")
        print("|---|---|---|---|---|")
        for (name, way), values in times.items():
            v = 1e3 * np.asarray(values)
            label = "planner.query" if way == "query" else "ss.solve(timedPlannerTerminationCondition(1.0))"
            print(f"| {name} | {label} | {v.mean():.3f} | {np.median(v):.3f} | {np.percentile(v, 95):.3f} |")
        for planner in planners.values():
            planner.close()
    from _smoke import hard_exit  # noqa: PLC0415 - scripts/ helper
    hard_exit(0)  # removes a smoke run's folder, then skips nanobind's leak report


if __name__ == "__main__":
    sys.exit(main())
