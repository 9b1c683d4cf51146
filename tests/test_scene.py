"""Scenes: the shipped tank, schema validation messages, the version counter, mesh obstacles."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
import yaml

from ahmp_ompl.collision import CollisionChecker, CollisionOptions
from ahmp_ompl.errors import SceneError, UnknownNameError
from ahmp_ompl.robot import RobotModel
from ahmp_ompl.scene import SCHEMA_VERSION, Obstacle, Pose, Scene, rpy_to_matrix

TANK_OBSTACLES = ("floor", "wall_front", "wall_back", "wall_left", "wall_right", "pipe", "block")

#: Edge (m) of the cube mesh written for the mesh-obstacle tests.
MESH_EDGE = 0.12


def _write_scene(tmp_path: Path, obstacles: list[dict], **top: object) -> Path:
    path = tmp_path / "scene.yaml"
    path.write_text(
        yaml.safe_dump({"name": "t", "version": SCHEMA_VERSION, **top, "obstacles": obstacles})
    )
    return path


def _error(path: Path) -> str:
    with pytest.raises(SceneError) as info:
        Scene.from_yaml(path)
    msg = str(info.value)
    assert "\n" not in msg, "scene errors are one line"
    return msg


# ---------------------------------------------------------------------------- the tank
def test_tank_loads_with_seven_obstacles(tank_scene: Scene) -> None:
    """tank.yaml holds the floor, four walls, the pipe and the block, at version 0."""
    assert tank_scene.name == "tank"
    assert len(tank_scene) == 7
    assert tank_scene.obstacle_names == TANK_OBSTACLES
    assert tank_scene.version == 0
    assert tank_scene["floor"].size == (3.7, 3.2, 0.1)
    pipe = tank_scene["pipe"]
    assert (pipe.type, pipe.radius, pipe.length) == ("cylinder", 0.05, 1.2)
    # the pipe's axis (local z) lies along world y
    axis = rpy_to_matrix(pipe.pose.rpy) @ np.array([0.0, 0.0, 1.0])
    np.testing.assert_allclose(np.abs(axis), [0.0, 1.0, 0.0], atol=1e-12)
    assert tank_scene.robot_pose == Pose()


def test_tank_interior_is_the_papers_tank(tank_scene: Scene) -> None:
    """The walls' inner faces bound a 3.5 x 3.0 m interior and the floor's top is at z = 0."""
    front, back = tank_scene["wall_front"], tank_scene["wall_back"]
    left, right = tank_scene["wall_left"], tank_scene["wall_right"]
    inner_x = (front.pose.xyz[0] - front.size[0] / 2) - (back.pose.xyz[0] + back.size[0] / 2)
    inner_y = (left.pose.xyz[1] - left.size[1] / 2) - (right.pose.xyz[1] + right.size[1] / 2)
    assert inner_x == pytest.approx(3.5)
    assert inner_y == pytest.approx(3.0)
    floor = tank_scene["floor"]
    assert floor.pose.xyz[2] + floor.size[2] / 2 == pytest.approx(0.0)
    assert front.size[2] == pytest.approx(2.5)


# ---------------------------------------------------------------------------- schema errors
@pytest.mark.parametrize(
    ("entry", "field", "phrase"),
    [
        ({"name": "rock", "type": "cone", "radius": 0.1}, "type", "must be one of"),
        ({"name": "rock", "type": "box", "size": [0.2, -0.1, 0.2]}, "size", "positive"),
        ({"name": "rock", "type": "box", "size": [0.2, 0.2]}, "size", "3 numbers"),
        ({"name": "rock", "type": "box", "size": [0.2, "wide", 0.2]}, "size", "finite number"),
        (
            {"name": "rock", "type": "box", "size": [1, 1, 1], "colour": "red"},
            "colour",
            "do not apply",
        ),
        ({"name": "rock", "type": "sphere"}, "radius", "finite number"),
        ({"name": "rock", "type": "sphere", "radius": 0.0}, "radius", "positive"),
        ({"name": "rock", "type": "cylinder", "radius": 0.1}, "length", "finite number"),
        (
            {"name": "rock", "type": "box", "size": [1, 1, 1], "pose": {"xyz": [0, 0]}},
            "pose",
            "3 numbers",
        ),
        (
            {"name": "rock", "type": "box", "size": [1, 1, 1], "pose": {"at": [0, 0, 0]}},
            "pose",
            "mapping",
        ),
        ({"name": "rock", "type": "mesh", "file": "missing.stl"}, "file", "existing mesh file"),
    ],
)
def test_schema_errors_name_file_entry_and_field(
    tmp_path: Path, entry: dict, field: str, phrase: str
) -> None:
    """Each malformed obstacle entry gives an error naming the file, the obstacle and the field."""
    good = {"name": "ok", "type": "sphere", "radius": 0.1}
    path = _write_scene(tmp_path, [good, entry])
    msg = _error(path)
    assert str(path) in msg
    assert "'rock'" in msg
    assert field in msg
    assert phrase in msg


def test_entry_without_a_name_is_named_by_index(tmp_path: Path) -> None:
    """An obstacle with no name is reported by its position in the list."""
    path = _write_scene(
        tmp_path, [{"name": "a", "type": "sphere", "radius": 1}, {"type": "sphere", "radius": 1}]
    )
    msg = _error(path)
    assert str(path) in msg and "obstacle #1" in msg and "'name'" in msg


def test_duplicate_names(tmp_path: Path) -> None:
    """Two obstacles with one name are rejected naming the name."""
    rock = {"name": "rock", "type": "sphere", "radius": 0.1}
    msg = _error(_write_scene(tmp_path, [rock, dict(rock)]))
    assert "'rock'" in msg and "duplicate" in msg


def test_bad_yaml_is_one_line_with_position(tmp_path: Path) -> None:
    """Unparseable YAML names the file and the line, in a one-line message."""
    path = tmp_path / "broken.yaml"
    path.write_text("obstacles:\n  - name: a\n    type: box\n   size: [1, 2\n")
    msg = _error(path)
    assert str(path) in msg and "not valid YAML" in msg and "line" in msg


@pytest.mark.parametrize("version", [2, 0, "1"])
def test_wrong_schema_version(tmp_path: Path, version: object) -> None:
    """A schema version other than the supported one is rejected naming both."""
    msg = _error(_write_scene(tmp_path, [], version=version))
    assert "schema version" in msg and repr(version) in msg and str(SCHEMA_VERSION) in msg


def test_unknown_top_level_field_and_bad_shapes(tmp_path: Path) -> None:
    """Unknown top-level keys, a non-list obstacle set and a non-mapping document are errors."""
    msg = _error(_write_scene(tmp_path, [], lights=3))
    assert "lights" in msg and "allowed" in msg
    path = tmp_path / "list.yaml"
    path.write_text("- 1\n- 2\n")
    assert str(path) in _error(path)
    path.write_text("obstacles: {a: 1}\n")
    assert "'obstacles' must be a list" in _error(path)


def test_missing_scene_file(tmp_path: Path) -> None:
    """A missing scene file is a SceneError naming it."""
    with pytest.raises(SceneError, match="not found"):
        Scene.from_yaml(tmp_path / "nope.yaml")


def test_round_trip_of_every_primitive(tmp_path: Path) -> None:
    """Boxes, spheres and cylinders with poses load with the values written."""
    path = _write_scene(
        tmp_path,
        [
            {
                "name": "b",
                "type": "box",
                "size": [1, 2, 3],
                "pose": {"xyz": [0.1, 0.2, 0.3], "rpy": [0, 0, 1.0]},
            },
            {"name": "s", "type": "sphere", "radius": 0.5},
            {"name": "c", "type": "cylinder", "radius": 0.1, "length": 2},
        ],
        robot_pose={"xyz": [0, 0, 1.0]},
    )
    scene = Scene.from_yaml(path)
    assert scene["b"].size == (1.0, 2.0, 3.0)
    assert scene["b"].pose == Pose((0.1, 0.2, 0.3), (0.0, 0.0, 1.0))
    assert scene["s"].pose == Pose()
    assert (scene["c"].radius, scene["c"].length) == (0.1, 2.0)
    assert scene.robot_pose.xyz == (0.0, 0.0, 1.0)
    assert scene.source == path and scene.version == 0


# ---------------------------------------------------------------------------- version counter
def test_add_remove_move_bump_the_version(fresh_tank_scene: Scene) -> None:
    """Every change of the obstacle set or robot pose increases the version by one."""
    scene = fresh_tank_scene
    fp0 = scene.fingerprint()
    scene.add(Obstacle("rock", "sphere", Pose((0.3, 0.0, 0.5)), radius=0.05))
    assert scene.version == 1 and "rock" in scene and len(scene) == 8
    scene.move("rock", Pose((0.4, 0.0, 0.5)))
    assert scene.version == 2 and scene["rock"].pose.xyz == (0.4, 0.0, 0.5)
    removed = scene.remove("rock")
    assert scene.version == 3 and removed.name == "rock" and "rock" not in scene
    assert scene.fingerprint() == fp0
    scene.move("pipe", Pose((0.5, 0.0, 0.75), (math.pi / 2, 0.0, 0.0)))
    assert scene.version == 4 and scene.fingerprint() != fp0
    scene.set_robot_pose(Pose((0.0, 0.0, 0.1)))
    assert scene.version == 5


def test_failed_changes_do_not_bump_the_version(fresh_tank_scene: Scene) -> None:
    """Adding a duplicate or touching an unknown obstacle raises and leaves the version alone."""
    scene = fresh_tank_scene
    with pytest.raises(SceneError, match="already exists"):
        scene.add(Obstacle("pipe", "sphere", radius=0.1))
    with pytest.raises(UnknownNameError) as info:
        scene.remove("boulder")
    assert "pipe" in str(info.value) and "block" in str(info.value)
    with pytest.raises(UnknownNameError):
        scene.move("boulder", Pose())
    assert scene.version == 0 and len(scene) == 7


def test_obstacle_constructor_validates() -> None:
    """Obstacle values are checked at construction with the field named."""
    with pytest.raises(SceneError, match="'size'"):
        Obstacle("b", "box", size=(1.0, 0.0, 1.0))
    with pytest.raises(SceneError, match="'radius'"):
        Obstacle("s", "sphere", radius=math.nan)
    with pytest.raises(SceneError, match="non-empty"):
        Obstacle("", "sphere", radius=1.0)


# ---------------------------------------------------------------------------- meshes
@pytest.fixture
def cube_stl(tmp_path: Path) -> Path:
    """A closed cube mesh of edge MESH_EDGE centred on its origin, as binary STL."""
    trimesh = pytest.importorskip("trimesh")
    path = tmp_path / "meshes" / "cube.stl"
    path.parent.mkdir()
    trimesh.creation.box(extents=(MESH_EDGE, MESH_EDGE, MESH_EDGE)).export(path)
    return path


def test_mesh_obstacle_loads_relative_to_the_yaml(tmp_path: Path, cube_stl: Path) -> None:
    """A mesh obstacle's file is resolved relative to the scene file and its scale is kept."""
    path = _write_scene(
        tmp_path,
        [
            {
                "name": "rock",
                "type": "mesh",
                "file": "meshes/cube.stl",
                "scale": [2, 1, 1],
                "pose": {"xyz": [1, 0, 0]},
            }
        ],
    )
    scene = Scene.from_yaml(path)
    rock = scene["rock"]
    assert rock.type == "mesh" and rock.file == cube_stl.resolve()
    assert rock.scale == (2.0, 1.0, 1.0)


@pytest.mark.parametrize("backend", ["coal", "fcl"])
def test_mesh_obstacle_collides_in_both_backends(
    tmp_path: Path, cube_stl: Path, uvms_robot: RobotModel, uvms_home: np.ndarray, backend: str
) -> None:
    """A mesh cube placed on the home tcp makes home collide; moved 0.5 m away it does not."""
    tcp = uvms_robot.link_position(uvms_home, "tcp")
    path = _write_scene(
        tmp_path,
        [
            {
                "name": "rock",
                "type": "mesh",
                "file": "meshes/cube.stl",
                "pose": {"xyz": tcp.tolist()},
            }
        ],
    )
    scene = Scene.from_yaml(path)
    checker = CollisionChecker(
        uvms_robot, scene, CollisionOptions(backend=backend), reference=uvms_home
    )
    assert checker.in_collision(uvms_home)
    pairs = checker.colliding_pairs(uvms_home)
    assert pairs and all(other == "rock" for _link, other in pairs)
    scene.move("rock", Pose(tuple(tcp + np.array([0.0, 0.0, 0.5]))))  # type: ignore[arg-type]
    assert not checker.in_collision(uvms_home)
    # the tcp is 0.5 - MESH_EDGE / 2 below the cube's lower face, so nothing is farther than that
    assert 0.0 < checker.clearance(uvms_home) <= 0.5 - MESH_EDGE / 2 + 1e-6
