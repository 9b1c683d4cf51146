"""The 3D viewer (``ahmp view``): its scene graph (robot links, obstacles, roadmap edges,
highways, trajectory) built without a browser, the viser server holding those nodes, and a
headless-Chromium screenshot that is not blank."""

from __future__ import annotations

import json
import logging
import os
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from ahmp_ompl.belief import Observation
from ahmp_ompl.cli import run
from ahmp_ompl.errors import InputError
from ahmp_ompl.planner import AHMP, AHMPOptions
from ahmp_ompl.robot import RobotModel
from ahmp_ompl.scene import Pose, Scene
from ahmp_ompl.viewer import Lines, Points, RobotPoser, Solid, build_scene_graph, read_store
from ahmp_ompl.viewer.layers import (
    DEFAULT_EDGE_CAP,
    GOAL_COLOR,
    HIGHWAY_THICKNESS_M,
    START_COLOR,
    TRAJECTORY_COLOR,
    TRAJECTORY_THICKNESS_M,
    ee_positions,
    read_trajectory,
)
from ahmp_ompl.viewer.nodes import STRUCTURE_OPACITY
from ahmp_ompl.viewer.screenshot import draw_legend, find_browser, is_blank
from ahmp_ompl.viewer.server import legend_html

#: Evidence of strong current, under which the highways' uncertainty is checked.
STRONG_CURRENT = Observation(current_speed=0.6, visibility=0.4, station_keeping_error=0.1)


@pytest.fixture(scope="module")
def small_store(tmp_path_factory: pytest.TempPathFactory, uvms_context: Any, tank_goals: dict[str, Any]) -> dict[str, Any]:
    """A store with a 300-milestone roadmap and the primitives of three planned legs, and the
    planner's own uncertainty of each primitive under strong current (clearances measured)."""
    path = tmp_path_factory.mktemp("viewer") / "small.ahmp"
    pl = AHMP(uvms_context.si, AHMPOptions(max_samples=300, seed=0, store=path), context=uvms_context)
    legs = pl.plan_sequence(tank_goals["home"], list(tank_goals["goals"][:3]))
    assert all(leg.solved for leg in legs)
    unc = {pid: pl.primitive_uncertainty(p, STRONG_CURRENT) for pid, p in pl.hms.primitives.items()}
    n_nodes = len(pl.hms.highway_nodes)
    pl.close()
    return {"path": path, "uncertainty": unc, "highway_nodes": n_nodes}


def _trajectory_file(path: Path, names: list[str], qs: np.ndarray, ros_time: bool,
                     rests: tuple[int, ...] | None = None) -> Path:
    """A JointTrajectory JSON through ``qs`` every 0.5 s; with ``rests``, velocities that are zero
    at those points only."""
    points = []
    for i, q in enumerate(qs):
        t = 0.5 * i
        stamp: Any = {"sec": int(t), "nanosec": int(round((t - int(t)) * 1e9))} if ros_time else t
        points.append({"positions": [float(v) for v in q], "time_from_start": stamp})
        if rests is not None:
            points[-1]["velocities"] = [0.0 if i in rests else 0.1] * len(q)
    path.write_text(json.dumps({"joint_names": names, "points": points}))
    return path


def test_graph_holds_every_robot_geometry_and_obstacle(uvms_robot: RobotModel, tank_scene: Scene,
                                                       uvms_home: np.ndarray) -> None:
    """The graph has one solid per collision geometry of the robot and one per obstacle; walls
    and floor are translucent structure, the pipe and the block opaque obstacles."""
    g = build_scene_graph(uvms_robot, tank_scene, uvms_home)
    robot = g.layer("robot")
    assert sorted(robot) == sorted(f"/robot/{o.name}" for o in uvms_robot.collision_model.geometryObjects)
    assert {n.shape for n in robot.values() if isinstance(n, Solid)} == {"box", "cylinder"}
    scene = g.layer("scene")
    assert sorted(scene) == sorted(f"/scene/{n}" for n in tank_scene.obstacle_names)
    walls = [f"/scene/{n}" for n in ("floor", "wall_front", "wall_back", "wall_left", "wall_right")]
    assert all(getattr(scene[w], "opacity", None) == STRUCTURE_OPACITY for w in walls)
    assert getattr(scene["/scene/pipe"], "opacity", 0) is None and getattr(scene["/scene/block"], "opacity", 0) is None
    pipe = scene["/scene/pipe"]
    assert isinstance(pipe, Solid) and pipe.shape == "cylinder" and pipe.size == (0.05, 1.2)
    assert g.layers == ("robot", "scene")


def test_robot_solids_follow_the_configuration(uvms_robot: RobotModel, uvms_home: np.ndarray) -> None:
    """Raising the heave joint by 0.1 m moves every robot solid up by 0.1 m and nothing else;
    turning the arm's first joint moves the arm but not the vehicle."""
    poser = RobotPoser(uvms_robot, np.eye(4))
    up = uvms_home.copy()
    up[0] += 0.1
    for a, b in zip(poser.poses(uvms_home), poser.poses(up), strict=True):
        np.testing.assert_allclose(b[:3, 3] - a[:3, 3], [0.0, 0.0, 0.1], atol=1e-12)
        np.testing.assert_allclose(b[:3, :3], a[:3, :3], atol=1e-12)
    turned = uvms_home.copy()
    turned[1] -= 0.5
    moved = [not np.allclose(a, b) for a, b in zip(poser.poses(uvms_home), poser.poses(turned), strict=True)]
    names = [o.name for o in uvms_robot.collision_model.geometryObjects]
    assert not any(m for m, n in zip(moved, names, strict=True) if n.startswith("vehicle"))
    assert any(m for m, n in zip(moved, names, strict=True) if n.startswith("m1"))


def test_scene_pose_places_the_robot(uvms_robot: RobotModel, uvms_home: np.ndarray) -> None:
    """A scene's robot_pose shifts the drawn robot and the end-effector points by that pose."""
    shifted = Scene(name="s", robot_pose=Pose(xyz=(1.0, -2.0, 0.5)))
    g0 = build_scene_graph(uvms_robot, Scene(name="e"), uvms_home)
    g1 = build_scene_graph(uvms_robot, shifted, uvms_home)
    for name, node in g0.layer("robot").items():
        other = g1.nodes[name]
        assert isinstance(node, Solid) and isinstance(other, Solid)
        np.testing.assert_allclose(other.pose[:3, 3] - node.pose[:3, 3], [1.0, -2.0, 0.5], atol=1e-12)


@dataclass(frozen=True)
class _UnknownObstacle:
    """An obstacle of a type no drawer knows (a height field, say)."""

    name: str
    type: str = "heightfield"
    occupancy: None = None
    pose: Pose = field(default_factory=Pose)


def test_obstacles_dispatch_on_type_and_unknown_types_are_skipped(
        uvms_robot: RobotModel, uvms_home: np.ndarray, caplog: pytest.LogCaptureFixture) -> None:
    """An octree obstacle is drawn as its cells (points of the cell size; from an occupancy map in
    the world frame, or from points placed by its pose);
    an obstacle type without a drawer is skipped with a warning, not an error."""
    scene = Scene(name="cells")
    cells = np.array([[0.01, 0.01, 0.01], [0.06, 0.01, 0.01]])
    sensor = np.eye(4)
    sensor[:3, 3] = [1.0, 0.0, 0.0]
    scene.add_map("map", cells, pose=sensor, resolution=0.05)  # points in a sensor frame
    scene.add(_UnknownObstacle("terrain"))  # type: ignore[arg-type]
    scene.add_map("sonar", cells + 2.0, resolution=0.02)  # points in the world frame
    with caplog.at_level(logging.WARNING, logger="ahmp_ompl.viewer"):
        g = build_scene_graph(uvms_robot, scene, uvms_home)
    node = g.nodes["/scene/map"]
    assert isinstance(node, Points) and node.size == 0.05
    assert node.points.shape == (2, 3)  # one cell centre per point, within half a cell of it
    assert np.abs(np.sort(node.points, axis=0) - (cells + [1.0, 0.0, 0.0])).max() <= 0.025 + 1e-9
    sonar = g.nodes["/scene/sonar"]
    assert isinstance(sonar, Points) and sonar.size == 0.02
    assert sonar.points.shape == (2, 3)
    assert np.abs(np.sort(sonar.points, axis=0) - (cells + 2.0)).max() <= 0.01 + 1e-9
    assert "/scene/terrain" not in g.nodes and g.info["obstacles_skipped"] == ["terrain"]
    assert any("terrain" in r.getMessage() and "heightfield" in r.getMessage() for r in caplog.records)


def test_store_gives_roadmap_edges_and_highways(small_store: dict[str, Any], uvms_robot: RobotModel,
                                                 tank_scene: Scene, uvms_home: np.ndarray) -> None:
    """Edges join the end-effector positions of their milestones (subsampled to the cap); the
    highways are drawn twice, coloured by prior and by the network's uncertainty, whose values
    are the planner's own; one point per highway node."""
    content = read_store(small_store["path"], uvms_robot)
    assert content.vertices is not None and len(content.vertices) >= 300
    assert len(content.edges) > 50 and np.all(content.edges[:, 0] < content.edges[:, 1])
    g = build_scene_graph(uvms_robot, tank_scene, uvms_home, store=content, observation=STRONG_CURRENT, edge_cap=50)
    edges = g.nodes["/roadmap/edges"]
    assert isinstance(edges, Lines) and edges.segments.shape == (50, 2, 3)
    assert g.info["roadmap_edges"] == len(content.edges) and g.info["roadmap_edges_drawn"] == 50
    assert f"50 of {len(content.edges):,} roadmap edges" in g.summary()
    ee = ee_positions(uvms_robot, content.vertices, np.eye(4), "tcp")
    for seg in edges.segments[:5]:  # each end is some milestone's tcp position
        for end in seg:
            assert np.min(np.linalg.norm(ee - end, axis=1)) < 1e-9
    prior, unc = g.nodes["/highways/prior"], g.nodes["/highways/uncertainty"]
    assert isinstance(prior, Lines) and isinstance(unc, Lines)
    assert len(prior.segments) > 0 and prior.segments.shape == unc.segments.shape
    assert prior.visible and not unc.visible
    assert g.info["primitives"] == len(small_store["uncertainty"])
    for pid, u in small_store["uncertainty"].items():
        assert g.info["uncertainty"][str(pid)] == pytest.approx(u, abs=1e-4)
    nodes = g.nodes["/highways/nodes"]
    assert isinstance(nodes, Points) and len(nodes.points) == small_store["highway_nodes"]
    full = build_scene_graph(uvms_robot, tank_scene, uvms_home, store=content)
    assert full.info["roadmap_edges_drawn"] == min(len(content.edges), DEFAULT_EDGE_CAP)


def test_default_view_is_readable(tmp_path: Path, small_store: dict[str, Any], uvms_robot: RobotModel,
                                  tank_scene: Scene, tank_goals: dict[str, Any]) -> None:
    """With a trajectory the view keeps the roadmap edges nearest to the motion (a few hundred at most),
    marks the start and every goal, draws the motion in one colour above the highways, and has a legend."""
    g0 = tank_goals["goals"]
    qs = np.array([tank_goals["home"], 0.5 * (tank_goals["home"] + g0[0]), g0[0], 0.5 * (g0[0] + g0[1]), g0[1]])
    traj = _trajectory_file(tmp_path / "t.json", list(uvms_robot.joint_names), qs, True, rests=(0, 2, 4))
    content = read_store(small_store["path"], uvms_robot)
    g = build_scene_graph(uvms_robot, tank_scene, qs[0], store=content, trajectory=traj)
    edges = g.nodes["/roadmap/edges"]
    assert isinstance(edges, Lines) and len(edges.segments) == DEFAULT_EDGE_CAP < len(content.edges)
    assert g.info["roadmap_edges_selection"] == "nearest to the trajectory"
    path = ee_positions(uvms_robot, qs, np.eye(4), "tcp")
    every = ee_positions(uvms_robot, content.vertices, np.eye(4), "tcp")[content.edges].mean(axis=1)

    def near(mid: np.ndarray) -> np.ndarray:
        return np.min(np.linalg.norm(mid[:, None] - path[None], axis=2), axis=1)

    assert near(edges.segments.mean(axis=1)).max() <= np.sort(near(every))[DEFAULT_EDGE_CAP - 1] + 1e-9
    start, goals = g.nodes["/markers/start"], [g.nodes[f"/markers/goal_{k}"] for k in (1, 2)]
    assert isinstance(start, Solid) and start.color == START_COLOR and "/markers/goal_3" not in g.nodes
    np.testing.assert_allclose(start.pose[:3, 3], path[0])
    for node, i in zip(goals, (2, 4), strict=True):  # where the trajectory rests after its start
        assert isinstance(node, Solid) and node.color == GOAL_COLOR
        np.testing.assert_allclose(node.pose[:3, 3], path[i])
    motion = g.nodes["/trajectory/ee_path"]
    assert isinstance(motion, Lines) and np.all(motion.colors == TRAJECTORY_COLOR)
    highway_colours = {tuple(c) for c in g.nodes["/highways/prior"].colors.reshape(-1, 3)}  # type: ignore[union-attr]
    assert TRAJECTORY_COLOR not in highway_colours and TRAJECTORY_THICKNESS_M > 2 * HIGHWAY_THICKNESS_M
    labels = " | ".join(e.label for e in g.legend)
    for word in ("robot", "obstacles", "tank walls", "trajectory", "start", "goals (2)", "roadmap: 300 of",
                 "highways"):
        assert word in labels, labels
    assert {e.layer for e in g.legend} <= set(g.layers)
    html = legend_html(g.legend)
    assert all(e.label in html for e in g.legend if "&" not in e.label)
    img = np.full((800, 1280, 3), 255, dtype=np.uint8)
    out = draw_legend(img, g.legend)
    assert (out[:200, :300] != 255).any() and (out[-200:, -300:] == 255).all()


def test_store_of_other_joints_is_refused(small_store: dict[str, Any], uvms_robot: RobotModel) -> None:
    """A store made for other planning joints is an input error naming both joint sets."""
    arm_only = RobotModel.from_urdf(uvms_robot.urdf_path, joints=["axis_e", "axis_d", "axis_c", "axis_b"])
    with pytest.raises(InputError, match="heave"):
        read_store(small_store["path"], arm_only)


@pytest.mark.parametrize("ros_time", [False, True])
def test_trajectory_is_read_in_robot_joint_order(tmp_path: Path, uvms_robot: RobotModel, tank_scene: Scene,
                                                 tank_goals: dict[str, Any], ros_time: bool) -> None:
    """A JointTrajectory JSON (seconds or {sec, nanosec}; joints in any order) gives the times and
    the configurations in the robot's joint order; the robot is drawn at the first point."""
    qs = np.array([tank_goals["home"], tank_goals["goals"][0], tank_goals["goals"][1]])
    order = [4, 2, 0, 1, 3]
    names = [uvms_robot.joint_names[i] for i in order]
    path = _trajectory_file(tmp_path / "t.json", names, qs[:, order], ros_time)
    times, got = read_trajectory(path, uvms_robot.joint_names)
    np.testing.assert_allclose(times, [0.0, 0.5, 1.0])
    np.testing.assert_allclose(got, qs)
    g = build_scene_graph(uvms_robot, tank_scene, tank_goals["goals"][5], trajectory=path)
    assert g.configurations is not None and g.info["trajectory_points"] == 3
    at_start = RobotPoser(uvms_robot, np.eye(4)).poses(qs[0])
    name, index = g.robot_geometry[-1]
    node = g.nodes[name]
    assert isinstance(node, Solid)
    np.testing.assert_allclose(node.pose, at_start[index])
    path_node = g.nodes["/trajectory/ee_path"]
    assert isinstance(path_node, Lines) and path_node.segments.shape == (2, 2, 3)


def test_bad_trajectories_are_input_errors(tmp_path: Path, uvms_robot: RobotModel) -> None:
    """Missing joints, decreasing times and non-JSON files are reported, naming the problem."""
    names = list(uvms_robot.joint_names)
    q = np.zeros((2, 5))
    with pytest.raises(InputError, match="heave"):
        read_trajectory(_trajectory_file(tmp_path / "a.json", names[1:], q[:, 1:], False), names)
    bad = {"joint_names": names, "points": [{"positions": [0.0] * 5, "time_from_start": 1.0},
                                           {"positions": [0.0] * 5, "time_from_start": 0.5}]}
    (tmp_path / "b.json").write_text(json.dumps(bad))
    with pytest.raises(InputError, match="decreases"):
        read_trajectory(tmp_path / "b.json", names)
    (tmp_path / "c.json").write_text("not json")
    with pytest.raises(InputError, match="JSON"):
        read_trajectory(tmp_path / "c.json", names)


def test_viser_server_holds_the_nodes_and_animates(tmp_path: Path, small_store: dict[str, Any],
                                                    uvms_robot: RobotModel, tank_scene: Scene,
                                                    tank_goals: dict[str, Any]) -> None:
    """The viser scene tree holds every graph node under its name; the time slider moves the
    robot to the trajectory's configuration; the highway colouring switches line sets."""
    pytest.importorskip("viser", reason="the viewer extra (viser) is not installed")
    from ahmp_ompl.viewer import Viewer, ViewerOptions

    qs = np.array([tank_goals["home"], tank_goals["goals"][0]])
    traj = _trajectory_file(tmp_path / "t.json", list(uvms_robot.joint_names), qs, True)
    g = build_scene_graph(uvms_robot, tank_scene, qs[0], store=read_store(small_store["path"], uvms_robot),
                          trajectory=traj, edge_cap=100)
    with Viewer(g, uvms_robot, np.eye(4), ViewerOptions(port=0)) as v:
        assert v.url.startswith("http://127.0.0.1:") and v.port > 0
        for name in g.nodes:
            assert v.server.scene.get_handle_by_name(name) is not None, name
        q = v.set_time(0.5)
        np.testing.assert_allclose(q, qs[1])
        name, index = g.robot_geometry[-1]
        np.testing.assert_allclose(v.handles[name].position, RobotPoser(uvms_robot, np.eye(4)).poses(qs[1])[index][:3, 3])
        v.colour_highways("uncertainty")
        assert v.handles["/highways/uncertainty"].visible and not v.handles["/highways/prior"].visible
        v.show_layer("highways", False)
        assert not any(v.handles[n].visible for n in g.layer("highways"))
        v.show_layer("highways", True)
        assert v.handles["/highways/uncertainty"].visible and not v.handles["/highways/prior"].visible


def test_view_bad_input_exits_2(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    """Bad flags and missing files are one line on stderr and exit 2, before any server starts."""
    assert run(["view", "--edges", "-1", "--screenshot", str(tmp_path / "a.png")]) == 2
    assert "--edges" in capsys.readouterr().err
    assert run(["view", "--trajectory", str(tmp_path / "none.json")]) == 2
    assert "not found" in capsys.readouterr().err
    assert run(["view", "--screenshot", str(tmp_path / "a.jpg")]) == 2
    assert ".png" in capsys.readouterr().err
    assert run(["view", "--start", "1,2", "--screenshot", str(tmp_path / "a.png")]) == 2
    assert "--start has 2 values" in capsys.readouterr().err
    assert not (tmp_path / "a.png").exists()


#: CI sets this after installing Chromium, so a missing browser fails there instead of skipping.
REQUIRE_BROWSER = os.environ.get("AHMP_REQUIRE_CHROMIUM") == "1"


@pytest.mark.slow
def test_headless_screenshot_is_not_blank(tmp_path: Path, small_store: dict[str, Any], tank_goals: dict[str, Any],
                                          uvms_robot: RobotModel) -> None:
    """``ahmp view --screenshot`` opens the page in headless Chromium, which connects and renders
    the scene: the PNG is not blank and shows the robot's, the obstacles' and the tank's colours.
    (Slow: Chromium's cold start and software WebGL take 10-40 s on a loaded machine.)"""
    pytest.importorskip("viser", reason="the viewer extra (viser) is not installed")
    if find_browser() is None:
        if REQUIRE_BROWSER:
            pytest.fail("AHMP_REQUIRE_CHROMIUM=1 but no Chromium on PATH")
        pytest.skip("no headless Chromium on PATH (Debian: apt-get install chromium; .ci/run installs it)")
    from PIL import Image

    qs = np.array([tank_goals["home"], tank_goals["goals"][0]])
    traj = _trajectory_file(tmp_path / "t.json", list(uvms_robot.joint_names), qs, False)
    out = tmp_path / "view.png"
    code = run(["view", "--store", str(small_store["path"]), "--trajectory", str(traj), "--screenshot", str(out)])
    assert code == 0 and out.is_file()
    img = np.asarray(Image.open(out).convert("RGB"))
    assert img.shape == (800, 1280, 3) and not is_blank(img)

    px = img.reshape(-1, 3).astype(int)
    blue = np.mean(px[:, 2] > px[:, 0] + 50)  # the robot's steel blue (ROBOT_COLOR)
    sand = np.mean(px[:, 0] > px[:, 2] + 40)  # the pipe and the block (OBSTACLE_COLOR)
    pale = np.mean(px.min(axis=1) > 150)  # the translucent tank walls and floor (STRUCTURE_COLOR)
    assert blue > 0.01 and sand > 0.005 and pale > 0.5, (blue, sand, pale)


def test_blank_images_are_detected() -> None:
    """A flat image is blank; one with a drawn square is not."""
    img = np.full((40, 60, 3), 240, dtype=np.uint8)
    assert is_blank(img)
    img[10:20, 10:30] = (90, 130, 200)
    assert not is_blank(img)


def test_a_port_in_use_is_refused_before_any_work(capsys: pytest.CaptureFixture[str]) -> None:
    """``--port`` naming a port another process listens on is exit 2 naming the port (viser
    alone would silently move to the next one), and an address of another machine is refused."""
    import socket

    with socket.socket() as sock:
        sock.bind(("127.0.0.1", 0))
        sock.listen()
        taken = sock.getsockname()[1]
        assert run(["view", "--scene", "none", "--port", str(taken)]) == 2
        assert f"port {taken} is in use" in capsys.readouterr().err
    assert run(["view", "--scene", "none", "--host", "192.0.2.1"]) == 2  # TEST-NET-1: never local
    assert "192.0.2.1" in capsys.readouterr().err


def test_mesh_obstacles_are_drawn_scaled(tmp_path: Path, uvms_robot: RobotModel, uvms_home: np.ndarray) -> None:
    """A mesh obstacle becomes a mesh solid with the file's faces and scaled vertices at its pose."""
    import trimesh

    from ahmp_ompl.scene import Obstacle

    box = trimesh.creation.box(extents=(0.2, 0.1, 0.4))
    stl = tmp_path / "rock.stl"
    box.export(stl)
    pose = Pose(xyz=(0.5, 0.0, 0.6))
    scene = Scene([Obstacle("rock", "mesh", pose=pose, file=stl, scale=(2.0, 1.0, 1.0))], name="m")
    node = build_scene_graph(uvms_robot, scene, uvms_home).nodes["/scene/rock"]
    assert isinstance(node, Solid) and node.shape == "mesh" and node.vertices is not None and node.faces is not None
    np.testing.assert_allclose(np.ptp(node.vertices, axis=0), [0.4, 0.1, 0.4], atol=1e-6)
    assert len(node.faces) == len(box.faces)
    np.testing.assert_allclose(node.pose, pose.matrix())
