"""Map soak: random point clouds dropped on cached paths (and cleared) between a few hundred UVMS
queries; every returned path re-checked on the exact geometry by python-fcl against the cloud's
octree alone (the robot's links vs fcl's own octree of the cells) and by coal against the tank's
primitives and the robot itself (every non-adjacent self pair)."""

from __future__ import annotations

import dataclasses
import math
import time
from pathlib import Path

import numpy as np
import pytest

from ahmp_ompl.collision import CollisionChecker, CollisionOptions
from ahmp_ompl.planner import AHMP, AHMPOptions
from ahmp_ompl.resources import default_scene
from ahmp_ompl.results import Status
from ahmp_ompl.robot import RobotModel
from ahmp_ompl.scene import Scene
from ahmp_ompl.space import PlanningContext

#: Joint-space step (rad) of the exact re-checks (the planner's certified step is ~0.0085).
RECHECK_STEP = 0.004
QUERIES = 150
P_MAP_CHANGE = 0.3
#: Share of the map changes dropped away from the cached paths (a cluster 1-1.5 m from a point
#: on one, merged into the map): the primitives they do not touch are carried into the new world
#: unchecked, the others re-checked; the soak exercises both.
P_FAR_CHANGE = 0.5


class _Judge:
    """Exact re-check of segments, memoized per scene version."""

    def __init__(self, checker: CollisionChecker) -> None:
        self.checker = checker
        self.memo: dict[tuple[bytes, bytes, int], bool] = {}

    def path_ok(self, path: np.ndarray, version: int) -> bool:
        c = self.checker
        if c.in_collision(path[0]):
            return False
        for a, b in zip(path[:-1], path[1:], strict=True):
            key = (a.tobytes(), b.tobytes(), version)
            if key not in self.memo:
                n = max(1, math.ceil(float(np.linalg.norm(b - a)) / RECHECK_STEP))
                self.memo[key] = c.segment_free(a, b, n)
            if not self.memo[key]:
                return False
        return True


@pytest.mark.slow
def test_map_soak_no_invalid_path(uvms_robot: RobotModel, uvms_srdf: Path, uvms_home: np.ndarray,
                                  tank_goals: dict[str, object]) -> None:
    t0 = time.perf_counter()
    scene = Scene.from_yaml(default_scene())
    ctx = PlanningContext(uvms_robot, scene, collision=CollisionOptions(srdf=uvms_srdf), reference=uvms_home)
    planner = AHMP(ctx.si, AHMPOptions(max_samples=500, seed=11), context=ctx)
    planner.ensure_roadmap()
    verifier = ctx.checker.options.verifier
    cloud_only = Scene(name="cloud_only")
    no_self = dataclasses.replace(verifier("fcl"), self_collision=False)
    with_cloud = _Judge(CollisionChecker(uvms_robot, cloud_only, no_self, reference=uvms_home))
    primitives = _Judge(CollisionChecker(uvms_robot, Scene.from_yaml(default_scene()), verifier("coal"),
                                         reference=uvms_home))
    rng = np.random.default_rng(12)
    goals = [np.asarray(g, dtype=float) for g in tank_goals["goals"]]  # type: ignore[union-attr]
    start = np.asarray(uvms_home, dtype=float)
    solved = invalid = changes = cleared = 0
    failures: list[str] = []
    for n in range(QUERIES):
        if rng.random() < P_MAP_CHANGE and len(planner.hms):
            changes += 1
            before = scene["map"].occupancy if "map" in scene else None
            if rng.random() < 0.25:
                scene.update_map(np.zeros((0, 3)))
                cleared += 1
            else:
                prims = list(planner.hms)
                wp = prims[int(rng.integers(len(prims)))].waypoints
                k = int(rng.integers(len(wp) - 1))
                q = wp[k] + rng.random() * (wp[k + 1] - wp[k])
                link = ctx.robot.link_names[int(rng.integers(len(ctx.robot.link_names)))]
                centre = ctx.robot.link_position(q, link)
                far = rng.random() < P_FAR_CHANGE
                if far:
                    away = rng.normal(size=3)
                    centre = centre + float(rng.uniform(1.0, 1.5)) * away / np.linalg.norm(away)
                pts = centre + rng.normal(0.0, float(rng.uniform(0.01, 0.05)), (int(rng.integers(20, 400)), 3))
                scene.update_map(pts, mode="merge" if far or rng.random() < 0.5 else "replace")
            if not ctx.checker.is_valid(start):  # never trap the robot where it stands
                scene.update_map(before.centers() if before is not None else np.zeros((0, 3)))
            if "map" in cloud_only:
                cloud_only.remove("map")
            cloud_only.add(scene["map"])  # the judge's scene: the same cells, nothing else
        goal = goals[int(rng.integers(len(goals)))]
        if rng.random() < 0.3:
            cand = np.clip(goal + rng.normal(0.0, 0.2, goal.size), uvms_robot.lower, uvms_robot.upper)
            if ctx.checker.is_valid(cand):
                goal = cand
        if not ctx.checker.is_valid(goal):
            continue
        res = planner.query(start, goal, ptc=_deadline(1.5))
        if res.status in (Status.CRASH, Status.ABORT):
            failures.append(f"query {n}: {res.status}")
        if not res.solved:
            continue
        solved += 1
        path = np.ascontiguousarray(res.path, dtype=float)
        ends = np.allclose(path[0], start) and np.allclose(path[-1], goal)
        if not (ends and with_cloud.path_ok(path, cloud_only.version) and primitives.path_ok(path, 0)):
            invalid += 1
            failures.append(f"query {n}: {res.source} path invalid")
        start = goal
    stats = planner.map_repair.stats
    print(f"map soak: {solved} solved, {invalid} invalid, {changes} map changes ({cleared} cleared), "
          f"{time.perf_counter() - t0:.1f} s, repair {stats}")
    assert invalid == 0 and not failures, failures[:5]
    # map changes wait for a cached path and the random stream follows what was solved in time,
    # so the counts vary with the machine (38-41 changes seen): floors that show the soak changed
    # the map often and cleared it several times
    assert changes >= 25 and cleared >= 3
    # queries run on a 1.5 s budget, so how many are solved depends on the machine (90 and 130+
    # of 150 seen on the same code): the floor only keeps the zero-invalid verdict from being vacuous
    assert solved >= 0.4 * QUERIES
    assert stats.get("primitives_carried", 0) > 0 and stats.get("primitives_rechecked", 0) > 0
    assert 0 < stats["edges_stale"] < stats["edges"]


def _deadline(seconds: float):  # type: ignore[no-untyped-def]
    end = time.perf_counter() + seconds
    return lambda: time.perf_counter() >= end
