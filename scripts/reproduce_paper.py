#!/usr/bin/env python
"""Reproduce the paper's experiments (Fig. 6, Table I, disturbance) against OMPL's planners.

A thin wrapper of ``ahmp bench`` (:mod:`ahmp_ompl.bench`) with ``--config paper`` as the default:

    python scripts/reproduce_paper.py --out bench-paper --jobs 2       # the full protocol
    python scripts/reproduce_paper.py --config smoke --out /tmp/smoke  # the CI-sized run
    python scripts/reproduce_paper.py --smoke                          # seconds: the runner works

Every other option of ``ahmp bench`` is passed through (``--seed``, ``--json``, ``--rewrite``).
"""

from __future__ import annotations

import sys


def main(argv: list[str] | None = None) -> None:
    args = list(sys.argv[1:] if argv is None else argv)
    if "--smoke" in args:  # a run of seconds (CI: the script works): the smoke protocol, shrunk
        smoke()
        return
    if not any(a == "--config" or a.startswith("--config=") for a in args):
        args = ["--config", "paper", *args]
    from ahmp_ompl.cli import main as ahmp_main

    ahmp_main(["bench", *args])


def smoke() -> None:
    """The ``smoke`` protocol at 300 milestones, 1 and 2 goals, one seed, in a temporary folder:
    the same runner and outputs as ``ahmp bench`` (Fig. 6, Table I, disturbance), in seconds."""
    from dataclasses import replace  # noqa: PLC0415

    from _smoke import SMOKE_SAMPLES, smoke_dir  # noqa: PLC0415 - scripts/ helper

    from ahmp_ompl.bench import run_bench, write_outputs  # noqa: PLC0415
    from ahmp_ompl.bench.config import SMOKE  # noqa: PLC0415

    cfg = replace(SMOKE, name="smoke-tiny", samples=(SMOKE_SAMPLES,), goal_counts=(1, 2), seeds=1,
                  table_samples=SMOKE_SAMPLES, table_tests=1, table_goals=2, disturbance_samples=SMOKE_SAMPLES,
                  currents=(("high", 0.6),), disturbance_train_legs=1, disturbance_train_executions=1,
                  disturbance_test_legs=1, disturbance_trials=1)
    out = smoke_dir() / "bench"
    write_outputs(run_bench(cfg, seed=0, jobs=1, command="python scripts/reproduce_paper.py --smoke"), out)
    print(f"outputs in {out}/")


if __name__ == "__main__":  # the guard matters: the process pool re-imports this file (spawn)
    main()
