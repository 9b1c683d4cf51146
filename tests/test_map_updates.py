"""Map updates repair the motion memory: only what lies near changed cells is re-checked, paths
stay valid, cleared cells give dropped motions back, any other change still resets everything,
and the map's evidence moves the network's uncertainty."""

from __future__ import annotations

from collections.abc import Iterator
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from ahmp_ompl.belief import (
    BayesianNetwork,
    MapEvidence,
    Observation,
    PathFeatures,
    apply_map_evidence,
)
from ahmp_ompl.collision import CollisionChecker, CollisionOptions
from ahmp_ompl.planner import AHMP, AHMPOptions
from ahmp_ompl.resources import default_scene
from ahmp_ompl.roadmap.validity import INVALID, UNKNOWN, VALID, RoadmapValidity
from ahmp_ompl.robot import RobotModel
from ahmp_ompl.scene import Obstacle, Pose, Scene
from ahmp_ompl.space import PlanningContext

#: Dense re-check step (rad) of the independent checker.
RECHECK_STEP = 0.002


def test_world_tracker_reports_map_changes_only() -> None:
    scene = Scene(name="s")
    tracker = scene.world
    w0 = tracker.version
    scene.update_map(np.array([[0.01, 0.01, 0.01], [0.5, 0.5, 0.5]]))
    w1 = tracker.version
    got = tracker.changes(w0, w1)
    assert got is not None and sum(c.n_cells for c in got) == 2
    tracker.invalidate()
    w2 = tracker.version
    assert tracker.changes(w1, w2) is None  # an explicit invalidation: anything changed
    scene.move("map", Pose())  # not an update: anything changed
    assert tracker.changes(w2, tracker.version) is None


def test_carried_flags_keep_the_far_and_forget_the_near() -> None:
    v = RoadmapValidity(3, 4, 0, trusted=True)
    v.edge[1] = INVALID
    out = v.carried(1, np.array([False, False, True, False]), np.array([True, False, False]))
    assert out.world == 1 and not out.trusted and out.has_invalid
    assert out.edge.tolist() == [VALID, INVALID, UNKNOWN, VALID]
    assert out.vertex.tolist() == [UNKNOWN, VALID, VALID]


@pytest.fixture(scope="module")
def world(uvms_robot: RobotModel, uvms_srdf: Path, uvms_home: np.ndarray) -> Iterator[dict[str, Any]]:
    """The UVMS in a fresh tank (this module changes it), an AHMP with a 500-milestone roadmap
    and an independent exact python-fcl checker of the same scene."""
    scene = Scene.from_yaml(default_scene())
    ctx = PlanningContext(uvms_robot, scene, collision=CollisionOptions(srdf=uvms_srdf), reference=uvms_home)
    planner = AHMP(ctx.si, AHMPOptions(max_samples=500, seed=5), context=ctx)
    planner.ensure_roadmap()
    judge = CollisionChecker(uvms_robot, scene, ctx.checker.options.verifier("fcl"))
    yield {"ctx": ctx, "scene": scene, "planner": planner, "judge": judge}


def _valid(judge: CollisionChecker, path: np.ndarray) -> bool:
    return judge.first_invalid_segment(np.asarray(path), RECHECK_STEP) is None


def _blob_on(ctx: PlanningContext, q: np.ndarray, link: str, rng: np.random.Generator, n: int = 300) -> np.ndarray:
    p = ctx.robot.link_position(q, link)
    return p + rng.normal(0.0, 0.03, (n, 3))


def test_far_update_keeps_the_memory_and_a_near_one_rechecks(world: dict[str, Any],
                                                             tank_goals: dict[str, Any]) -> None:
    ctx, scene, planner, judge = world["ctx"], world["scene"], world["planner"], world["judge"]
    s, g = tank_goals["pairs"][0]  # home -> goals[2]: the straight motion hits the pipe
    first = planner.query(s, g)
    assert first.solved and _valid(judge, first.path)
    # a scan of the back wall, 1.5 m behind the vehicle: nothing is re-checked
    back = np.random.default_rng(0)
    wall = np.column_stack([np.full(400, -1.70), back.uniform(-1.0, 1.0, 400), back.uniform(0.3, 2.0, 400)])
    scene.update_map(wall)
    before = dict(planner.map_repair.stats)
    again = planner.query(s, g)
    st = planner.map_repair.stats
    assert str(again.source) == "reuse" and np.array_equal(again.path, first.path)
    assert st.get("primitives_carried", 0) == before.get("primitives_carried", 0) + 1
    validity = planner.roadmap_validity()
    assert (validity.edge == VALID).mean() > 0.9  # carried forward, not reset to unknown
    # now a blob on the cached path (start and goal stay free): that path is re-checked
    rng = np.random.default_rng(1)
    wp = first.path
    cum = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(wp, axis=0), axis=1))])
    for _ in range(50):
        t = (0.3 + 0.4 * rng.random()) * cum[-1]  # a point in the middle part of the path's length
        k = min(int(np.searchsorted(cum, t, side="right")) - 1, len(wp) - 2)
        mid = wp[k] + (wp[k + 1] - wp[k]) * ((t - cum[k]) / (cum[k + 1] - cum[k]))
        link = ctx.robot.link_names[int(rng.integers(len(ctx.robot.link_names)))]
        scene.update_map(np.vstack([wall, _blob_on(ctx, mid, link, rng)]))
        if ctx.checker.is_valid(s) and ctx.checker.is_valid(g) and not ctx.path_is_valid(first.path):
            break
    else:
        pytest.fail("no blob blocked the cached path")
    blocked = planner.query(s, g)
    assert blocked.solved and _valid(judge, blocked.path)
    assert not np.array_equal(blocked.path, first.path)
    assert planner.map_repair.stats["primitives_rechecked"] >= 1
    # the blob is seen gone (replace with the wall alone): the dropped motions come back (the
    # detour is forgotten, so the search must find the first path's edges valid again)
    scene.update_map(wall)
    assert blocked.primitive_id is not None
    planner.hms.remove(blocked.primitive_id)
    back_again = planner.query(s, g)
    assert str(back_again.source) == "search"
    assert back_again.solved and _valid(judge, back_again.path)
    assert back_again.path.shape == first.path.shape and np.allclose(back_again.path, first.path)


def test_other_changes_still_reset_everything(world: dict[str, Any]) -> None:
    scene, planner = world["scene"], world["planner"]
    scene.update_map(np.zeros((0, 3)))  # the tank as the roadmap was grown in it
    planner.use_roadmap(planner.roadmap)  # trusted in this world
    scene.update_map(np.array([[-1.7, 1.2, 2.2]]), mode="merge")
    local = planner.roadmap_validity()
    assert (local.edge != UNKNOWN).mean() > 0.9
    scene.add(Obstacle("far_ball", "sphere", Pose((-1.6, 1.3, 2.3)), radius=0.05))
    try:
        full = planner.roadmap_validity()
        assert not full.trusted and (full.edge == UNKNOWN).all() and (full.vertex == UNKNOWN).all()
    finally:
        scene.remove("far_ball")


def test_weak_map_evidence_raises_the_uncertainty() -> None:
    """Weak cells lower visibility and clearance: P(success) drops; no weak cells: unchanged."""
    bn = BayesianNetwork()
    obs, feats = Observation(current_speed=0.3, visibility=0.8), PathFeatures(1.0, 0.11)
    base = bn.uncertainty(obs, feats)
    assert apply_map_evidence(obs, feats, MapEvidence(0.0, 0.02)) == (obs, feats)
    o2, f2 = apply_map_evidence(obs, feats, MapEvidence(1.0, 0.02))
    assert o2.visibility < obs.visibility and f2.min_clearance < feats.min_clearance
    assert bn.uncertainty(o2, f2) > base


def test_sparse_cloud_near_a_path_raises_its_uncertainty(world: dict[str, Any], tank_goals: dict[str, Any]) -> None:
    """The same cells seen densely (5 points each) or sparsely (1 point): the primitive through
    them is less certain with the sparse scan."""
    ctx, scene, planner = world["ctx"], world["scene"], world["planner"]
    s, g = tank_goals["pairs"][1]
    res = planner.query(s, g)
    assert res.solved and res.primitive_id is not None
    prim = planner.hms.primitives[res.primitive_id]
    p = ctx.robot.link_position(res.path[len(res.path) // 2], ctx.robot.link_names[-1])
    cells = p + np.array([0.0, 0.0, 0.25]) + np.random.default_rng(2).uniform(-0.04, 0.04, (60, 3))
    obs = Observation(current_speed=0.3, visibility=0.8)
    scene.update_map(np.repeat(cells, 5, axis=0))
    dense = planner.primitive_uncertainty(prim, obs)
    scene.update_map(cells)
    sparse = planner.primitive_uncertainty(prim, obs)
    assert sparse > dense


def test_swept_boxes_contain_the_geometry_along_motions(uvms_context: PlanningContext) -> None:
    """Every checked robot geometry stays inside its box at every state of a straight motion
    (its bounding sphere, the corners of its local AABB placed in the world)."""
    import pinocchio as pin

    from ahmp_ompl.ahmp.sweep import RobotSweep

    checker = uvms_context.checker
    sweep = RobotSweep(checker)
    robot = uvms_context.robot
    gm, gd = robot.collision_model, robot.collision_model.createData()
    data = robot.model.createData()
    rng = np.random.default_rng(6)
    signs = np.array([[sx, sy, sz] for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)], dtype=float)
    for _ in range(25):
        qa = rng.uniform(robot.lower, robot.upper)
        qb = np.clip(qa + rng.normal(0.0, 0.6, qa.size), robot.lower, robot.upper)
        la, ha = sweep.boxes(qa)
        lb, hb = sweep.boxes(qb)
        lo, hi = sweep.motion_boxes(qa[None], qb[None], la, ha, lb, hb)
        for t in np.linspace(0.0, 1.0, 21):
            pin.updateGeometryPlacements(robot.model, data, gm, gd, robot.full_configuration(qa + t * (qb - qa)))
            for k, g in enumerate(sweep.geoms):
                geo = gm.geometryObjects[g].geometry
                geo.computeLocalAABB()
                c, h = np.asarray(geo.aabb_local.center()), 0.5 * (np.asarray(geo.aabb_local.max_) - np.asarray(geo.aabb_local.min_))
                corners = np.asarray([gd.oMg[g].act(c + s * h) for s in signs])
                assert np.all(corners >= lo[0, k] - 1e-9) and np.all(corners <= hi[0, k] + 1e-9), (g, t)
