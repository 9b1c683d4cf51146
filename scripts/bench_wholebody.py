#!/usr/bin/env python
"""The 8-D protocol (``ahmp bench --config wholebody``) at chosen roadmap sizes and seed counts,
with the same outputs (results.csv, OMPL logs, benchmark.db, figures, summary.md).

The full ``wholebody`` config (5k / 10k / 30k, 2 seeds) takes hours on a loaded 2-core machine
(8-D roadmaps: ~580 s for 5k, ~1,250 s for 10k milestones at load ~15). This runs a subset, e.g.
the one reported for issue 12:

    python scripts/bench_wholebody.py --samples 5000,10000 --seeds 1 --out bench-wholebody-5k10k

Table I and the disturbance experiment run at ``--small`` milestones (default 1000) with one test
and one current level (high), to keep the run about the size of the Fig. 6 part.
"""

from __future__ import annotations

import argparse
from dataclasses import replace
from pathlib import Path

from ahmp_ompl.bench import fig6_rows, ratio_prm_ahmp, ratio_to_ahmp, run_bench, write_outputs
from ahmp_ompl.bench.config import WHOLEBODY
from ahmp_ompl.bench.records import ASTAR
from ahmp_ompl.bench.report import leg_sources


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--samples", default="5000,10000", help="roadmap sizes, comma-separated (default 5000,10000)")
    ap.add_argument("--seeds", type=int, default=1, help="seeded runs per size (default 1)")
    ap.add_argument("--small", type=int, default=1000, help="Table I / disturbance roadmap size (default 1000)")
    ap.add_argument("--jobs", type=int, default=1)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--out", default="bench-wholebody-subset")
    ap.add_argument("--smoke", action="store_true", help="a run of seconds with tiny sizes (CI: the script works; no figures)")
    args = ap.parse_args()
    if args.smoke:
        from _smoke import smoke_dir  # noqa: PLC0415 - scripts/ helper

        args.samples, args.small, args.out = "300", 300, str(smoke_dir() / "wholebody")
    samples = tuple(int(s) for s in args.samples.split(","))
    cfg = replace(WHOLEBODY, name="wholebody-subset", samples=samples, seeds=args.seeds, seeds_at=(),
                  table_samples=args.small, table_tests=1, disturbance_samples=args.small,
                  currents=(("high", 0.6),), disturbance_train_legs=4, disturbance_test_legs=4, disturbance_trials=5)
    if args.smoke:
        cfg = replace(cfg, goal_counts=(1, 2), disturbance_train_legs=1, disturbance_test_legs=1, disturbance_trials=1)
    command = f"python scripts/bench_wholebody.py --samples {args.samples} --seeds {args.seeds} --small {args.small} " \
              f"--jobs {args.jobs} --seed {args.seed} --out {args.out}"
    result = run_bench(cfg, seed=args.seed, jobs=args.jobs, command=command)
    write_outputs(result, Path(args.out))
    rows = fig6_rows(result.fig6, cfg)
    for s in samples:  # the paper's comparison (AHMP's ablation) first, OMPL's og.PRM second
        a = ratio_to_ahmp(rows, s, cfg.n_goals, ASTAR)
        r = ratio_prm_ahmp(rows, s, cfg.n_goals)
        print(f"{s:,} samples, {cfg.n_goals} goals: ablation (PRM + A*, HMS off) / AHMP {a['ratio_of_means']:.2f}x "
              f"({leg_sources(result, s, cfg.n_goals)}); second baseline OMPL og.PRM {r['prm_mean_s']:.3f} s / "
              f"AHMP {r['ahmp_mean_s']:.3f} s = {r['ratio_of_means']:.2f}x")
    print(f"outputs in {args.out}/")


if __name__ == "__main__":
    main()
