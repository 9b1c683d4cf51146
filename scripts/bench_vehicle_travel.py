#!/usr/bin/env python
"""How far the vehicle travels on whole-body paths, against the straight line:
``urdf/uvms_wholebody.urdf`` in the tank, from ``home`` through the ten goals of
``urdf/scenes/tank_wholebody_goals.yaml`` (each leg starts at the previous goal).

Planners, on the same goal sequence:

* OMPL's RRTConnect with its own simplifier, then shortened by
  :func:`ahmp_ompl.shortening.shorten_path` as ``ahmp plan`` returns its legs;
* AHMP on one roadmap (grown once and shared; each variant a fresh memory), as it returns its
  paths: with ``AHMPOptions.shorten`` off and ``w_energy`` 0 (no shortening, joint-space
  length), off with ``w_energy`` 0.1, on with ``w_energy`` 0, and with the defaults (shortening
  on; ``w_energy`` unset, which on the vehicle is :data:`ahmp_ompl.ahmp.options.VEHICLE_W_ENERGY`).
  The AHMP variants plan each leg in turn (interleaved), so their time ratio survives the load.

Per planner it prints the vehicle's translation summed over the legs (m), the straight-line sum
(the distance between each leg's end positions) and their ratio; for AHMP the mean time per leg
against the unshortened run's, and that every returned path is the cached primitive it names; and
that every returned path passes the dense re-check and a re-check with the other collision
backend (fcl, exact geometry, every non-adjacent self pair).

Then what shortening costs per searched query on the 5-D UVMS (heave + arm) of the paper's
benchmark: AHMP with its memory off (every query searched, as the ablation does) with and without
shortening, in turns, over every pair of the tank goals, on a seeded roadmap of ``--uvms-samples``
milestones (read from the scaling benchmark's cache ``--cache-dir`` when it is there).

    python scripts/bench_vehicle_travel.py                         # 1,500 (8-D) and 30,000 (5-D) milestones
    python scripts/bench_vehicle_travel.py --smoke                 # 300 milestones, 4 goals
"""

from __future__ import annotations

import argparse
import itertools
import os
import time
from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np
import yaml

from ahmp_ompl.ahmp import AHMP, AHMPOptions
from ahmp_ompl.bench import load_tank_goals, load_uvms_problem
from ahmp_ompl.cli.plan import plan_legs_ompl, shorten_legs
from ahmp_ompl.collision import CollisionChecker
from ahmp_ompl.resources import data_dir, wholebody_robot
from ahmp_ompl.roadmap import Roadmap, RoadmapOptions
from ahmp_ompl.shortening import vehicle_travel
from ahmp_ompl.space import PlanningContext, load_problem, seed_ompl

#: Dense re-check step (rad or m) of the returned paths with the other backend.
RECHECK_STEP = 0.005
#: The AHMP variants: label -> (shorten, w_energy; None = the default).
VARIANTS: dict[str, tuple[bool, float | None]] = {
    "AHMP shorten off, w_energy 0": (False, 0.0),
    "AHMP shorten off, w_energy 0.1": (False, 0.1),
    "AHMP shorten on, w_energy 0": (True, 0.0),
    "AHMP defaults (shorten on, w_energy 0.1)": (True, None),
}


@dataclass
class Run:
    """The legs of one planner: paths (``None`` when not solved), times, cached == returned."""

    paths: list[np.ndarray | None] = field(default_factory=list)
    times: list[float] = field(default_factory=list)
    cached: int = 0


def _ahmp_runs(ctx: PlanningContext, home: np.ndarray, goals: list[np.ndarray], samples: int,
               time_limit: float) -> dict[str, Run]:
    """Every AHMP variant's legs, interleaved leg by leg, on one shared roadmap."""
    first = AHMP(ctx.si, AHMPOptions(max_samples=samples, seed=0), context=ctx)
    first.ensure_roadmap()
    planners = {name: AHMP(ctx.si, AHMPOptions(max_samples=samples, seed=0, shorten=sh, w_energy=w,
                                                roadmap=first.roadmap), context=ctx)
                for name, (sh, w) in VARIANTS.items()}
    runs = {name: Run() for name in planners}
    starts = [home, *goals[:-1]]
    for s, g in zip(starts, goals, strict=True):
        for name, planner in planners.items():
            deadline = time.perf_counter() + time_limit
            res = planner.query(s, g, ptc=lambda d=deadline: time.perf_counter() >= d)
            path = None if res.path is None else np.asarray(res.path)
            run = runs[name]
            run.paths.append(path if path is not None and ctx.path_is_valid(path) else None)
            run.times.append(res.time_s)
            prim = planner.hms.primitives.get(res.primitive_id) if res.primitive_id is not None else None
            run.cached += bool(prim is not None and path is not None and prim.waypoints.shape == path.shape
                               and np.allclose(prim.waypoints, path, atol=1e-9))
    return runs


def _uvms_roadmap(ctx: PlanningContext, samples: int, cache: Path) -> Roadmap:
    """The seeded 5-D roadmap (k 10), from the scaling benchmark's cache file when present."""
    file = cache / f"uvms_{samples}_s0_k10.npz"
    if file.is_file():
        data = dict(np.load(file))
        data.pop("build_s", None)
        return Roadmap.from_arrays(data)
    from ahmp_ompl.roadmap.batch import build_roadmap_batched  # noqa: PLC0415 - numba: not at import

    builder = build_roadmap_batched(ctx, RoadmapOptions(max_samples=samples, seed=0, k_neighbors=10))
    assert builder is not None and builder.roadmap is not None
    return builder.roadmap


def shortening_cost(samples: int, cache: Path, n_goals: int | None) -> None:
    """Per searched query on the 5-D UVMS: time and path length with and without shortening."""
    ctx = load_uvms_problem()
    _home, goals = load_tank_goals()
    rm = _uvms_roadmap(ctx, samples, cache)
    base = AHMPOptions(max_samples=rm.n_vertices, seed=0, roadmap=rm, use_hms=False, cache_paths=False)
    planners = {on: AHMP(ctx.si, replace(base, shorten=on), context=ctx) for on in (False, True)}
    pairs = list(itertools.combinations(range(len(goals) if n_goals is None else n_goals), 2))
    planners[False].query(goals[0], goals[1])  # untimed: the search structures and kernels
    times: dict[bool, list[float]] = {False: [], True: []}
    lengths: dict[bool, float] = {False: 0.0, True: 0.0}
    valid = 0
    rng = np.random.default_rng(0)
    for i, j in pairs:
        for on in ((False, True) if rng.random() < 0.5 else (True, False)):  # who goes first drawn per pair
            res = planners[on].query(goals[i], goals[j])
            assert res.path is not None
            times[on].append(res.time_s)
            lengths[on] += float(np.linalg.norm(np.diff(res.path, axis=0), axis=1).sum())
            valid += on and ctx.path_is_valid(res.path)
    off, on_ = (1e3 * float(np.median(times[k])) for k in (False, True))
    print(f"5-D UVMS, {rm.n_vertices} milestones, {len(pairs)} goal pairs, every query searched: median "
          f"{off:.2f} ms unshortened, {on_:.2f} ms shortened (+{on_ - off:.2f} ms, {on_ / off:.2f}x; means "
          f"{1e3 * np.mean(times[False]):.2f} / {1e3 * np.mean(times[True]):.2f} ms); joint-space length "
          f"{lengths[True] / lengths[False]:.2f}x the unshortened; {valid}/{len(pairs)} shortened paths valid "
          f"(dense re-check); load average {', '.join(f'{x:.1f}' for x in os.getloadavg())}")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--samples", type=int, default=1500, help="AHMP roadmap milestones (default 1500)")
    ap.add_argument("--time", type=float, default=5.0, help="planning time per leg, s (default 5)")
    ap.add_argument("--uvms-samples", type=int, default=30000,
                    help="5-D roadmap milestones of the shortening-cost part (default 30000; 0 skips it)")
    ap.add_argument("--cache-dir", type=Path, default=Path("/tmp/ahmp_scaling"),
                    help="roadmap cache of scripts/bench_scaling.py (default /tmp/ahmp_scaling)")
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
    print(f"{len(goals)} whole-body goals from home, AHMP on {samples} milestones; load average "
          f"{', '.join(f'{x:.1f}' for x in os.getloadavg())}")
    legs = plan_legs_ompl(ctx, problem.home, goals, planner="rrtconnect", time_limit=args.time)
    runs: dict[str, Run] = {
        "RRTConnect (OMPL's simplifier)": Run([leg.path if leg.solved else None for leg in legs]),
        "RRTConnect shortened (as ahmp plan returns it)": Run(
            [leg.path if leg.solved else None for leg in shorten_legs(ctx, legs, seed=0)]),
    }
    runs.update(_ahmp_runs(ctx, problem.home, goals, samples, args.time))
    base = np.mean(runs["AHMP shorten off, w_energy 0"].times)
    starts = [problem.home, *goals[:-1]]
    for name, run in runs.items():
        straight = travel = 0.0
        solved = valid = 0
        for a, b, p in zip(starts, goals, run.paths, strict=True):
            if p is None:
                continue
            solved += 1
            straight += float(np.linalg.norm((b - a)[veh]))
            travel += vehicle_travel(p, veh)
            valid += verifier.first_invalid_segment(p, RECHECK_STEP) is None
        line = (f"{name}: {solved}/{len(goals)} legs; vehicle travel {travel:.2f} m, straight line "
                f"{straight:.2f} m, ratio {travel / max(straight, 1e-12):.2f}; {valid}/{solved} valid on fcl")
        if run.times:
            line += (f"; {1e3 * float(np.mean(run.times)):.1f} ms per leg ({float(np.mean(run.times)) / base:.2f}x "
                     f"the unshortened w_energy-0 run); {run.cached}/{solved} returned == cached")
        print(line)
    if args.uvms_samples:
        shortening_cost(300 if args.smoke else args.uvms_samples, args.cache_dir, 4 if args.smoke else None)


if __name__ == "__main__":
    main()
