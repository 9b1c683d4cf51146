"""Capped clearances (measured up to what the network can tell apart) and clearances carried
across map updates bin exactly as clearances recomputed from scratch on the exact geometry, for
motions near and far from the changed cells; a cap below what the bins need is caught."""

from __future__ import annotations

import bisect
from pathlib import Path

import numpy as np
import pytest

from ahmp_ompl.ahmp.cost import ClearanceOracle, clearance_cap
from ahmp_ompl.ahmp.repair import MapRepair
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


def _bin_mismatches(uvms_robot: RobotModel, uvms_srdf: Path, cap_of: object, updates: int = 10,
                    carry: bool = True) -> tuple[int, int, int]:
    """(mismatched bins, motions compared, values carried) of a capped oracle (carrying values
    across map updates as the planner's does) against an exact one measuring every world
    afresh, over random map updates near and far from the motions."""
    scene = Scene.from_yaml(default_scene())
    ctx = PlanningContext(uvms_robot, scene, collision=CollisionOptions(srdf=uvms_srdf))
    checker = ctx.exact_checker
    tracker = scene.world
    repair = MapRepair(ctx, tracker)
    rng = np.random.default_rng(3)
    motions = _motions(checker, rng, 12)
    capped = ClearanceOracle(lambda q, cap: checker.clearance(q, cap=cap), cap=lambda: cap_of(scene),  # type: ignore[operator]
                             carry=repair.clearance_carries if carry else None)
    exact = ClearanceOracle(lambda q, cap: checker.clearance(q, cap=cap))
    base = rng.uniform((-1.7, -1.4, 0.05), (-1.6, 1.4, 2.4), (600, 3))  # a scan of the back wall
    bad = compared = 0
    for k in range(updates):
        scene.update_map(np.vstack([base, _blob(checker, motions, rng, near=k % 2 == 0)]), mode="replace")
        checker.sync()
        world = tracker.version
        got = [capped.motion(a, b, world) for a, b in motions]
        want = [exact.motion(a, b, world) for a, b in motions]
        cap = capped.cap(world)
        assert cap is not None
        cell = max(o.occupancy.resolution for o in scene if o.type == "octree" and o.occupancy is not None)
        bad += sum(g != w for g, w in zip(_bins(got, cell), _bins(want, cell), strict=True))
        bad += int(np.sum(np.abs(np.asarray(got) - np.minimum(want, cap)) > 1e-5))  # min(clearance, cap)
        compared += len(motions)
    return bad, compared, capped.carried


def test_capped_clearance_bins_as_the_exact_one_across_map_updates(uvms_robot: RobotModel, uvms_srdf: Path) -> None:
    """With the planner's cap, and values carried across map updates far from them, every
    motion's clearance is min(exact clearance, cap) and bins as the exact one after every map
    update (with any share of map evidence); a cap under the top threshold, or carrying values
    without looking at the changed cells, is caught."""
    thresholds = THRESHOLDS

    def cap_of(scene: Scene) -> float:
        return clearance_cap(thresholds, scene)

    bad, compared, carried = _bin_mismatches(uvms_robot, uvms_srdf, cap_of)
    assert compared == 120 and bad == 0 and carried > 0
    # the comparison can fail: a cap just under the top threshold puts wide motions in "moderate"
    bad_low, _, _ = _bin_mismatches(uvms_robot, uvms_srdf, lambda scene: 0.9 * max(thresholds), updates=2)
    assert bad_low > 0


def test_carrying_clearances_blindly_is_caught(uvms_robot: RobotModel, uvms_srdf: Path,
                                               monkeypatch: pytest.MonkeyPatch) -> None:
    """The near updates do move clearances: a carry that ignores the changed cells fails."""

    def blind(self: MapRepair, old: int, new: int, q: np.ndarray, value: float) -> bool:
        return self.region(old, new) is not None

    monkeypatch.setattr(MapRepair, "clearance_carries", blind)
    bad, _, _ = _bin_mismatches(uvms_robot, uvms_srdf, lambda scene: clearance_cap(THRESHOLDS, scene), updates=6)
    assert bad > 0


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
