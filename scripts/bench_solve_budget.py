#!/usr/bin/env python
"""How far past its budget ``ss.solve(budget)`` returns on a fresh AHMP planner (UVMS in the
tank, a query whose straight motion is blocked, no store): the status, the roadmap grown and the
overshoot (wall time of ``ss.solve`` minus the budget; ``ss.setup()`` runs before, untimed, as
in ``ompl.tools.Benchmark``). The budgets take turns round by round, so that machine load hits
them alike; the first solve of the process (numba's kernels loaded inside it) is reported apart.

Usage: PYTHONPATH=$PWD python scripts/bench_solve_budget.py [--rounds 5] [--budgets 0,1e-6,1e-3,0.01,0.05,0.2]
"""

from __future__ import annotations

import argparse
import os
import time


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--rounds", type=int, default=5, help="solves per budget (default 5)")
    ap.add_argument("--budgets", default="0,1e-6,1e-3,0.01,0.05,0.2", help="comma-separated budgets in seconds")
    ap.add_argument("--smoke", action="store_true", help="one round of the budgets 0 and 1e-3 (seconds)")
    args = ap.parse_args(argv)
    if args.smoke:
        args.rounds, args.budgets = 1, "0,1e-3"
    budgets = [float(b) for b in args.budgets.split(",")]

    import numpy as np  # noqa: PLC0415 - after argument parsing
    from ompl import geometric as og  # noqa: PLC0415
    from ompl import util as ou  # noqa: PLC0415

    from ahmp_ompl.ahmp.planner import AHMP, AHMPOptions  # noqa: PLC0415
    from ahmp_ompl.bench.problem import load_uvms_problem  # noqa: PLC0415

    ou.setLogLevel(ou.LOG_NONE)
    ctx = load_uvms_problem()
    rng = np.random.default_rng(3)
    while True:  # a valid start and goal whose straight motion is blocked
        a, b = (rng.uniform(ctx.robot.lower, ctx.robot.upper) for _ in range(2))
        if ctx.si.isValid(ctx.state(a)) and ctx.si.isValid(ctx.state(b)) and not ctx.si.checkMotion(
                ctx.state(a), ctx.state(b)):
            break

    def one(budget: float) -> tuple[str, int, float]:
        planner = AHMP(ctx.si, AHMPOptions(seed=0), context=ctx)
        ss = og.SimpleSetup(ctx.si)
        ss.setPlanner(planner)
        ss.setStartAndGoalStates(ctx.state(a), ctx.state(b))
        ss.setup()
        t = time.perf_counter()
        status = ss.solve(budget)
        dt = time.perf_counter() - t
        n = planner.roadmap.n_vertices if planner.roadmap is not None else 0
        return str(status).rsplit(".", 1)[-1], n, dt - budget

    first = one(budgets[-1])
    print(f"load {os.getloadavg()[0]:.1f}; max_samples {AHMPOptions().max_samples}")
    print(f"first solve of the process (budget {budgets[-1]:g} s): {first[0]}, {first[1]} milestones, "
          f"{first[2] * 1e3:.0f} ms past the budget")
    rows: dict[float, list[tuple[str, int, float]]] = {b: [] for b in budgets}
    for _ in range(args.rounds):
        for budget in budgets:
            rows[budget].append(one(budget))
    print(f"{'budget s':>9} {'statuses':>22} {'milestones':>12} {'past budget ms: median':>24} {'max':>7}")
    for budget, rs in rows.items():
        over = np.array([r[2] for r in rs]) * 1e3
        statuses = ",".join(sorted({r[0] for r in rs}))
        mil = f"{min(r[1] for r in rs)}-{max(r[1] for r in rs)}"
        print(f"{budget:>9g} {statuses:>22} {mil:>12} {np.median(over):>24.1f} {over.max():>7.1f}")
    print(f"load {os.getloadavg()[0]:.1f}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
