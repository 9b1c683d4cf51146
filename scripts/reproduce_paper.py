#!/usr/bin/env python
"""Reproduce the paper's experiments (Fig. 6, Table I, disturbance) against OMPL's planners.

A thin wrapper of ``ahmp bench`` (:mod:`ahmp_ompl.bench`) with ``--config paper`` as the default:

    python scripts/reproduce_paper.py --out bench-paper --jobs 2       # the full protocol
    python scripts/reproduce_paper.py --config smoke --out /tmp/smoke  # the CI-sized run

Every other option of ``ahmp bench`` is passed through (``--seed``, ``--json``, ``--rewrite``).
"""

from __future__ import annotations

import sys


def main(argv: list[str] | None = None) -> None:
    args = list(sys.argv[1:] if argv is None else argv)
    if not any(a == "--config" or a.startswith("--config=") for a in args):
        args = ["--config", "paper", *args]
    from ahmp_ompl.cli import main as ahmp_main

    ahmp_main(["bench", *args])


if __name__ == "__main__":  # the guard matters: the process pool re-imports this file (spawn)
    main()
