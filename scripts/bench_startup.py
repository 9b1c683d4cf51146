#!/usr/bin/env python
"""Start-up time of the ``ahmp`` command: ``ahmp --help`` and ``ahmp plan --help`` against a bare
``python -c pass``, in fresh processes, interleaved (one round runs each command once, in turn),
so that the machine's load affects all of them alike.

Prints the median and the minimum wall time of each command over ``--runs`` rounds, the time past
the bare interpreter, and the load average. The target (issue 24) is ``ahmp --help`` <= 0.5 s.

``--other CHECKOUT`` adds the same two ``ahmp`` commands run from another checkout's code (e.g. an
older commit in a ``git worktree``), interleaved with these, for a ratio that survives the load.

Usage: PYTHONPATH=$PWD python scripts/bench_startup.py [--runs 15] [--other CHECKOUT]
"""

from __future__ import annotations

import argparse
import os
import statistics
import subprocess
import sys
import time

#: Each command, as the user types it, and the argv that runs it from this checkout.
COMMANDS: tuple[tuple[str, tuple[str, ...]], ...] = (
    ("python -c pass", ("-c", "pass")),
    ("ahmp --help", ("-m", "ahmp_ompl.cli", "--help")),
    ("ahmp plan --help", ("-m", "ahmp_ompl.cli", "plan", "--help")),
)
#: The start-up target of ``ahmp --help`` (s).
HELP_TARGET_S = 0.5


def _wall(argv: tuple[str, ...], checkout: str | None) -> float:
    env = dict(os.environ)
    if checkout is not None:
        env["PYTHONPATH"] = checkout
    t0 = time.perf_counter()
    subprocess.run([sys.executable, *argv], stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, check=True,
                   env=env, cwd=checkout)
    return time.perf_counter() - t0


def main() -> int:
    """Run the rounds and print the table."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--runs", type=int, default=15, help="rounds (default 15)")
    ap.add_argument("--other", metavar="CHECKOUT", help="also time the ahmp commands of this checkout")
    ap.add_argument("--smoke", action="store_true", help="one round (seconds)")
    args = ap.parse_args()
    if args.smoke:
        args.runs = 1
    runs: list[tuple[str, tuple[str, ...], str | None]] = [(name, argv, None) for name, argv in COMMANDS]
    if args.other:
        runs += [(f"{name} [other]", argv, args.other) for name, argv in COMMANDS[1:]]
    load = os.getloadavg()
    times: dict[str, list[float]] = {name: [] for name, _, _ in runs}
    for _name, argv, checkout in runs:  # one warm-up round: the OS file cache
        _wall(argv, checkout)
    for _ in range(args.runs):
        for name, argv, checkout in runs:
            times[name].append(_wall(argv, checkout))
    bare = statistics.median(times[COMMANDS[0][0]])
    print(f"{args.runs} interleaved rounds, {os.cpu_count()} cores, load average {load[0]:.2f} before, "
          f"{os.getloadavg()[0]:.2f} after")
    for name, _, _ in runs:
        med = statistics.median(times[name])
        print(f"  {name:26s} median {med:.3f} s, min {min(times[name]):.3f} s, past the interpreter "
              f"{med - bare:+.3f} s")
    help_med = statistics.median(times["ahmp --help"])
    if args.other:
        other = statistics.median(times["ahmp --help [other]"])
        print(f"ahmp --help: other checkout / this one {other / help_med:.2f}x (median wall times)")
    print(f"ahmp --help: {help_med:.3f} s median (target <= {HELP_TARGET_S} s: "
          f"{'met' if help_med <= HELP_TARGET_S else 'missed'})")
    return 0


if __name__ == "__main__":
    sys.exit(main())
