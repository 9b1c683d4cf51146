#!/usr/bin/env python
"""How far the vehicle travels on whole-body paths, against the straight line, before and after
:func:`ahmp_ompl.shortening.shorten_path`: ``urdf/uvms_wholebody.urdf`` in the tank, from ``home``
through the ten goals of ``urdf/scenes/tank_wholebody_goals.yaml`` (each leg starts at the
previous goal), with OMPL's RRTConnect (its own simplifier already applied, as ``ahmp plan``
does) and with AHMP on a fresh roadmap (``w_energy`` 0, the search cost of the code before, and
the CLI's vehicle default :data:`ahmp_ompl.cli.ahmp.VEHICLE_W_ENERGY`).

Per planner it prints the vehicle's translation summed over the legs (m), the straight-line sum
(the distance between each leg's end positions), their ratio, before and after shortening, and
that every shortened path passes a dense re-check with the other collision backend (fcl, exact
geometry, every non-adjacent self pair).

    python scripts/bench_vehicle_travel.py            # roadmap of 1,500 milestones
    python scripts/bench_vehicle_travel.py --smoke    # 300 milestones, 4 goals
"""

from __future__ import annotations

import argparse
import os
import time

import numpy as np
import yaml

from ahmp_ompl.ahmp import AHMP, AHMPOptions
from ahmp_ompl.cli.ahmp import VEHICLE_W_ENERGY
from ahmp_ompl.cli.plan import plan_legs_ompl
from ahmp_ompl.collision import CollisionChecker
from ahmp_ompl.resources import data_dir, wholebody_robot
from ahmp_ompl.roadmap import Roadmap
from ahmp_ompl.shortening import ShortenOptions, shorten_path, vehicle_travel
from ahmp_ompl.space import PlanningContext, load_problem, seed_ompl

#: Dense re-check step (rad or m) of the shortened paths with the other backend.
RECHECK_STEP = 0.005


def _ahmp_legs(ctx: PlanningContext, home: np.ndarray, goals: list[np.ndarray], roadmap: Roadmap | None,
               samples: int, w_energy: float, time_limit: float) -> tuple[list[np.ndarray | None], Roadmap | None]:
    """AHMP's legs (a fresh memory; the roadmap grown once and shared), and the roadmap."""
    planner = AHMP(ctx.si, AHMPOptions(max_samples=samples, seed=0, w_energy=w_energy, roadmap=roadmap), context=ctx)
    planner.ensure_roadmap()
    out: list[np.ndarray | None] = []
    current = home
    for g in goals:
        deadline = time.perf_counter() + time_limit
        res = planner.query(current, g, ptc=lambda d=deadline: time.perf_counter() >= d)
        path = None if res.path is None else np.asarray(res.path)
        out.append(path if path is not None and ctx.path_is_valid(path) else None)
        current = g
    return out, planner.roadmap


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--samples", type=int, default=1500, help="AHMP roadmap milestones (default 1500)")
    ap.add_argument("--time", type=float, default=5.0, help="planning time per leg, s (default 5)")
    ap.add_argument("--smoke", action="store_true", help="300 milestones, the first 4 goals")
    args = ap.parse_args()
    samples = 300 if args.smoke else args.samples
    seed_ompl(0)
    problem = load_problem(wholebody_robot())
    ctx = problem.context
    doc = yaml.safe_load((data_dir() / "scenes" / "tank_wholebody_goals.yaml").read_text(encoding="utf-8"))
    goals = [np.asarray(g, dtype=float) for g in doc["goals"]][: 4 if args.smoke else None]
    robot = ctx.robot
    veh = np.array([n in ctx.vehicle_joints and robot.joints[n].type == "prismatic" for n in robot.joint_names])
    verifier = CollisionChecker(robot, ctx.scene, ctx.checker.options.verifier("fcl"))
    print(f"{len(goals)} whole-body goals from home; load average {', '.join(f'{x:.1f}' for x in os.getloadavg())}")
    runs: dict[str, list[np.ndarray | None]] = {}
    t0 = time.perf_counter()
    runs["RRTConnect"] = [leg.path if leg.solved else None
                          for leg in plan_legs_ompl(ctx, problem.home, goals, planner="rrtconnect", time_limit=args.time)]
    roadmap = None
    for w in (0.0, VEHICLE_W_ENERGY):
        runs[f"AHMP w_energy {w:g} ({samples} milestones)"], roadmap = _ahmp_legs(
            ctx, problem.home, goals, roadmap, samples, w, args.time)
    print(f"planned in {time.perf_counter() - t0:.1f} s")
    for name, paths in runs.items():
        starts = [problem.home, *goals[:-1]]
        straight = before = after = 0.0
        solved = valid = 0
        for a, b, p in zip(starts, goals, paths, strict=True):
            if p is None:
                continue
            solved += 1
            short = shorten_path(ctx, p, options=ShortenOptions(seed=0))
            straight += float(np.linalg.norm((b - a)[veh]))
            before += vehicle_travel(p, veh)
            after += vehicle_travel(short, veh)
            valid += verifier.first_invalid_segment(short, RECHECK_STEP) is None
        print(f"{name}: {solved}/{len(goals)} legs; vehicle travel {before:.2f} m before, {after:.2f} m after "
              f"shortening, straight line {straight:.2f} m (ratio {before / straight:.2f} -> {after / straight:.2f}); "
              f"{valid}/{solved} shortened paths valid on fcl")


if __name__ == "__main__":
    main()
