"""The viewer's scene graph as plain data: solids, line sets and point sets with names, poses and
colours, built from a :class:`~ahmp_ompl.robot.RobotModel`'s collision primitives and a
:class:`~ahmp_ompl.scene.Scene`'s obstacles.

Nothing here imports viser: the graph is what a test inspects without a browser, and what
:mod:`.server` hands to viser node by node. Names follow viser's scene tree (``/robot/<geometry>``,
``/scene/<obstacle>``, ``/roadmap/edges``, ``/highways/...``, ``/trajectory/...``), so the
first path element is the layer a GUI checkbox shows or hides.

Obstacles are drawn by a function chosen by their ``type`` (:data:`OBSTACLE_DRAWERS`); a type
without a drawer (a new kind of obstacle) is skipped with a log line rather than failing.
"""

from __future__ import annotations

import logging
import math
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import pinocchio as pin

from ..robot import RobotModel
from ..scene import Obstacle, Scene

logger = logging.getLogger(__name__)

#: RGB colour, 0..255 per channel.
Rgb = tuple[int, int, int]

#: Colour of the robot's collision geometry (a light steel grey-blue).
ROBOT_COLOR: Rgb = (90, 130, 200)
#: Colour of obstacles (sand).
OBSTACLE_COLOR: Rgb = (205, 170, 110)
#: Colour of large structure (tank walls, floors): drawn translucent so the robot stays visible.
STRUCTURE_COLOR: Rgb = (150, 175, 190)
#: An obstacle whose two largest extents are at or above this (m) is a plate: structure (walls,
#: floor), not an obstacle in the workspace (a long thin pipe stays an obstacle).
STRUCTURE_EXTENT_M = 1.0
#: Opacity of structure (0 transparent .. 1 opaque).
STRUCTURE_OPACITY = 0.25
#: Colour of octree / point-cloud cells, and their size (m) when the obstacle does not say.
CELL_COLOR: Rgb = (120, 120, 120)
DEFAULT_CELL_M = 0.02

SHAPES = ("box", "sphere", "cylinder", "capsule", "mesh")


@dataclass(frozen=True)
class Solid:
    """A solid of the graph.

    Attributes:
        name: scene-tree name (``/layer/...``).
        shape: one of :data:`SHAPES`.
        size: box: full extents (x, y, z); sphere: (radius,); cylinder and capsule: (radius,
            length) along local z (m).
        pose: 4x4 world pose of the shape's centre.
        color: RGB.
        opacity: ``None`` opaque, else 0..1.
        vertices, faces: a mesh's (V, 3) vertices (already scaled, local frame) and (F, 3) faces.
    """

    name: str
    shape: str
    size: tuple[float, ...]
    pose: np.ndarray
    color: Rgb
    opacity: float | None = None
    vertices: np.ndarray | None = None
    faces: np.ndarray | None = None

    def __post_init__(self) -> None:
        if self.shape not in SHAPES:
            raise ValueError(f"solid {self.name!r}: shape {self.shape!r} is not one of {', '.join(SHAPES)}")


@dataclass(frozen=True)
class Lines:
    """Line segments: ``segments`` (N, 2, 3) world points, ``colors`` (N, 2, 3) uint8 RGB."""

    name: str
    segments: np.ndarray
    colors: np.ndarray
    thickness: float = 0.004
    visible: bool = True


@dataclass(frozen=True)
class Points:
    """A point set: ``points`` (N, 3) world positions, ``colors`` (N, 3) uint8, ``size`` (m)."""

    name: str
    points: np.ndarray
    colors: np.ndarray
    size: float = 0.01
    visible: bool = True


Node = Solid | Lines | Points


@dataclass(frozen=True)
class LegendEntry:
    """One line of the view's legend: a colour swatch (two for a colour map: ``color`` at its top,
    ``low`` at its bottom), a label and the layer it explains."""

    label: str
    color: Rgb
    layer: str
    low: Rgb | None = None


@dataclass
class SceneGraph:
    """Every node of the view by name, plus what the animation needs.

    Attributes:
        nodes: name -> node, in insertion order.
        robot_geometry: for each robot solid, its name and index in the robot's collision model
            (its pose follows the robot's configuration; see :class:`RobotPoser`).
        times, configurations: the trajectory to animate (s; (T, dof)), or ``None``.
        info: short facts shown in the GUI and logged (counts, what was skipped).
        legend: what each colour means, in drawing order (the GUI panel and the screenshot show it).
    """

    nodes: dict[str, Node] = field(default_factory=dict)
    robot_geometry: list[tuple[str, int]] = field(default_factory=list)
    times: np.ndarray | None = None
    configurations: np.ndarray | None = None
    info: dict[str, Any] = field(default_factory=dict)
    legend: list[LegendEntry] = field(default_factory=list)

    def summary(self) -> str:
        """What the view shows, in words (for the GUI and the command line)."""
        i = self.info
        parts = [f"{i.get('robot_geometries', 0)} robot geometries", f"{i.get('obstacles', 0)} obstacles"]
        if i.get("obstacles_skipped"):
            parts.append(f"skipped {', '.join(i['obstacles_skipped'])}")
        if "roadmap_edges" in i:
            parts.append(f"{i['roadmap_edges_drawn']:,} of {i['roadmap_edges']:,} roadmap edges "
                         f"({i['roadmap_milestones']:,} milestones)")
        if "primitives" in i:
            parts.append(f"{i['primitives']} highways ({i['highway_nodes']} nodes)")
        if "trajectory_points" in i:
            parts.append(f"trajectory {i['trajectory_duration_s']:.1f} s ({i['trajectory_points']:,} points, "
                         f"{i.get('goals', 1)} goal{'s' if i.get('goals', 1) != 1 else ''})")
        return ", ".join(parts)

    def add(self, node: Node) -> None:
        """Add a node; its name must be new."""
        if node.name in self.nodes:
            raise ValueError(f"scene graph already has a node named {node.name!r}")
        self.nodes[node.name] = node

    def layer(self, layer: str) -> dict[str, Node]:
        """The nodes under ``/layer/``."""
        prefix = f"/{layer}/"
        return {n: v for n, v in self.nodes.items() if n.startswith(prefix)}

    @property
    def layers(self) -> tuple[str, ...]:
        """The layers present, in order of first appearance."""
        seen: dict[str, None] = {}
        for name in self.nodes:
            seen.setdefault(name.split("/")[1], None)
        return tuple(seen)

    def bounds(self, layers: tuple[str, ...] | None = None) -> tuple[np.ndarray, np.ndarray]:
        """Axis-aligned bounds (lower, upper) of the node centres / points of ``layers``."""
        pts: list[np.ndarray] = []
        for name, node in self.nodes.items():
            if layers is not None and name.split("/")[1] not in layers:
                continue
            if isinstance(node, Solid):
                pts.append(node.pose[:3, 3][None])
            elif isinstance(node, Lines) and len(node.segments):
                pts.append(node.segments.reshape(-1, 3))
            elif isinstance(node, Points) and len(node.points):
                pts.append(node.points)
        if not pts:
            return np.zeros(3), np.zeros(3)
        allp = np.concatenate(pts)
        return allp.min(axis=0), allp.max(axis=0)


# ---------------------------------------------------------------------------- robot
def _geometry_solid(robot: RobotModel, index: int, name: str, pose: np.ndarray) -> Solid | None:
    """The solid of collision geometry ``index`` of ``robot`` (``None`` for an unknown kind)."""
    gobj = robot.collision_model.geometryObjects[index]
    geom = gobj.geometry
    kind = type(geom).__name__
    if kind == "Box":
        return Solid(name, "box", tuple(float(2 * h) for h in geom.halfSide), pose, ROBOT_COLOR)
    if kind == "Sphere":
        return Solid(name, "sphere", (float(geom.radius),), pose, ROBOT_COLOR)
    if kind in ("Cylinder", "Capsule"):
        return Solid(name, kind.lower(), (float(geom.radius), float(2 * geom.halfLength)), pose, ROBOT_COLOR)
    mesh = _robot_mesh(gobj)
    if mesh is not None:
        return Solid(name, "mesh", (), pose, ROBOT_COLOR, vertices=mesh[0], faces=mesh[1])
    logger.info("viewer: robot geometry %s of kind %s is not drawn", gobj.name, kind)
    return None


def _robot_mesh(gobj: Any) -> tuple[np.ndarray, np.ndarray] | None:
    """A mesh geometry's scaled vertices and faces, from its file or from coal's BVH."""
    path = Path(str(gobj.meshPath)) if gobj.meshPath else None
    scale = np.asarray(gobj.meshScale, dtype=float)
    if path is not None and path.is_file():
        loaded = load_mesh(path)
        if loaded is not None:
            return loaded[0] * scale, loaded[1]
    geom = gobj.geometry
    try:
        n_v, n_t = int(geom.num_vertices), int(geom.num_tris)
        verts = np.array([np.asarray(geom.vertices(i)) for i in range(n_v)], dtype=float)
        tris = np.array([[geom.tri_indices(i)[k] for k in range(3)] for i in range(n_t)], dtype=np.int64)
    except (AttributeError, TypeError, RuntimeError):
        return None
    return (verts, tris) if n_v and n_t else None


def load_mesh(path: Path) -> tuple[np.ndarray, np.ndarray] | None:
    """Vertices and faces of a mesh file (trimesh), or ``None`` (logged) when it cannot be read."""
    import trimesh

    try:
        mesh: Any = trimesh.load(str(path), force="mesh")
    except Exception as exc:  # trimesh raises many kinds on a bad file
        logger.warning("viewer: cannot read mesh %s: %s", path, exc)
        return None
    verts = np.asarray(mesh.vertices, dtype=float)
    faces = np.asarray(mesh.faces, dtype=np.int64)
    if not len(verts) or not len(faces):
        logger.warning("viewer: mesh %s is empty", path)
        return None
    return verts, faces


class RobotPoser:
    """World poses of the robot's collision geometries at a planning configuration.

    Args:
        robot: the robot.
        base: 4x4 pose of the robot's root in the world (the scene's ``robot_pose``).
    """

    def __init__(self, robot: RobotModel, base: np.ndarray) -> None:
        self.robot = robot
        self.base = np.asarray(base, dtype=float)
        self._gdata = robot.collision_model.createData()
        self._data = robot.model.createData()

    def poses(self, q: np.ndarray) -> list[np.ndarray]:
        """4x4 world pose of every collision geometry, in the collision model's order."""
        r = self.robot
        pin.updateGeometryPlacements(r.model, self._data, r.collision_model, self._gdata, r.full_configuration(q))
        return [self.base @ np.asarray(m.homogeneous) for m in self._gdata.oMg]


def add_robot(graph: SceneGraph, robot: RobotModel, q: np.ndarray, base: np.ndarray) -> None:
    """Add the robot's collision primitives at configuration ``q`` as ``/robot/<geometry>``."""
    poses = RobotPoser(robot, base).poses(q)
    skipped = 0
    for i, gobj in enumerate(robot.collision_model.geometryObjects):
        name = f"/robot/{gobj.name}"
        solid = _geometry_solid(robot, i, name, poses[i])
        if solid is None:
            skipped += 1
            continue
        graph.add(solid)
        graph.robot_geometry.append((name, i))
    graph.info["robot_geometries"] = len(graph.robot_geometry)
    if graph.robot_geometry:
        graph.legend.append(LegendEntry("robot (collision geometry)", ROBOT_COLOR, "robot"))
    if skipped:
        graph.info["robot_geometries_skipped"] = skipped


# ---------------------------------------------------------------------------- scene
def _is_structure(extents: np.ndarray) -> bool:
    big = np.sort(np.asarray(extents, dtype=float).reshape(-1))[::-1]
    return len(big) >= 2 and bool(big[1] >= STRUCTURE_EXTENT_M)


def _style(extents: np.ndarray) -> tuple[Rgb, float | None]:
    return (STRUCTURE_COLOR, STRUCTURE_OPACITY) if _is_structure(extents) else (OBSTACLE_COLOR, None)


def _draw_box(ob: Obstacle) -> list[Node]:
    assert ob.size is not None  # validated by Obstacle
    color, opacity = _style(np.asarray(ob.size))
    return [Solid(f"/scene/{ob.name}", "box", tuple(ob.size), ob.pose.matrix(), color, opacity)]


def _draw_sphere(ob: Obstacle) -> list[Node]:
    assert ob.radius is not None
    color, opacity = _style(np.full(3, 2 * ob.radius))
    return [Solid(f"/scene/{ob.name}", "sphere", (ob.radius,), ob.pose.matrix(), color, opacity)]


def _draw_cylinder(ob: Obstacle) -> list[Node]:
    assert ob.radius is not None and ob.length is not None
    color, opacity = _style(np.array([2 * ob.radius, 2 * ob.radius, ob.length]))
    return [Solid(f"/scene/{ob.name}", "cylinder", (ob.radius, ob.length), ob.pose.matrix(), color, opacity)]


def _draw_mesh(ob: Obstacle) -> list[Node]:
    assert ob.file is not None
    loaded = load_mesh(Path(ob.file))
    if loaded is None:
        return []
    verts = loaded[0] * np.asarray(ob.scale, dtype=float)
    color, opacity = _style(np.ptp(verts, axis=0))
    return [Solid(f"/scene/{ob.name}", "mesh", (), ob.pose.matrix(), color, opacity, vertices=verts, faces=loaded[1])]


def _cells_of(ob: Any) -> tuple[np.ndarray, float] | None:
    """World-frame cell centres and cell size of an octree / point-cloud obstacle: its
    ``occupancy`` map (``centers()``, ``resolution``; cells already in the world frame), else
    ``points`` / ``centers`` arrays in the obstacle's frame moved by its pose; ``None`` without."""
    occ = getattr(ob, "occupancy", None)
    if occ is not None and callable(getattr(occ, "centers", None)):
        return np.asarray(occ.centers(), dtype=float).reshape(-1, 3), float(getattr(occ, "resolution", DEFAULT_CELL_M))
    raw = getattr(ob, "points", None)
    if raw is None:
        raw = getattr(ob, "centers", None)
    if raw is None or callable(raw):
        return None
    res = getattr(ob, "resolution", None)
    size = float(res) if isinstance(res, int | float) and math.isfinite(res) and res > 0 else DEFAULT_CELL_M
    m = ob.pose.matrix()
    return np.asarray(raw, dtype=float).reshape(-1, 3) @ m[:3, :3].T + m[:3, 3], size


def _draw_cells(ob: Obstacle) -> list[Node]:
    """An octree / point-cloud obstacle: its occupied cells as square points of the cell size."""
    cells = _cells_of(ob)
    if cells is None:
        logger.warning("viewer: %s obstacle %r has no cells to draw; skipped", ob.type, ob.name)
        return []
    world, size = cells
    colors = np.tile(np.array(CELL_COLOR, dtype=np.uint8), (len(world), 1))
    return [Points(f"/scene/{ob.name}", world, colors, size=size)]


#: Obstacle type -> drawer. A type missing here is skipped with a log line.
OBSTACLE_DRAWERS: Mapping[str, Callable[[Obstacle], list[Node]]] = {
    "box": _draw_box,
    "sphere": _draw_sphere,
    "cylinder": _draw_cylinder,
    "mesh": _draw_mesh,
    "octree": _draw_cells,
    "pointcloud": _draw_cells,
    "point_cloud": _draw_cells,
}


def add_scene(graph: SceneGraph, scene: Scene) -> None:
    """Add every obstacle of ``scene`` as ``/scene/<name>`` (unknown types skipped and logged)."""
    drawn, skipped = 0, []
    for ob in scene:
        drawer = OBSTACLE_DRAWERS.get(ob.type)
        if drawer is None:
            logger.warning("viewer: obstacle %r of type %r has no drawer; skipped (drawn types: %s)",
                           ob.name, ob.type, ", ".join(OBSTACLE_DRAWERS))
            skipped.append(ob.name)
            continue
        nodes = drawer(ob)
        if not nodes:
            skipped.append(ob.name)
        for node in nodes:
            graph.add(node)
            drawn += 1
    graph.info["obstacles"] = drawn
    solids = [n for n in graph.layer("scene").values() if isinstance(n, Solid)]
    if any(n.color == OBSTACLE_COLOR for n in solids):
        graph.legend.append(LegendEntry("obstacles", OBSTACLE_COLOR, "scene"))
    if any(n.color == STRUCTURE_COLOR for n in solids):
        graph.legend.append(LegendEntry("tank walls and floor (translucent)", STRUCTURE_COLOR, "scene"))
    if any(isinstance(n, Points) for n in graph.layer("scene").values()):
        graph.legend.append(LegendEntry("map cells", CELL_COLOR, "scene"))
    if skipped:
        graph.info["obstacles_skipped"] = skipped


__all__ = [
    "OBSTACLE_DRAWERS",
    "LegendEntry",
    "Lines",
    "Node",
    "Points",
    "RobotPoser",
    "SceneGraph",
    "Solid",
    "add_robot",
    "add_scene",
    "load_mesh",
]
