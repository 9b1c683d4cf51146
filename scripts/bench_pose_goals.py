#!/usr/bin/env python
"""Whole-body pose and position goals that are reachable by construction: the tool (``tcp``) pose
of random valid 8-D configurations of ``urdf/uvms_wholebody.urdf`` in the tank (uniform within the
limits, collision-free with the planning margins), solved from ``home`` as ``ahmp plan
--goal-pose`` / ``--goal-xyz`` solve them (:func:`ahmp_ompl.wholebody_ik.solve_wholebody_ik`, seed 0).

Prints, per goal kind, the success count and rate, the median and 90th-percentile solve time and
the first failure messages. Each solution is re-checked: within the limits, collision-free, tool
within the tolerances of the target.

    python scripts/bench_pose_goals.py             # 30 poses (the issue's set size), both kinds
    python scripts/bench_pose_goals.py --smoke     # 6 poses, both kinds
    python scripts/bench_pose_goals.py --poses 100 --seed 3 --kinds pose

Times are wall-clock seconds of one process on a shared machine: compare runs made under the same
load (the script prints ``os.getloadavg()``).
"""

from __future__ import annotations

import argparse
import os
import statistics
import time

import numpy as np
import pinocchio as pin

from ahmp_ompl.errors import UnreachableGoalError
from ahmp_ompl.resources import wholebody_robot
from ahmp_ompl.space import PlanningContext, load_problem
from ahmp_ompl.wholebody_ik import WholeBodyIKOptions, solve_wholebody_ik

#: The end-effector link of the whole-body UVMS.
LINK = "tcp"
#: Poses of the full run and of --smoke.
FULL_POSES, SMOKE_POSES = 30, 6


def fk_targets(ctx: PlanningContext, n: int, seed: int) -> list[np.ndarray]:
    """Tool poses (root frame, 4x4) of ``n`` random valid configurations (seeded)."""
    rng = np.random.default_rng(seed)
    robot = ctx.robot
    out: list[np.ndarray] = []
    while len(out) < n:
        q = rng.uniform(robot.lower, robot.upper)
        if ctx.checker.is_valid(q):
            out.append(robot.link_pose(q, LINK))
    return out


def _check(ctx: PlanningContext, q: np.ndarray, target: np.ndarray, pose: bool, opts: WholeBodyIKOptions) -> bool:
    got = ctx.robot.link_pose(q, LINK)
    pos_ok = float(np.linalg.norm(got[:3, 3] - target[:3, 3])) < opts.position_tolerance
    rot_ok = not pose or float(np.linalg.norm(pin.log3(target[:3, :3] @ got[:3, :3].T))) < opts.orientation_tolerance
    return ctx.robot.within_limits(q) and not ctx.checker.in_collision(q) and pos_ok and rot_ok


def run_kind(ctx: PlanningContext, home: np.ndarray, targets: list[np.ndarray], pose: bool) -> None:
    opts = WholeBodyIKOptions()
    times: list[float] = []
    failures: list[str] = []
    solved = 0
    for t in targets:
        goal = t if pose else t[:3, 3]
        t0 = time.perf_counter()
        try:
            sols = solve_wholebody_ik(ctx.checker, LINK, goal, reference=home, vehicle_joints=ctx.vehicle_joints,
                                      options=opts, rng=0)
            ok = _check(ctx, sols[0], t, pose, opts)
            if not ok:
                failures.append("returned a solution that fails the re-check")
        except UnreachableGoalError as exc:
            ok = False
            failures.append(str(exc))
        times.append(time.perf_counter() - t0)
        solved += ok
    kind = "--goal-pose" if pose else "--goal-xyz"
    p90 = float(np.quantile(times, 0.9))
    print(f"{kind}: solved {solved}/{len(targets)} ({100.0 * solved / len(targets):.0f} %), "
          f"median {statistics.median(times):.3f} s, p90 {p90:.3f} s, max {max(times):.3f} s")
    for msg in failures[:3]:
        print(f"  miss: {msg}")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--poses", type=int, default=None, help=f"number of FK poses (default {FULL_POSES})")
    ap.add_argument("--seed", type=int, default=1, help="seed of the random configurations (default 1)")
    ap.add_argument("--kinds", default="pose,xyz", help="pose, xyz or both (default pose,xyz)")
    ap.add_argument("--smoke", action="store_true", help=f"{SMOKE_POSES} poses")
    args = ap.parse_args()
    n = args.poses or (SMOKE_POSES if args.smoke else FULL_POSES)
    problem = load_problem(wholebody_robot())
    ctx = problem.context
    targets = fk_targets(ctx, n, args.seed)
    print(f"{n} FK poses of random valid configurations (seed {args.seed}); load average "
          f"{', '.join(f'{x:.1f}' for x in os.getloadavg())}")
    for kind in args.kinds.split(","):
        run_kind(ctx, problem.home, targets, pose=kind.strip() == "pose")


if __name__ == "__main__":
    main()
