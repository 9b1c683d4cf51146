#!/usr/bin/env python
"""Benchmark the numpy roadmap against OMPL's own PRM queries on the 5-D toy problem.

The problem is the one of ``tests/test_roadmap.py``: a 5-D unit box with four spherical obstacles
(radius 0.3) and a wall at x0 in (0.45, 0.55) with a gap at x1 in (0.40, 0.60), checked by a
Python validity callback at 1 % resolution.

Measured:
  * building (PRM's seeded roadmap of ``--samples`` milestones), seeded sampler;
  * the sampler overhead: the same build with OMPL's own sampler (``--overhead-samples``);
  * export alone (PlannerData -> arrays), ``to_arrays`` + ``np.savez``, PlannerDataStorage file;
  * ``--pairs`` random valid start/goal queries: (b) ours = direct-motion check, else
    connect(start) + connect(goal) + A*,
    then (a) OMPL = ``prm.clearQuery()`` + new ProblemDefinition + ``prm.solve`` on the same PRM
    object. Ours run first: OMPL's solve adds the start/goal milestones to its graph (and may
    grow it while searching), so its roadmap drifts from the exported one.

Usage: python scripts/bench_roadmap_query.py [--samples 30000] [--pairs 20] [--seed 0]
"""

from __future__ import annotations

import argparse
import logging
import statistics
import tempfile
import time
from pathlib import Path

import numpy as np
from ompl import base as ob
from ompl import util as ou

from ahmp_ompl.roadmap import (
    RoadmapOptions,
    array_to_state,
    astar,
    build_roadmap,
    connect,
    roadmap_from_prm,
)

#: Budget of one OMPL PRM query (s): generous, a connected query takes milliseconds.
OMPL_QUERY_BUDGET_S = 5.0
#: Dimension of the toy problem.
DIM = 5


def make_si(dim: int = DIM, resolution: float = 0.01) -> ob.SpaceInformation:
    """The 5-D toy problem (same as tests/test_roadmap.py)."""
    space = ob.RealVectorStateSpace(dim)
    bounds = ob.RealVectorBounds(dim)
    bounds.setLow(0.0)
    bounds.setHigh(1.0)
    space.setBounds(bounds)
    si = ob.SpaceInformation(space)
    rng = np.random.default_rng(100 + dim)
    centres = rng.uniform(0.2, 0.8, (4, dim)).tolist()
    r2 = (0.12 if dim == 2 else 0.3) ** 2

    def valid(state: ob.State) -> bool:
        x = [state[i] for i in range(dim)]
        if 0.45 < x[0] < 0.55 and not 0.40 < x[1] < 0.60:
            return False
        return all(sum((a - b) ** 2 for a, b in zip(x, c, strict=True)) >= r2 for c in centres)

    si.setStateValidityChecker(valid)
    si.setStateValidityCheckingResolution(resolution)
    si.setup()
    return si


def timed(fn, *args, **kwargs):  # type: ignore[no-untyped-def]
    t0 = time.perf_counter()
    out = fn(*args, **kwargs)
    return out, time.perf_counter() - t0


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--samples", type=int, default=30000)
    parser.add_argument("--overhead-samples", type=int, default=5000)
    parser.add_argument("--pairs", type=int, default=20)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--verbose", action="store_true")
    parser.add_argument("--smoke", action="store_true", help="a run of seconds with tiny sizes (CI: the script works; no figures)")
    args = parser.parse_args()
    if args.smoke:
        args.samples, args.overhead_samples, args.pairs = 300, 300, 3
    logging.basicConfig(level=logging.INFO if args.verbose else logging.WARNING)
    ou.setLogLevel(ou.LogLevel.LOG_WARN)

    si = make_si()
    space = si.getStateSpace()

    # sampler overhead on a smaller build (alternating, best of 2)
    n_o = args.overhead_samples
    t_seeded, t_ompl, digests = [], [], []
    for _ in range(2):
        (rm_s, _), t = timed(build_roadmap, si, RoadmapOptions(max_samples=n_o, seed=args.seed))
        t_seeded.append(t)
        digests.append([v.tobytes() for v in rm_s.to_arrays().values()])
        t_ompl.append(timed(build_roadmap, si, RoadmapOptions(max_samples=n_o, sampler="ompl"))[1])
    print(f"\nsampler overhead, {n_o} milestones (best of 2): seeded {min(t_seeded):.2f} s, "
          f"OMPL uniform {min(t_ompl):.2f} s, ratio {min(t_seeded) / min(t_ompl):.3f}; "
          f"two seeded builds identical: {digests[0] == digests[1]}")

    # the big build
    (roadmap, prm), t_build = timed(build_roadmap, si, RoadmapOptions(max_samples=args.samples,
                                                                      seed=args.seed))
    _, t_export = timed(roadmap_from_prm, si, prm)
    with tempfile.TemporaryDirectory() as tmp:
        _, t_npz = timed(lambda: np.savez(Path(tmp) / "rm.npz", **roadmap.to_arrays()))
        _, t_pds = timed(roadmap.export_planner_data_storage, si, Path(tmp) / "rm.graph")
    print(f"\nbuild {args.samples} milestones (seeded, includes export): {t_build:.2f} s -> "
          f"{roadmap.n_vertices} vertices, {roadmap.n_edges} edges, "
          f"{roadmap.n_components} components")
    print(f"export alone (PlannerData -> arrays): {t_export:.3f} s; to_arrays+savez: {t_npz:.3f} s; "
          f"PlannerDataStorage file: {t_pds:.2f} s")

    # queries
    rng = np.random.default_rng(args.seed + 1)
    pairs: list[tuple[np.ndarray, np.ndarray]] = []
    while len(pairs) < args.pairs:
        qs, qg = rng.uniform(0.0, 1.0, (2, DIM))
        if si.isValid(array_to_state(space, qs)) and si.isValid(array_to_state(space, qg)):
            pairs.append((qs, qg))
    k = RoadmapOptions().connect_k
    # the first search converts the CSR arrays to Python lists once (cached on the roadmap)
    _, t_lists = timed(astar, roadmap, [(0, 0.0)], [(0, 0.0)])

    ours = []
    n_direct = 0
    for qs, qg in pairs:
        t0 = time.perf_counter()
        # a valid straight start-goal motion is optimal (triangle inequality): OMPL's PRM finds
        # it too when the start milestone is among the goal's k nearest
        ss, sg = array_to_state(space, qs), array_to_state(space, qg)
        if si.checkMotion(ss, sg):
            t1 = time.perf_counter()
            n_direct += 1
            ours.append((t1 - t0, 0.0, 0.0, si.distance(ss, sg), 0, 0))
            continue
        starts = connect(roadmap, si, qs, k)
        goals = connect(roadmap, si, qg, k, reverse=True)
        t1 = time.perf_counter()
        res = astar(roadmap, starts, goals)
        t2 = time.perf_counter()
        res_q = astar(roadmap, starts, goals, goal_q=qg)
        t3 = time.perf_counter()
        ours.append((t1 - t0, t2 - t1, t3 - t2, res.cost, res.expansions, res_q.expansions))

    theirs = []
    for qs, qg in pairs:
        t0 = time.perf_counter()
        prm.clearQuery()
        pdef = ob.ProblemDefinition(si)
        pdef.setStartAndGoalStates(array_to_state(space, qs), array_to_state(space, qg))
        prm.setProblemDefinition(pdef)
        status = prm.solve(ob.timedPlannerTerminationCondition(OMPL_QUERY_BUDGET_S))
        t1 = time.perf_counter()
        cost = pdef.getSolutionPath().length() if pdef.hasExactSolution() else float("inf")
        theirs.append((t1 - t0, cost, str(status)))

    print(f"\nqueries on {roadmap.n_vertices} vertices (k={k} connection; times in ms; "
          f"first search incl. one-off list conversion {t_lists * 1e3:.1f} ms)")
    header = (f"{'#':>2} {'OMPL':>8} {'connect':>8} {'A*':>7} {'A*(q)':>7} {'ours':>8} "
              f"{'exp':>6} {'exp(q)':>6} {'cost OMPL':>10} {'cost ours':>10}")
    print(header)
    print("-" * len(header))
    for i, ((tc, ta, tq, cost, ex, exq), (to, co, _)) in enumerate(zip(ours, theirs, strict=True)):
        print(f"{i:>2} {to * 1e3:8.2f} {tc * 1e3:8.2f} {ta * 1e3:7.2f} {tq * 1e3:7.2f} "
              f"{(tc + ta) * 1e3:8.2f} {ex:6d} {exq:6d} {co:10.4f} {cost:10.4f}")
    med = statistics.median
    t_om = [t[0] for t in theirs]
    t_ours = [o[0] + o[1] for o in ours]
    t_as = [o[1] for o in ours]
    t_asq = [o[2] for o in ours]
    print("-" * len(header))
    print(f"median ms: OMPL {med(t_om) * 1e3:.2f}, ours total {med(t_ours) * 1e3:.2f} "
          f"(connect {med([o[0] for o in ours]) * 1e3:.2f} + A* {med(t_as) * 1e3:.2f}; "
          f"A* with goal_q heuristic {med(t_asq) * 1e3:.2f})")
    print(f"mean ms:   OMPL {statistics.fmean(t_om) * 1e3:.2f}, ours total "
          f"{statistics.fmean(t_ours) * 1e3:.2f}, A* {statistics.fmean(t_as) * 1e3:.2f}")
    searched = [i for i, o in enumerate(ours) if o[4] > 0 or o[1] > 0]
    if searched:
        print(f"searched pairs only ({len(searched)}): median ms OMPL "
              f"{med([t_om[i] for i in searched]) * 1e3:.2f}, ours total "
              f"{med([t_ours[i] for i in searched]) * 1e3:.2f}, A* {med([t_as[i] for i in searched]) * 1e3:.2f}, "
              f"A*(goal_q) {med([t_asq[i] for i in searched]) * 1e3:.2f}; median expansions "
              f"{med([ours[i][4] for i in searched]):.0f} (goal_q {med([ours[i][5] for i in searched]):.0f})")
    print(f"ratio OMPL / ours (median): total {med(t_om) / med(t_ours):.2f}x, "
          f"A* only {med(t_om) / med(t_as):.2f}x")
    finite = [(co, o[3]) for (_, co, _), o in zip(theirs, ours, strict=True)
              if np.isfinite(co) and np.isfinite(o[3])]
    if finite:
        rel = [c_om / c_us for c_om, c_us in finite]
        print(f"path cost OMPL / ours: median {med(rel):.4f} (min {min(rel):.4f}, max {max(rel):.4f}), "
              f"{len(finite)}/{len(pairs)} both solved")
    print(f"{n_direct} of {len(pairs)} pairs joined by a direct motion (no search)")
    print(f"OMPL PRM grew to {prm.milestoneCount()} milestones during its queries "
          f"(from {roadmap.n_vertices})")


if __name__ == "__main__":
    main()
