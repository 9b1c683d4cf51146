#!/usr/bin/env python
"""AHMP inside ``ompl.tools.Benchmark`` next to OMPL's PRM, configured as a user would.

OMPL's Benchmark calls ``planner.clear()`` before every run and times ``solve`` only. The UVMS
tank query is goal 0 -> the first tank goal whose straight motion from it collides (so it needs
the roadmap). Planners:

* ``AHMP (store)``: ``AHMPOptions(store=...)`` on a store holding a ``--samples`` roadmap;
  ``clear()`` re-opens the store: the roadmap is reloaded (not regrown) and the paths cached by
  earlier runs answer later ones (the store is what a user keeps between runs);
* ``AHMP (prebuilt roadmap)``: ``AHMPOptions(roadmap=rm)``: ``clear()`` forgets the HMS, keeps the
  roadmap, so every run is a search;
* ``AHMP (no store)``: the default options: every run regrows a ``--regrow-samples`` roadmap
  (what a Benchmark of AHMP without a store or a prebuilt roadmap measures);
* ``geometric_PRM``: OMPL's PRM, which Benchmark also clears: it grows a roadmap in each run
  until the query is solved.

Graph sizes: AHMP's runs are filled in from :class:`ahmp_ompl.ahmp.BenchmarkGraphRecorder` (the
bindings do not let a Python planner export its graph). ``clear()`` itself is not in Benchmark's
times; its cost for the store planner is measured separately.

Usage: python scripts/bench_ompl_benchmark.py [--samples 30000] [--runs 10] [--store FILE]
"""

from __future__ import annotations

import argparse
import statistics
import sys
import tempfile
import time
from pathlib import Path

#: Time limit of one Benchmark run (s).
RUN_TIME_LIMIT_S = 30.0


def _planner_blocks(text: str) -> dict[str, dict[str, list[float]]]:
    """Per planner block of an OMPL Benchmark log: the values of each run property."""
    lines = text.split("\n")
    out: dict[str, dict[str, list[float]]] = {}
    for i, ln in enumerate(lines):
        if not ln.endswith(" properties for each run") or "progress" in ln:
            continue
        head = i
        while not lines[head - 1].endswith(" common properties"):
            head -= 1
        name = lines[head - 2]
        n = int(ln.split()[0])
        props = [p.rsplit(" ", 1)[0] for p in lines[i + 1 : i + 1 + n]]
        n_runs = int(lines[i + 1 + n].split()[0])
        rows = [r.split("; ") for r in lines[i + 2 + n : i + 2 + n + n_runs]]
        out[name] = {p: [float(r[k]) if k < len(r) and r[k] else float("nan") for r in rows]
                     for k, p in enumerate(props)}
    return out


def _counts(items: list[str]) -> str:
    return ", ".join(f"{k} {items.count(k)}" for k in sorted(set(items))) or "-"


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--samples", type=int, default=30000, help="milestones of the stored roadmap")
    ap.add_argument("--regrow-samples", type=int, default=1000, help="roadmap AHMP without a store regrows per run")
    ap.add_argument("--runs", type=int, default=10, help="Benchmark runs per planner")
    ap.add_argument("--store", type=Path, default=Path(tempfile.gettempdir()) / "ahmp_ompl_benchmark.ahmp",
                    help="store file (a roadmap is grown into it if absent)")
    ap.add_argument("--smoke", action="store_true", help="a run of seconds with tiny sizes (CI: the script works; no figures)")
    args = ap.parse_args(argv)
    if args.smoke:
        from _smoke import SMOKE_SAMPLES, smoke_dir  # noqa: PLC0415 - scripts/ helper

        args.samples, args.regrow_samples, args.runs = SMOKE_SAMPLES, 100, 1
        args.store = smoke_dir() / "ompl_benchmark.ahmp"

    from ompl import geometric as og  # noqa: PLC0415 - after argument parsing
    from ompl import tools as ot  # noqa: PLC0415

    from ahmp_ompl import AHMP, AHMPOptions, load_problem  # noqa: PLC0415
    from ahmp_ompl.ahmp import BenchmarkGraphRecorder  # noqa: PLC0415
    from ahmp_ompl.bench import load_tank_goals  # noqa: PLC0415

    ctx = load_problem().context
    _, goals = load_tank_goals()
    far = next(k for k in range(1, len(goals)) if not ctx.si.checkMotion(ctx.state(goals[0]), ctx.state(goals[k])))
    prep = AHMP(ctx.si, AHMPOptions(store=args.store, max_samples=args.samples, connect_k=5), context=ctx, name="prep")
    t0 = time.perf_counter()
    rm = prep.ensure_roadmap()
    print(f"store {args.store}: roadmap {rm.n_vertices} milestones, {rm.n_edges} edges "
          f"(ready in {time.perf_counter() - t0:.1f} s); query goal 0 -> goal {far}")
    prep.close()

    ss = og.SimpleSetup(ctx.si)
    ss.setStartAndGoalStates(ctx.state(goals[0]), ctx.state(goals[far]))
    stored = AHMP(ctx.si, AHMPOptions(store=args.store, max_samples=args.samples, connect_k=5), context=ctx,
                  name="AHMP_store")
    prebuilt = AHMP(ctx.si, AHMPOptions(roadmap=rm, connect_k=5), context=ctx, name="AHMP_prebuilt")
    regrow = AHMP(ctx.si, AHMPOptions(max_samples=args.regrow_samples, connect_k=5), context=ctx, name="AHMP_no_store")
    bench = ot.Benchmark(ss, "ahmp_in_ompl_benchmark")
    for p in (stored, prebuilt, regrow, og.PRM(ctx.si)):
        bench.addPlanner(p)
    recorder = BenchmarkGraphRecorder()
    sources: dict[str, list[str]] = {}
    inner: dict[str, list[float]] = {}  # AHMP's own query time inside each solve

    def post_run(planner: object, run: object) -> None:
        recorder(planner, run)
        last = getattr(planner, "last_result", None)
        if last is not None:
            name = "geometric_" + planner.getName()  # type: ignore[attr-defined]
            sources.setdefault(name, []).append(str(last.source))
            inner.setdefault(name, []).append(float(last.time_s))

    bench.setPostRunEvent(post_run)
    req = ot.Request()
    req.maxTime = RUN_TIME_LIMIT_S
    req.runCount = args.runs
    req.displayProgress = False
    req.saveConsoleOutput = False
    t0 = time.perf_counter()
    bench.benchmark(req)
    wall = time.perf_counter() - t0
    with tempfile.TemporaryDirectory() as tmp:
        log = Path(tmp) / "run.log"
        bench.saveResultsToFile(str(log))
        recorder.patch_log(log)
        blocks = _planner_blocks(log.read_text(encoding="utf-8"))

    clears = []
    for _ in range(3):
        t0 = time.perf_counter()
        stored.clear()
        clears.append(time.perf_counter() - t0)

    print()
    print(f"ompl.tools.Benchmark, {args.runs} runs per planner ({wall:.1f} s wall); times are Benchmark's "
          "'time' (solve only):")
    print()
    print("| planner | mean time ms | median ms | min-max ms | solved | graph states (median) | graph motions (median) "
          "| AHMP sources | AHMP query inside solve, median ms |")
    print("|---|---|---|---|---|---|---|---|---|")
    for name, props in blocks.items():
        t = props["time"]
        own = f"{1e3 * statistics.median(inner[name]):.2f}" if name in inner else "-"
        print(f"| {name} | {1e3 * statistics.mean(t):.2f} | {1e3 * statistics.median(t):.2f} | "
              f"{1e3 * min(t):.2f}-{1e3 * max(t):.2f} | {sum(props['solved']):.0f}/{len(t)} | "
              f"{statistics.median(props['graph states']):.0f} | {statistics.median(props['graph motions']):.0f} "
              f"| {_counts(sources.get(name, []))} | {own} |")
    print()
    print(f"clear() of the store planner (re-open, roadmap reloaded): median {1e3 * statistics.median(clears):.0f} ms "
          f"(not in Benchmark's times)")
    stored.close()
    from _smoke import hard_exit  # noqa: PLC0415 - scripts/ helper
    hard_exit(0)  # removes a smoke run's folder, then skips nanobind's leak report


if __name__ == "__main__":
    sys.exit(main())
