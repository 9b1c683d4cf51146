#!/usr/bin/env python
"""Soak AHMP: randomized queries on the UVMS in the tank with scene changes, every path
re-checked by python-fcl on the exact geometry at <= 1 mm (:mod:`ahmp_ompl.bench.soak`).

    python scripts/soak.py --queries 10000 --seed 0 --json soak.json

Prints queries, solved, timeouts, invalid paths, crashes and wrong statuses; exits 1 if any
path was invalid, any query crashed or any status was wrong.
"""

from __future__ import annotations

import argparse
import json
import logging
import sys

from ahmp_ompl.bench.soak import SoakOptions, SoakReport, run_soak


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--queries", type=int, default=1000)
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--samples", type=int, default=1000, help="roadmap milestones")
    p.add_argument("--time", type=float, default=2.0, help="budget of each query (s)")
    p.add_argument("--recheck-mm", type=float, default=1.0)
    p.add_argument("--json", help="write the report here")
    p.add_argument("--smoke", action="store_true", help="a run of seconds with tiny sizes (CI: the script works; no figures)")
    args = p.parse_args(argv)
    if args.smoke:
        args.queries, args.samples, args.time = 5, 300, 1.0
    logging.basicConfig(level=logging.ERROR, format="%(levelname)s %(name)s: %(message)s")
    from ompl import util as ou

    ou.setLogLevel(ou.LOG_ERROR)  # PRM's "setup called multiple times" while the roadmap grows
    step = max(1, min(100, args.queries // 20))

    def progress(done: int, total: int, rep: SoakReport) -> None:
        if done % step == 0 or done == total:
            print(f"  {done}/{total}: solved {rep.solved}, timeouts {rep.timeouts}, invalid {rep.invalid}, "
                  f"crashes {rep.crashes}, wrong statuses {rep.wrong_status}, {rep.seconds:.0f} s",
                  file=sys.stderr, flush=True)

    opts = SoakOptions(queries=args.queries, seed=args.seed, max_samples=args.samples, time_limit=args.time,
                       recheck_mm=args.recheck_mm)
    rep = run_soak(opts, progress=progress)
    print(f"queries {rep.queries}, solved {rep.solved}, timeouts {rep.timeouts}, "
          f"invalid_start {rep.invalid_start}, invalid_goal {rep.invalid_goal}, scene changes {rep.scene_changes}")
    print(f"invalid paths {rep.invalid}, crashes {rep.crashes}, wrong statuses {rep.wrong_status} "
          f"({rep.rechecked} paths re-checked by python-fcl at <= {args.recheck_mm:g} mm) in {rep.seconds:.0f} s")
    print("sources: " + ", ".join(f"{k} {v}" for k, v in sorted(rep.sources.items())))
    for line in rep.failures[:20]:
        print("  " + line)
    if args.json:
        with open(args.json, "w") as fh:
            json.dump(rep.to_dict(), fh, indent=2)
    return 0 if rep.ok else 1


if __name__ == "__main__":
    sys.exit(main())
