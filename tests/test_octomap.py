"""Point-cloud obstacles: cells, file formats, both backends' octrees, the padding guarantee,
scene entries and map updates with their changed cells."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from ahmp_ompl.collision import CollisionChecker, CollisionOptions, is_octree
from ahmp_ompl.errors import SceneError
from ahmp_ompl.octomap import (
    KEY_OFFSET,
    ChangeRegion,
    OccupancyMap,
    load_points,
    pose_from_xyz_quat,
    save_points,
)
from ahmp_ompl.robot import RobotModel
from ahmp_ompl.scene import Obstacle, Pose, Scene


def blob(rng: np.random.Generator, n: int = 1500) -> np.ndarray:
    """Points on a slab in front of the UVMS arm (x 0.3..0.5, |y| < 0.3, z 0.6..0.9)."""
    return np.column_stack([rng.uniform(0.3, 0.5, n), rng.uniform(-0.3, 0.3, n), rng.uniform(0.6, 0.9, n)])


def test_cells_are_the_floor_of_points_over_resolution_and_pose_moves_them() -> None:
    m = OccupancyMap.from_points([[0.01, 0.01, 0.01], [0.019, 0.001, 0.0], [-0.001, 0.0, 0.0]], 0.02)
    assert m.n_cells == 2 and m.counts is not None and sorted(m.counts.tolist()) == [1, 2]
    assert np.allclose(sorted(m.centers()[:, 0]), [-0.01, 0.01])
    pose = pose_from_xyz_quat([1.0, 0.0, 0.0, 0.0, 0.0, math.sin(math.pi / 4), math.cos(math.pi / 4)])
    moved = OccupancyMap.from_points([[0.05, 0.0, 0.0]], 0.02, pose)  # yaw 90 deg: x -> y
    assert np.allclose(moved.centers(), [[1.01, 0.05, 0.01]])
    lo, hi = moved.aabb()  # type: ignore[misc]
    assert np.allclose(lo, [1.0, 0.04, 0.0]) and np.allclose(hi, [1.02, 0.06, 0.02])


def test_updates_replace_and_merge_report_the_changed_cells() -> None:
    m = OccupancyMap.from_points([[0.01, 0.01, 0.01], [0.11, 0.01, 0.01]], 0.02)
    merged, ch = m.updated([[0.11, 0.01, 0.01], [0.31, 0.01, 0.01]], mode="merge")
    assert merged.n_cells == 3 and ch.n_cells == 1  # only the new cell changed
    assert np.allclose((ch.keys - KEY_OFFSET + 0.5) * 0.02, [[0.31, 0.01, 0.01]])
    replaced, ch = merged.updated([[0.31, 0.01, 0.01]], mode="replace")
    assert replaced.n_cells == 1 and ch.n_cells == 2  # the two cleared cells
    with pytest.raises(ValueError, match="mode"):
        m.updated([[0, 0, 0]], mode="add")  # type: ignore[arg-type]


@pytest.mark.parametrize("suffix", [".npy", ".ply", ".pcd"])
def test_point_files_round_trip(tmp_path: Path, suffix: str) -> None:
    pts = np.random.default_rng(0).uniform(-1, 1, (50, 3)).astype(np.float32)
    path = save_points(tmp_path / f"c{suffix}", pts)
    assert np.allclose(load_points(path), pts, atol=1e-6)
    (tmp_path / "bad.xyz").write_text("1 2 3\n")
    with pytest.raises(SceneError, match="format"):
        load_points(tmp_path / "bad.xyz")


def test_fcl_octree_has_the_same_cells_as_coal() -> None:
    """The octomap binary stream written for fcl gives the cells coal has (sphere probes)."""
    import coal
    import fcl

    rng = np.random.default_rng(1)
    m = OccupancyMap.from_points(blob(rng, 800), 0.02)
    ct, fo = m.coal_octree(), fcl.CollisionObject(m.fcl_octree(), fcl.Transform())
    centres, half = m.centers(), m.resolution / 2
    disagree = 0
    for _ in range(400):
        c, r = rng.uniform([0.25, -0.35, 0.55], [0.55, 0.35, 0.95]), float(rng.uniform(0.005, 0.03))
        a = coal.collide(ct, coal.Transform3s(), coal.Sphere(r), coal.Transform3s(np.eye(3), c),
                         coal.CollisionRequest(), coal.CollisionResult())
        b = fcl.collide(fo, fcl.CollisionObject(fcl.Sphere(r), fcl.Transform(c)), fcl.CollisionRequest(),
                        fcl.CollisionResult())
        brute = bool((np.linalg.norm(np.maximum(np.abs(centres - c) - half, 0.0), axis=1) <= r).any())
        disagree += (bool(a) != bool(b)) + (bool(a) != brute)
    assert disagree == 0


@pytest.fixture(scope="module")
def cloud_scene() -> Scene:
    scene = Scene(name="cloud")
    scene.add_map("blob", blob(np.random.default_rng(2)))
    return scene


def test_backends_agree_near_the_cloud_with_padding(uvms_robot: RobotModel, uvms_srdf: Path,
                                                    cloud_scene: Scene) -> None:
    """Random UVMS configurations within 4 cm of the cloud: coal and fcl verdicts (padding 5 mm)
    are equal, and every accepted state is >= the padding from every cell (exact distance)."""
    opts = CollisionOptions(srdf=uvms_srdf)
    coal_c = CollisionChecker(uvms_robot, cloud_scene, opts)
    fcl_c = CollisionChecker(uvms_robot, cloud_scene, CollisionOptions(backend="fcl", srdf=uvms_srdf))
    exact = CollisionChecker(uvms_robot, cloud_scene, opts.exact())
    assert any(is_octree(o) for o in cloud_scene)
    rng = np.random.default_rng(3)
    near = collide = 0
    for _ in range(1500):
        q = rng.uniform(uvms_robot.lower, uvms_robot.upper)
        d = exact.clearance(q)
        if d > 0.04:
            continue
        near += 1
        a, b = coal_c.in_collision(q), fcl_c.in_collision(q)
        assert a == b, (q.tolist(), d)
        collide += a
        if not a:
            assert d >= opts.padding - 1e-9, d
    assert near >= 100 and 0 < collide < near


def test_yaml_pointcloud_entry_with_frame(tmp_path: Path) -> None:
    save_points(tmp_path / "scan.npy", np.array([[0.05, 0.0, 0.0]]))
    (tmp_path / "s.yaml").write_text(
        "name: s\nobstacles:\n  - name: sonar\n    type: pointcloud\n    file: scan.npy\n"
        "    frame: [1, 0, 0, 0, 0, 0.7071068, 0.7071068]\n    resolution: 0.02\n"
        "  - name: b\n    type: box\n    size: [0.1, 0.1, 0.1]\n"
    )
    scene = Scene.from_yaml(tmp_path / "s.yaml")
    occ = scene["sonar"].occupancy
    assert occ is not None and np.allclose(occ.centers(), [[1.01, 0.05, 0.01]], atol=1e-6)
    assert scene.map_names == ("sonar",)
    (tmp_path / "bad.yaml").write_text(
        "obstacles:\n  - name: m\n    type: octree\n    file: scan.npy\n    radius: 1\n"
    )
    with pytest.raises(SceneError, match="radius"):
        Scene.from_yaml(tmp_path / "bad.yaml")
    with pytest.raises(SceneError, match="identity"):
        Obstacle("x", "octree", Pose((1.0, 0.0, 0.0)), occupancy=occ)


def test_scene_records_map_changes_and_nothing_else_as_local() -> None:
    scene = Scene(name="s")
    v0 = scene.version
    ch = scene.update_map(np.array([[0.01, 0.01, 0.01]]))
    assert ch.n_cells == 1 and scene.map_names == ("map",)
    scene.update_map(np.array([[0.21, 0.01, 0.01]]), mode="merge")
    changes = scene.changes_between(v0, scene.version)
    assert changes is not None and sum(c.n_cells for c in changes) == 2
    assert scene.changes_between(scene.version, scene.version) == []
    v1 = scene.version
    scene.add(Obstacle("ball", "sphere", Pose(), radius=0.1))
    assert scene.changes_between(v1, scene.version) is None  # a primitive: anything changed
    assert scene.changes_between(v0, scene.version) is None
    v2 = scene.version
    scene.update_map(np.zeros((0, 3)))  # cleared: both cells changed
    changes = scene.changes_between(v2, scene.version)
    assert changes is not None and sum(c.n_cells for c in changes) == 2


def test_change_region_is_conservative() -> None:
    """No box that meets an inflated changed cell is reported clear (brute force)."""
    rng = np.random.default_rng(4)
    m = OccupancyMap.from_points(rng.uniform(-0.5, 0.5, (300, 3)), 0.02)
    region = ChangeRegion([m.change_all()], inflate=0.005)
    lo = rng.uniform(-0.7, 0.7, (4000, 3))
    hi = lo + rng.uniform(0.0, 0.1, (4000, 3))
    hits = region.hits(lo, hi)
    clo = (m.keys() - KEY_OFFSET) * 0.02 - 0.005
    chi = clo + 0.03
    brute = np.array([np.any(np.all((lo[i] <= chi) & (hi[i] >= clo), axis=1)) for i in range(len(lo))])
    assert not np.any(brute & ~hits)
    assert 0.0 < hits.mean() < 1.0
    assert not ChangeRegion([]).hits(lo, hi).any()


def test_cli_plan_with_a_map(capfd: pytest.CaptureFixture[str], tmp_path: Path, tank_goals: dict) -> None:
    """``ahmp plan --map CLOUD --map-frame=...``: the cloud (in a sensor frame) is an obstacle
    the path keeps clear of; --map-frame without --map is a usage error (exit 2)."""
    import json

    from ahmp_ompl.cli import run
    from ahmp_ompl.space import load_problem

    start, goal = tank_goals["pairs"][1]
    frame = [0.4, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0]
    world = blob(np.random.default_rng(5), 400) * 0.3 + np.array([0.3, 0.0, 0.3])  # a small slab
    world = world[np.linalg.norm(world - [0.45, 0.0, 0.55], axis=1) < 0.2]
    assert len(world) > 100  # (an empty cloud is refused: it once was a silently empty map here)
    sensor = pose_from_xyz_quat(frame)
    local = (world - sensor[:3, 3]) @ sensor[:3, :3]
    save_points(tmp_path / "cloud.ply", local)
    csv = lambda q: ",".join(f"{v:.6f}" for v in q)  # noqa: E731
    out = tmp_path / "out.json"
    argv = ["plan", "--start", csv(start), "--goal", csv(goal), "--time", "3", "--json", str(out),
            "--map", str(tmp_path / "cloud.ply"), f"--map-frame={','.join(map(str, frame))}"]
    code = run(argv)
    _, err = capfd.readouterr()
    problem = load_problem()
    problem.context.scene.add_map("cloud", world)
    assert code == 0, err
    path = np.asarray(json.loads(out.read_text())["path"])
    judge = CollisionChecker(problem.context.robot, problem.context.scene,
                             problem.context.checker.options.verifier("fcl"))
    assert judge.first_invalid_segment(path, 0.005) is None
    assert run(["plan", "--goal", csv(goal), "--map-frame=0,0,0,0,0,0,1"]) == 2
    assert "--map" in capfd.readouterr().err
