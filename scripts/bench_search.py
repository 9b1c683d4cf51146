#!/usr/bin/env python
"""The compiled A* against the pure-Python reference and scipy's csgraph Dijkstra, on one roadmap.

Random vertex pairs (``--pairs``, seeded) of the roadmap of a store (``ahmp roadmap build
--samples 30000 --store FILE`` makes one); per pair: ``roadmap.astar`` (compiled, numba),
``roadmap.astar_reference`` (pure Python, heapq) and ``scipy.sparse.csgraph.dijkstra`` from the
start vertex (full, and with ``limit`` at the optimal cost, which a real query does not know).
All three must give the same cost. Each timing is the best of ``--repeat`` calls.

Usage: python scripts/bench_search.py --store FILE [--pairs 20] [--seed 0] [--repeat 3]
"""

from __future__ import annotations

import argparse
import statistics
import sys
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any


def _best(f: Callable[[], Any], repeat: int) -> float:
    out = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        f()
        out.append(time.perf_counter() - t0)
    return min(out)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--store", type=Path, default=None, help="store holding the roadmap")
    ap.add_argument("--pairs", type=int, default=20, help="random vertex pairs (default 20)")
    ap.add_argument("--seed", type=int, default=0, help="seed of the pairs (default 0)")
    ap.add_argument("--repeat", type=int, default=3, help="calls per timing, best kept (default 3)")
    ap.add_argument("--smoke", action="store_true", help="a run of seconds with tiny sizes (CI: the script works; no figures)")
    args = ap.parse_args(argv)
    if args.smoke:
        from _smoke import smoke_store  # noqa: PLC0415 - scripts/ helper

        args.store, args.pairs, args.repeat = smoke_store(), 3, 1
    if args.store is None:
        ap.error("--store is required (or --smoke)")

    import numpy as np  # noqa: PLC0415 - after argument parsing
    from scipy.sparse.csgraph import dijkstra  # noqa: PLC0415

    from ahmp_ompl.roadmap import (  # noqa: PLC0415
        Roadmap,
        astar,
        astar_reference,
        search,  # noqa: PLC0415
    )
    from ahmp_ompl.store import ExperienceStore  # noqa: PLC0415

    store = ExperienceStore(args.store, ExperienceStore.read_fingerprint(args.store))
    loaded = store.load_roadmap()
    if loaded is None:
        raise SystemExit(f"{args.store} holds no roadmap")
    rm = Roadmap.from_arrays(loaded[0])
    store.close()
    warm = search.warm()
    graph = rm.csr_matrix()
    rng = np.random.default_rng(args.seed)
    times: dict[str, list[float]] = {"compiled A*": [], "pure-Python A*": [], "csgraph Dijkstra": [],
                                     "csgraph Dijkstra, limit = optimum": []}
    expansions = []
    for a, b in rng.integers(0, rm.n_vertices, (args.pairs, 2)):
        s, g = [(int(a), 0.0)], [(int(b), 0.0)]
        res = astar(rm, s, g)
        ref = astar_reference(rm, s, g)
        dist = dijkstra(graph, directed=True, indices=int(a))
        if res.cost != ref.cost or abs(dist[int(b)] - res.cost) > 1e-9 * max(1.0, res.cost):
            raise SystemExit(f"costs differ on ({a}, {b}): {res.cost}, {ref.cost}, {dist[int(b)]}")
        expansions.append(res.expansions)
        times["compiled A*"].append(_best(lambda s=s, g=g: astar(rm, s, g), args.repeat))
        times["pure-Python A*"].append(_best(lambda s=s, g=g: astar_reference(rm, s, g), args.repeat))
        times["csgraph Dijkstra"].append(_best(lambda a=a: dijkstra(graph, directed=True, indices=int(a)), args.repeat))
        times["csgraph Dijkstra, limit = optimum"].append(_best(
            lambda a=a, c=res.cost: dijkstra(graph, directed=True, indices=int(a), limit=c * (1 + 1e-12)), args.repeat))
    print(f"roadmap {rm.n_vertices} milestones, {rm.n_edges} edges; {args.pairs} random vertex pairs (seed "
          f"{args.seed}); expansions median {statistics.median(expansions):.0f}, max {max(expansions)}; "
          f"compiled search loaded in {warm:.2f} s")
    print()
    print("| search | median ms | max ms | median / compiled |")
    print("|---|---|---|---|")
    base = statistics.median(times["compiled A*"])
    for name, ts in times.items():
        print(f"| {name} | {1e3 * statistics.median(ts):.3f} | {1e3 * max(ts):.3f} | {statistics.median(ts) / base:.1f}x |")
    per = [t / max(e, 1) for t, e in zip(times["compiled A*"], expansions, strict=True)]
    print()
    print(f"compiled A*: {1e6 * statistics.median(per):.2f} us per expansion (median over the pairs)")
    from _smoke import hard_exit  # noqa: PLC0415 - scripts/ helper
    hard_exit(0)  # removes a smoke run's folder, then skips nanobind's leak report


if __name__ == "__main__":
    sys.exit(main())
