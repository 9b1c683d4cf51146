#!/usr/bin/env python
"""The smoke benchmark's time budget: run ``ahmp bench --config smoke`` and print its wall time
against the 3-minute budget it is designed for on a 2-core machine (issue 5).

This is a measurement, not a test: the wall time depends on the machine and its load, so the
script prints the load average next to the figure and exits 0 whatever the time (exit 1 only
if the run itself fails).

Usage: PYTHONPATH=$PWD python scripts/bench_smoke_budget.py [--jobs 2] [--seed 0] [--out DIR]
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

#: The smoke config is sized to finish in under 3 minutes on the 2-core CI machine (issue 5).
SMOKE_BUDGET_S = 180.0


def main() -> int:
    """Run the smoke benchmark once in a fresh process and print its time against the budget."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--jobs", type=int, default=2)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--out", type=Path, default=None, help="output folder (default: a temporary one)")
    ap.add_argument("--smoke", action="store_true",
                    help="time 'ahmp bench --help' instead of the smoke bench (checks the harness, in seconds)")
    args = ap.parse_args()
    with tempfile.TemporaryDirectory(prefix="ahmp-smoke-") as tmp:
        out = args.out or Path(tmp) / "smoke"
        cmd = [sys.executable, "-m", "ahmp_ompl.cli", "bench", "--config", "smoke", "--out", str(out),
               "--jobs", str(args.jobs), "--seed", str(args.seed)]
        if args.smoke:
            cmd = [sys.executable, "-m", "ahmp_ompl.cli", "bench", "--help"]
        load = os.getloadavg()
        t0 = time.perf_counter()
        code = subprocess.run(cmd, check=False).returncode
        elapsed = time.perf_counter() - t0
    print(f"smoke bench: {elapsed:.1f} s of a {SMOKE_BUDGET_S:.0f} s budget ({elapsed / SMOKE_BUDGET_S:.2f}x), "
          f"--jobs {args.jobs}, {os.cpu_count()} cores, load average before {load[0]:.2f} "
          f"after {os.getloadavg()[0]:.2f}; exit {code}")
    return 0 if code == 0 else 1


if __name__ == "__main__":
    sys.exit(main())
