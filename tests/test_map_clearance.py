"""Capped clearances (measured up to what the network can tell apart) and clearances carried
across map updates bin exactly as clearances recomputed from scratch on the exact geometry, for
motions near and far from the changed cells; a cap below what the bins need is caught."""

from __future__ import annotations

import bisect
from pathlib import Path

import numpy as np
import pytest

from ahmp_ompl.ahmp.cost import ClearanceOracle, clearance_cap
from ahmp_ompl.belief import BeliefOptions
from ahmp_ompl.collision import CollisionChecker, CollisionOptions
from ahmp_ompl.errors import OptionsError
from ahmp_ompl.planner import AHMP, AHMPOptions
from ahmp_ompl.resources import default_scene
from ahmp_ompl.robot import RobotModel
from ahmp_ompl.scene import Scene
from ahmp_ompl.space import PlanningContext

THRESHOLDS = BeliefOptions().clearance_thresholds
#: Shares of a map cell that map evidence takes off a clearance (weak_fraction x cell size).
EVIDENCE_SHARES = (0.0, 0.5, 1.0)


def _bins(values: list[float], cell: float) -> list[tuple[int, ...]]:
    """The network's clearance bin of each value, with every share of map evidence applied."""
    return [tuple(bisect.bisect_right(THRESHOLDS, v - s * cell) for s in EVIDENCE_SHARES) for v in values]


def _motions(checker: CollisionChecker, rng: np.random.Generator, n: int) -> list[tuple[np.ndarray, np.ndarray]]:
    robot = checker.robot
    lo, hi = robot.lower, robot.upper
    out: list[tuple[np.ndarray, np.ndarray]] = []
    while len(out) < n:
        a = lo + (hi - lo) * rng.random(lo.size)
        b = np.clip(a + rng.normal(0.0, 0.25, lo.size), lo, hi)
        if checker.is_valid(a) and checker.is_valid(b):
            out.append((a, b))
    return out


def _blob(checker: CollisionChecker, motions: list[tuple[np.ndarray, np.ndarray]], rng: np.random.Generator,
          near: bool) -> np.ndarray:
    """A small cloud a few cm off a link along one motion (near), or anywhere in the tank (far)."""
    if not near:
        return rng.uniform((-1.6, -1.4, 0.1), (1.6, 1.4, 2.3), 3) + rng.normal(0.0, 0.03, (200, 3))
    a, b = motions[int(rng.integers(len(motions)))]
    q = a + rng.random() * (b - a)
    robot = checker.robot
    p = robot.link_position(q, robot.link_names[int(rng.integers(len(robot.link_names)))])
    direction = rng.normal(size=3)
    offset = direction / np.linalg.norm(direction) * rng.uniform(0.04, 0.16)
    return p + offset + rng.normal(0.0, 0.01, (200, 3))


def _bin_mismatches(uvms_robot: RobotModel, uvms_srdf: Path, cap_of: object, updates: int = 10) -> tuple[int, int]:
    """(mismatched bins, motions compared) of a capped oracle against an exact one, both kept
    across random map updates near and far from the motions."""
    scene = Scene.from_yaml(default_scene())
    checker = CollisionChecker(uvms_robot, scene, CollisionOptions(srdf=uvms_srdf).exact())
    rng = np.random.default_rng(3)
    motions = _motions(checker, rng, 12)
    capped = ClearanceOracle(lambda q, cap: checker.clearance(q, cap=cap), cap=lambda: cap_of(scene))  # type: ignore[operator]
    exact = ClearanceOracle(lambda q, cap: checker.clearance(q, cap=cap))
    base = rng.uniform((-1.7, -1.4, 0.05), (-1.6, 1.4, 2.4), (600, 3))  # a scan of the back wall
    bad = compared = 0
    for world in range(updates):
        scene.update_map(np.vstack([base, _blob(checker, motions, rng, near=world % 2 == 0)]), mode="replace")
        checker.sync()
        got = [capped.motion(a, b, world) for a, b in motions]
        want = [exact.motion(a, b, world) for a, b in motions]
        cap = capped.cap(world)
        assert cap is not None
        assert np.allclose(got, np.minimum(want, cap), atol=1e-5)  # exactly min(clearance, cap)
        cell = max(o.occupancy.resolution for o in scene if o.type == "octree" and o.occupancy is not None)
        bad += sum(g != w for g, w in zip(_bins(got, cell), _bins(want, cell), strict=True))
        compared += len(motions)
    return bad, compared


def test_capped_clearance_bins_as_the_exact_one_across_map_updates(uvms_robot: RobotModel, uvms_srdf: Path) -> None:
    """With the planner's cap, every motion's clearance bins as the exact one after every map
    update (with any share of map evidence); a cap below the top threshold is caught."""
    thresholds = THRESHOLDS
    bad, compared = _bin_mismatches(uvms_robot, uvms_srdf, lambda scene: clearance_cap(thresholds, scene))
    assert compared == 120 and bad == 0
    # the comparison can fail: a cap just under the top threshold puts wide motions in "moderate"
    bad_low, _ = _bin_mismatches(uvms_robot, uvms_srdf, lambda scene: 0.9 * max(thresholds), updates=2)
    assert bad_low > 0


def test_clearance_cap_is_validated_and_covers_map_evidence() -> None:
    """The cap is above the top threshold by at least a map cell; a bad cap is refused."""
    scene = Scene(name="s")
    assert clearance_cap((0.05, 0.10)) > 0.10
    scene.update_map(np.array([[0.0, 0.0, 0.0]]), resolution=0.05)
    assert clearance_cap((0.05, 0.10), scene) >= 0.15
    with pytest.raises(OptionsError, match="cap"):
        ClearanceOracle(lambda q, cap: 1.0, cap=0.0)
    oracle = ClearanceOracle(lambda q, cap: 1.0 if cap is None else min(1.0, cap), cap=lambda: float("nan"))
    with pytest.raises(OptionsError, match="cap"):
        oracle.at(np.zeros(2), 0)


def test_planner_features_after_map_updates_match_a_recomputation(uvms_robot: RobotModel, uvms_srdf: Path,
                                                                  uvms_home: np.ndarray) -> None:
    """The clearance features of cached motions (carried across map updates far from them,
    measured again near them) equal a fresh measurement in the new map (capped as the
    planner's; the cap itself is compared with exact distances above), and the near updates
    do move them."""
    scene = Scene.from_yaml(default_scene())
    ctx = PlanningContext(uvms_robot, scene, collision=CollisionOptions(srdf=uvms_srdf), reference=uvms_home)
    planner = AHMP(ctx.si, AHMPOptions(max_samples=500, seed=5), context=ctx)
    rng = np.random.default_rng(7)
    for a, b in _motions(ctx.exact_checker, rng, 8):
        if ctx.path_is_valid(np.array([a, b])):
            planner.hms.add(np.array([a, b]), np.array([-1, -1]), length=float(np.linalg.norm(b - a)),
                            min_clearance=float("nan"), world_version=planner.world.version)
    base = rng.uniform((-1.7, -1.4, 0.05), (-1.6, 1.4, 2.4), (600, 3))  # a scan of the back wall
    compared = moved = 0
    last: dict[int, float] = {}
    for k in range(9):
        world = planner.world.version
        for prim in list(planner.hms.primitives.values()):
            if not planner._primitive_valid(prim, world):
                planner.hms.remove(prim.pid)
                continue
            got = planner._features(prim).min_clearance
            fresh = ClearanceOracle(lambda q, cap: ctx.exact_checker.clearance(q, cap=cap), cap=planner._clearance_cap)
            assert got == pytest.approx(fresh.path(prim.waypoints, prim.vertex_ids, None, world), abs=1e-6), (k, prim.pid)
            compared += 1
            moved += prim.pid in last and abs(last[prim.pid] - got) > 1e-6
            last[prim.pid] = got
        prims = list(planner.hms.primitives.values())
        assert prims
        # the next update: a blob a few cm off a cached motion (after rounds 2, 5, 8), or behind
        # the vehicle (a far one right after a near one clears the near cells: re-measured there)
        if k % 3 == 2:
            wp = prims[int(rng.integers(len(prims)))].waypoints
            q = wp[0] + rng.random() * (wp[1] - wp[0])
            link = uvms_robot.link_names[int(rng.integers(len(uvms_robot.link_names)))]
            d = rng.normal(size=3)
            blob = uvms_robot.link_position(q, link) + d / np.linalg.norm(d) * rng.uniform(0.04, 0.30)
        else:
            blob = rng.uniform((-1.6, -1.3, 0.5), (-1.4, 1.3, 2.2))
        scene.update_map(np.vstack([base, blob + rng.normal(0.0, 0.005, (100, 3))]), mode="replace")
    assert compared >= 20 and moved > 0
    assert planner.map_repair.stats.get("primitives_carried", 0) > 0  # some were carried, not re-measured
