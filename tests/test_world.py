"""One world version: the scene's :class:`~ahmp_ompl.world.World` is the number every collision
cache and the planner's caches ask, :class:`~ahmp_ompl.world.WorldCached` rebuilds on a move,
and a plain OMPL problem's :meth:`AHMP.invalidate` still re-validates what the planner keeps."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from ahmp_ompl.collision import CollisionOptions
from ahmp_ompl.collision.certificate import ClearanceBound
from ahmp_ompl.octomap import MapChange
from ahmp_ompl.planner import AHMP, AHMPOptions
from ahmp_ompl.resources import default_scene
from ahmp_ompl.results import Source
from ahmp_ompl.robot import RobotModel
from ahmp_ompl.scene import Obstacle, Pose, Scene
from ahmp_ompl.space import PlanningContext
from ahmp_ompl.world import WORLD_HISTORY, World, WorldCached
from test_trust import Blocks, make_world


def test_world_changes_name_map_cells_and_forget_beyond_their_history() -> None:
    """Map cells between two versions; ``None`` across an invalidation, backwards or too old."""
    world = World(history=3)
    a = MapChange(np.zeros((1, 3), dtype=np.int64), 0.1)
    w0 = world.version
    w1 = world.changed([a])
    assert world.changes(w0, w1) == [a] and world.changes(w1, w1) == []
    world.invalidate()
    assert world.changes(w0, world.version) is None and world.changes(w1, w0) is None
    for _ in range(3):
        world.changed([a])
    assert world.changes(w1, world.version) is None  # older than its history of 3
    assert world.changes(world.version - 3, world.version) == [a, a, a]
    assert world.changes(-1, world.version) is None
    with pytest.raises(AttributeError):
        world.version = 0  # type: ignore[misc]
    assert WORLD_HISTORY >= 1


def test_world_cached_rebuilds_after_a_move_and_after_the_world_is_replaced() -> None:
    """Built once per version; a replaced world (whose numbers say nothing) rebuilds too."""
    holder = {"world": World()}
    builds: list[int] = []
    cache = WorldCached(lambda: holder["world"], lambda: builds.append(1) or len(builds))
    assert not cache.fresh and cache.peek() is None
    assert cache.get() == 1 and cache.get() == 1 and cache.fresh
    holder["world"].changed()
    assert not cache.fresh and cache.peek() is None
    assert cache.get() == 2
    holder["world"] = World()  # version 0 again, but another world
    holder["world"].changed()
    holder["world"].changed()
    assert cache.get() == 3
    cache.reset()
    assert cache.get() == 4


def test_a_scene_change_is_seen_by_every_cache_through_the_one_number(
    uvms_robot: RobotModel, uvms_srdf: Path, uvms_home: np.ndarray
) -> None:
    """Checker geometry, certificate, clearance bound, certified motions and the planner all go
    stale on one scene change and all read the same version (the planner's is the scene's)."""
    scene = Scene.from_yaml(default_scene())
    ctx = PlanningContext(uvms_robot, scene, collision=CollisionOptions(srdf=uvms_srdf), reference=uvms_home)
    planner = AHMP(ctx.si, AHMPOptions(max_samples=20, seed=1), context=ctx)
    bound = ClearanceBound(ctx.checker)
    bound.at_cap(np.array([uvms_home]), 0.1)
    ctx.motions.prepare()
    cert = ctx.motions.build()
    assert cert is not None and cert.current and ctx.motions.ready
    assert ctx.checker._geometry.fresh and bound._built.fresh
    assert planner.world is scene.world and planner.world.version == scene.version

    scene.add(Obstacle("rock", "sphere", Pose((5.0, 5.0, -5.0)), radius=0.2))
    scene.move("rock", Pose((5.0, 5.0, -4.0)))  # two changes between reads: two versions
    assert planner.world.version == scene.version == 2
    assert not ctx.checker._geometry.fresh and not bound._built.fresh
    assert not cert.current and not ctx.motions.ready
    assert ctx.checker.in_collision(uvms_home) is False  # the checker rebuilds on the next query
    assert ctx.checker._geometry.fresh and "rock" in [o.name for o, _ in ctx.checker.obstacles_root]
    fresh = ctx.motions.build()
    assert fresh is not None and fresh is not cert and fresh.current and fresh.scene_version == 2

    planner.invalidate()  # with a context: the scene's world moves, so its collision caches too
    assert scene.version == 3 and not ctx.checker._geometry.fresh and not fresh.current


def test_invalidate_on_a_plain_ompl_problem_revalidates_a_cached_path() -> None:
    """A path reused from memory, then a block on it and invalidate(): the next answer avoids it."""
    blocks = Blocks()
    ss = make_world(blocks)
    planner = AHMP(ss.getSpaceInformation(), AHMPOptions(max_samples=300, seed=3))
    first = planner.query((0.1, 0.1), (0.9, 0.1))
    again = planner.query((0.1, 0.1), (0.9, 0.1))
    assert first.solved and again.source == Source.REUSE
    version = planner.world.version
    mid = first.path[len(first.path) // 2]
    blocks.boxes.append((mid[0] - 0.03, mid[1] - 0.03, mid[0] + 0.03, mid[1] + 0.03))
    planner.invalidate()
    assert planner.world.version == version + 1
    after = planner.query((0.1, 0.1), (0.9, 0.1))
    assert after.solved and blocks.path_free(after.path)
