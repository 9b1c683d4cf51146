#!/usr/bin/env python
"""Cold start: import time, and a new process opening a 30k-milestone store and answering its
first query from memory.

Preparation (untimed, once): the store ``--store`` gets a ``--samples`` roadmap of the shipped UVMS
tank problem (grown by AHMP if absent, ~35-60 s at 30k) and one cached path home -> goal 0.

Then ``--runs`` fresh Python processes each measure, in order:

* ``import ahmp_ompl`` (the package root; its public names are imported on first use);
* the imports a query needs (``from ahmp_ompl import AHMP, AHMPOptions, load_problem``: numpy,
  OMPL, pinocchio, coal);
* ``load_problem()``: the URDF, SRDF, scene and collision model;
* opening the store: ``AHMP(..., AHMPOptions(store=...))`` reads the roadmap, the HMS and the
  network (the compiled search is loaded in the background after the first answer; its load
  time is reported);
* the first query, home -> goal 0, answered from memory (``planner.query``);
* the same query through OMPL: ``SimpleSetup.solve(ob.timedPlannerTerminationCondition(1.0))``;
* a second query, goal 0 -> a goal whose straight motion collides (a search): it waits for the
  compiled search if its background load is not done yet;
* then, warm, the cached answer home -> goal 0 three ways: ``planner.query`` and
  ``ss.solve(ob.timedPlannerTerminationCondition(1.0))`` (median and p95 of 200 calls each) and
  ``ss.solve(1.0)`` (median of 25);
* after a scene change (a small sphere added far from the cached path), the same cached query:
  answered at once (``after_change``: the answer rebuilds the collision geometry, certificate
  and re-checks the path itself), or after ``planner.prepare()`` (``prepare_after_change``, then
  ``after_change_prepared``); the fastest of two changes each.

Also the wall time of ``ahmp plan --planner ahmp --store ... --goal ...`` (the whole command).

Usage: python scripts/bench_cold_start.py [--store FILE] [--samples 30000] [--runs 5]
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

#: Budget of the ss.solve query (s): generous, a cached answer takes under a millisecond.
SOLVE_BUDGET_S = 1.0
#: Targets: the package import, and a first query from memory past the import.
TARGET_IMPORT_S = 0.3
TARGET_FIRST_ANSWER_S = 0.5

CHILD = r"""
import json, sys, time
t0 = time.perf_counter()
import ahmp_ompl
t1 = time.perf_counter()
from ahmp_ompl import AHMP, AHMPOptions, load_problem
from ompl import base as ob, geometric as og
t2 = time.perf_counter()
problem = load_problem()
ctx = problem.context
import numpy as np
tank = json.loads(sys.argv[5])  # the goals come from the parent: no bench import in the timings
home, goals = np.array(tank["home"]), np.array(tank["goals"])
t3 = time.perf_counter()
planner = AHMP(ctx.si, AHMPOptions(store=sys.argv[1], max_samples=int(sys.argv[2]), connect_k=5), context=ctx)
t4 = time.perf_counter()
res = planner.query(home, goals[0])
t5 = time.perf_counter()
ss = og.SimpleSetup(ctx.si)
ss.setPlanner(planner)
ss.setStartAndGoalStates(ctx.state(home), ctx.state(goals[0]))
ss.setup()
t6 = time.perf_counter()
status = ss.solve(ob.timedPlannerTerminationCondition(float(sys.argv[3])))
t7 = time.perf_counter()
new = planner.query(goals[0], goals[int(sys.argv[4])])
t8 = time.perf_counter()
# steady state, the cached answer home -> goal 0 three ways (median and p95)
def med(f, n=25):
    out = []
    for _ in range(n):
        ss.getProblemDefinition().clearSolutionPaths()
        t = time.perf_counter(); f(); out.append(time.perf_counter() - t)
    out.sort()
    return out[len(out) // 2], out[int(0.95 * (len(out) - 1))]
warm_query, warm_query_p95 = med(lambda: planner.query(home, goals[0]), 200)
warm_ptc, warm_ptc_p95 = med(lambda: ss.solve(ob.timedPlannerTerminationCondition(float(sys.argv[3]))), 200)
warm_seconds, _ = med(lambda: ss.solve(float(sys.argv[3])))
# a scene change (a small sphere far from the cached path), then the cached answer again: once
# answered at once (the first answer rebuilds what the new world needs), once after prepare()
from ahmp_ompl.scene import Obstacle, Pose
changed = []
for k, prepare in enumerate((False, True, False, True)):
    ctx.scene.add(Obstacle(name=f"far{k}", type="sphere", radius=0.05, pose=Pose((1.5, -1.3 + 0.1 * k, -1.0))))
    tp = time.perf_counter()
    if prepare:
        planner.prepare()
    tq = time.perf_counter()
    after = planner.query(home, goals[0])
    changed.append((prepare, tq - tp, time.perf_counter() - tq, after.source.value if after.source else None))
from ahmp_ompl.roadmap import search
print(json.dumps({
    "import": t1 - t0, "query_imports": t2 - t1, "load_problem": t3 - t2, "open_store": t4 - t3,
    "first_query": t5 - t4, "first_source": res.source.value if res.source else None,
    "solve_setup": t6 - t5, "ss_solve": t7 - t6, "ss_solve_from_memory": planner.last_result.source.value,
    "new_query": t8 - t7, "new_source": new.source.value if new.source else None,
    "new_expansions": new.expansions, "search_warm": search.warm_seconds(),
    "roadmap": planner.roadmap.n_vertices, "numba_loaded": "numba" in sys.modules,
    "warm_query": warm_query, "warm_solve_ptc": warm_ptc, "warm_solve_seconds": warm_seconds,
    "warm_query_p95": warm_query_p95, "warm_solve_ptc_p95": warm_ptc_p95,
    "after_change": min(c[2] for c in changed if not c[0]),
    "prepare_after_change": min(c[1] for c in changed if c[0]),
    "after_change_prepared": min(c[2] for c in changed if c[0]),
    "after_change_sources": sorted({str(c[3]) for c in changed}),
}))
sys.stdout.flush()
import os
os._exit(0)  # skip nanobind's leak report at interpreter exit
"""


def prepare(store: Path, samples: int) -> int:
    """Grow the roadmap into the store (if absent) and cache the path home -> goal 0; return a
    goal whose straight motion from goal 0 collides (its query needs a search)."""
    from ahmp_ompl import AHMP, AHMPOptions, load_problem  # noqa: PLC0415 - the parent only
    from ahmp_ompl.bench import load_tank_goals  # noqa: PLC0415

    ctx = load_problem().context
    home, goals = load_tank_goals()
    t0 = time.perf_counter()
    planner = AHMP(ctx.si, AHMPOptions(store=store, max_samples=samples, connect_k=5), context=ctx)
    planner.ensure_roadmap()  # the query below may be a direct motion, which needs no roadmap
    res = planner.query(home, goals[0])
    far = next(k for k in range(1, len(goals))
               if not ctx.si.checkMotion(ctx.state(goals[0]), ctx.state(goals[k])))
    print(f"store {store}: roadmap {planner.roadmap.n_vertices if planner.roadmap else 0} milestones, "
          f"{len(planner.hms)} cached paths (prepared in {time.perf_counter() - t0:.1f} s; "
          f"query source {res.source.value if res.source else None})")
    planner.close()  # checkpoints the store's write-ahead log into the file the runs copy
    return far


def _tank_json() -> str:
    from ahmp_ompl.bench import load_tank_goals  # noqa: PLC0415 - the parent only

    home, goals = load_tank_goals()
    return json.dumps({"home": home.tolist(), "goals": goals.tolist()})


def child(store: Path, samples: int, far: int) -> dict[str, object]:
    """One fresh process on a copy of the prepared store (so every run finds the same content),
    its timings."""
    with tempfile.TemporaryDirectory() as tmp:
        copy = Path(tmp) / store.name
        shutil.copyfile(store, copy)
        out = subprocess.run([sys.executable, "-c", CHILD, str(copy), str(samples), str(SOLVE_BUDGET_S), str(far),
                              _tank_json()], capture_output=True, text=True, check=True)
    return dict(json.loads(out.stdout.strip().splitlines()[-1]))


def cli_wall(store: Path) -> float:
    """Wall time of one ``ahmp plan --planner ahmp --store`` command (home -> goal 0, cached;
    on a copy of the store)."""
    from ahmp_ompl.bench import load_tank_goals  # noqa: PLC0415

    home, goals = load_tank_goals()
    q = ",".join(f"{x:.17g}" for x in goals[0])
    start = ",".join(f"{x:.17g}" for x in home)
    with tempfile.TemporaryDirectory() as tmp:
        copy = Path(tmp) / store.name
        shutil.copyfile(store, copy)
        t0 = time.perf_counter()
        subprocess.run([sys.executable, "-m", "ahmp_ompl.cli", "plan", "--planner", "ahmp", "--store", str(copy),
                        "--start", start, "--goal", q], capture_output=True, text=True, check=True)
        return time.perf_counter() - t0


def _stats(values: list[float]) -> str:
    med = statistics.median(values)
    d = 2 if med < 0.01 else 0
    return f"{1e3 * med:.{d}f} ms (min {1e3 * min(values):.{d}f}, max {1e3 * max(values):.{d}f})"


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--store", type=Path, default=Path(tempfile.gettempdir()) / "ahmp_cold_start_30k.ahmp",
                    help="store file (prepared if it has no roadmap)")
    ap.add_argument("--samples", type=int, default=30000, help="roadmap milestones (default 30000)")
    ap.add_argument("--runs", type=int, default=5, help="fresh processes measured (default 5)")
    ap.add_argument("--no-cli", action="store_true", help="skip the 'ahmp plan' wall time")
    ap.add_argument("--smoke", action="store_true", help="a run of seconds with tiny sizes (CI: the script works; no figures)")
    args = ap.parse_args(argv)
    if args.smoke:
        from _smoke import SMOKE_SAMPLES, smoke_dir  # noqa: PLC0415 - scripts/ helper

        args.store, args.samples, args.runs, args.no_cli = smoke_dir() / "cold.ahmp", SMOKE_SAMPLES, 1, True
    os.environ.setdefault("PYTHONWARNINGS", "ignore")
    far = prepare(args.store, args.samples)
    runs = [child(args.store, args.samples, far) for _ in range(args.runs)]
    keys = ("import", "query_imports", "load_problem", "open_store", "first_query", "ss_solve", "new_query",
            "warm_query", "warm_query_p95", "warm_solve_ptc", "warm_solve_ptc_p95", "warm_solve_seconds",
            "after_change", "prepare_after_change", "after_change_prepared")
    print()
    print(f"{args.runs} fresh processes, store of {runs[0]['roadmap']} milestones; median (min, max):")
    print()
    print("| step | time |")
    print("|---|---|")
    for k in keys:
        print(f"| {k} | {_stats([float(r[k]) for r in runs])} |")  # type: ignore[arg-type]
    past = [sum(float(r[k]) for k in ("query_imports", "load_problem", "open_store", "first_query"))  # type: ignore[arg-type]
            for r in runs]
    warm = [float(r["search_warm"]) for r in runs if r["search_warm"] is not None]  # type: ignore[arg-type]
    print(f"| first answer past the import (imports + problem + store + query) | {_stats(past)} |")
    if warm:
        print(f"| compiled search's load, in a background thread from the first answer on (numba import + cached kernels) "
              f"| {_stats(warm)} |")
    print()
    print(f"first query source {runs[0]['first_source']}, through ss.solve: {runs[0]['ss_solve_from_memory']}; "
          f"new goal: {runs[0]['new_source']} ({runs[0]['new_expansions']} expansions)")
    if not args.no_cli:
        walls = [cli_wall(args.store) for _ in range(args.runs)]
        print(f"ahmp plan --planner ahmp --store (whole command, cached leg): {_stats(walls)}")
    print(f"after a scene change the cached query is answered by: {', '.join(runs[0]['after_change_sources'])}")  # type: ignore[arg-type]
    imp = statistics.median(float(r["import"]) for r in runs)  # type: ignore[arg-type]
    first = statistics.median(past)
    print()
    print(f"[{'met' if imp <= TARGET_IMPORT_S else 'MISSED'}] import ahmp_ompl <= {TARGET_IMPORT_S} s ({imp:.3f} s)")
    print(f"[{'met' if first <= TARGET_FIRST_ANSWER_S else 'MISSED'}] first answer from memory <= "
          f"{TARGET_FIRST_ANSWER_S} s past the import ({first:.3f} s)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
