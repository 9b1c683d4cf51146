"""Scenes: obstacles in the world frame, loaded from YAML, with a version counter.

Schema (``version: 1``)::

    name: tank                         # free text
    version: 1                         # schema version (integer)
    robot_pose: {xyz: [x, y, z], rpy: [r, p, y]}   # robot root link in the world (default identity)
    obstacles:
      - name: floor                    # unique, non-empty
        type: box                      # box | sphere | cylinder | mesh | pointcloud | octree
        size: [sx, sy, sz]             # box: full extents (m), all > 0
        radius: r                      # sphere, cylinder (m, > 0)
        length: l                      # cylinder, along its local z (m, > 0)
        file: meshes/rock.stl          # mesh: path relative to the YAML file
        scale: [1, 1, 1]               # mesh: optional scale
        pose: {xyz: [x, y, z], rpy: [r, p, y]}     # shape centre in the world (rpy: fixed-axis XYZ)
      - name: sonar                    # a point cloud, stored as an occupancy octree
        type: pointcloud               # (``octree`` is the same entry)
        file: scans/tank.ply           # .npy, .ply or .pcd, relative to the YAML file
        pose: {xyz: [...], rpy: [...]} # the sensor's pose in the world (or ``frame``:
        frame: [x, y, z, qx, qy, qz, qw]  #  the same as a quaternion); default: world frame
        resolution: 0.02               # cell size (m), default 0.02

A point-cloud obstacle is an :class:`~ahmp_ompl.octomap.OccupancyMap`: the cells of a world-frame
grid its points occupy (its :attr:`Obstacle.pose` stays the identity). :meth:`Scene.update_map`
replaces or merges a map's cells from a new scan; the scene records which cells changed
(:meth:`Scene.changes_between`), so caches need to re-check only what lies near them. Every other
change (adding or moving a primitive, the robot's pose) is recorded as a change of anything.

Every change of the obstacle set (add, remove, move) moves the scene's :class:`~ahmp_ompl.world.World`
(:attr:`Scene.world`; :attr:`Scene.version` reads it); collision checkers, certificates and the
planner's caches all ask that one version to know when to re-validate.
"""

from __future__ import annotations

import logging
import math
import os
from collections.abc import Iterator, Mapping, Sequence
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np

from .errors import SceneError, UnknownNameError
from .octomap import DEFAULT_RESOLUTION, MapChange, OccupancyMap, load_points, pose_from_xyz_quat
from .world import WORLD_HISTORY, World

logger = logging.getLogger(__name__)

SCHEMA_VERSION = 1
OBSTACLE_TYPES = ("box", "sphere", "cylinder", "mesh", "octree")
#: YAML entry types: the obstacle types, and ``pointcloud`` (an ``octree`` built from points).
ENTRY_TYPES = (*OBSTACLE_TYPES, "pointcloud")
#: Scene changes remembered for :meth:`Scene.changes_between` (older ones count as unknown).
CHANGE_LOG_SIZE = WORLD_HISTORY
_MAP_FIELDS = {"name", "type", "file", "pose", "frame", "resolution"}
_FIELDS = {
    "octree": _MAP_FIELDS,
    "pointcloud": _MAP_FIELDS,
    "box": {"name", "type", "size", "pose"},
    "sphere": {"name", "type", "radius", "pose"},
    "cylinder": {"name", "type", "radius", "length", "pose"},
    "mesh": {"name", "type", "file", "scale", "pose"},
}


def rpy_to_matrix(rpy: Sequence[float]) -> np.ndarray:
    """Rotation matrix of fixed-axis roll-pitch-yaw angles (URDF convention: R = Rz Ry Rx)."""
    r, p, y = (float(a) for a in rpy)
    cr, sr, cp, sp, cy, sy = math.cos(r), math.sin(r), math.cos(p), math.sin(p), math.cos(y), math.sin(y)
    return np.array(
        [
            [cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr],
            [sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr],
            [-sp, cp * sr, cp * cr],
        ]
    )


@dataclass(frozen=True)
class Pose:
    """A rigid transform: translation ``xyz`` (m) and fixed-axis ``rpy`` angles (rad)."""

    xyz: tuple[float, float, float] = (0.0, 0.0, 0.0)
    rpy: tuple[float, float, float] = (0.0, 0.0, 0.0)

    def matrix(self) -> np.ndarray:
        """4x4 homogeneous matrix."""
        m = np.eye(4)
        m[:3, :3] = rpy_to_matrix(self.rpy)
        m[:3, 3] = self.xyz
        return m


@dataclass(frozen=True)
class Obstacle:
    """One obstacle. ``size`` for boxes (full extents), ``radius``/``length`` for spheres and
    cylinders (length along local z), ``file``/``scale`` for meshes, ``occupancy`` (cells in the
    world frame, identity ``pose``) for octrees; ``pose`` in the world frame."""

    name: str
    type: str
    pose: Pose = field(default_factory=Pose)
    size: tuple[float, float, float] | None = None
    radius: float | None = None
    length: float | None = None
    file: Path | None = None
    scale: tuple[float, float, float] = (1.0, 1.0, 1.0)
    occupancy: OccupancyMap | None = None

    def __post_init__(self) -> None:
        where = f"obstacle {self.name!r}"
        if not self.name:
            raise SceneError("obstacle name must be a non-empty string")
        if self.type not in OBSTACLE_TYPES:
            raise SceneError(f"{where}: type {self.type!r} is not one of {', '.join(OBSTACLE_TYPES)}")
        if self.type == "box" and (
            self.size is None or len(self.size) != 3 or not all(_pos(v) for v in self.size)
        ):
            raise SceneError(f"{where}: field 'size' must be three positive numbers, got {self.size}")
        if self.type in ("sphere", "cylinder") and not _pos(self.radius):
            raise SceneError(f"{where}: field 'radius' must be a positive number, got {self.radius}")
        if self.type == "cylinder" and not _pos(self.length):
            raise SceneError(f"{where}: field 'length' must be a positive number, got {self.length}")
        if self.type == "mesh":
            if self.file is None or not Path(self.file).is_file():
                raise SceneError(f"{where}: field 'file' must name an existing mesh file, got {self.file}")
            if len(self.scale) != 3 or not all(_pos(v) for v in self.scale):
                raise SceneError(f"{where}: field 'scale' must be three positive numbers")
        if self.type == "octree" and not isinstance(self.occupancy, OccupancyMap):
            raise SceneError(f"{where}: an octree obstacle needs its occupancy map")
        if self.type == "octree" and self.pose != Pose():
            raise SceneError(f"{where}: an octree's cells are in the world frame; its pose must be the identity")


def _pos(v: float | None) -> bool:
    return v is not None and math.isfinite(v) and v > 0


class Scene:
    """A set of named obstacles in the world frame plus the robot's root pose.

    Mutating methods (:meth:`add`, :meth:`remove`, :meth:`move`, :meth:`set_robot_pose`,
    :meth:`add_map`, :meth:`update_map`) bump :attr:`version`. Iterating yields the obstacles in
    insertion order.
    """

    def __init__(
        self,
        obstacles: Sequence[Obstacle] = (),
        *,
        name: str = "scene",
        robot_pose: Pose | None = None,
        source: Path | None = None,
    ) -> None:
        self.name = name
        self.source = source
        self.robot_pose = robot_pose or Pose()
        self._obstacles: dict[str, Obstacle] = {}
        #: the one owner of this scene's version (every cache of the scene asks it)
        self.world = World(CHANGE_LOG_SIZE)
        for ob in obstacles:
            self.add(ob)
        self.world = World(CHANGE_LOG_SIZE)  # the obstacles it was made with are version 0

    @property
    def version(self) -> int:
        """The scene's version (:attr:`World.version` of :attr:`world`): bumped by every change."""
        return self.world.version

    def _bump(self, change: tuple[MapChange, ...] | None) -> None:
        self.world.changed(change)

    def changes_between(self, old: int, new: int) -> list[MapChange] | None:
        """The map cells changed from version ``old`` to ``new`` (``[]``: nothing changed), or
        ``None`` when anything may have changed in between: a change other than a map update, a
        version before the oldest one remembered, or ``new`` not after ``old``."""
        return self.world.changes(old, new)

    def __iter__(self) -> Iterator[Obstacle]:
        return iter(list(self._obstacles.values()))

    def __len__(self) -> int:
        return len(self._obstacles)

    def __contains__(self, name: object) -> bool:
        return name in self._obstacles

    def __getitem__(self, name: str) -> Obstacle:
        try:
            return self._obstacles[name]
        except KeyError:
            raise UnknownNameError("obstacle", name, self._obstacles) from None

    @property
    def obstacle_names(self) -> tuple[str, ...]:
        """Names of the obstacles, in insertion order."""
        return tuple(self._obstacles)

    def add(self, obstacle: Obstacle) -> None:
        """Add an obstacle (its name must be new) and bump the version."""
        if obstacle.name in self._obstacles:
            raise SceneError(f"an obstacle named {obstacle.name!r} already exists")
        self._obstacles[obstacle.name] = obstacle
        occ = obstacle.occupancy
        self._bump((occ.change_all(),) if occ is not None else None)

    def remove(self, name: str) -> Obstacle:
        """Remove and return an obstacle; bump the version."""
        ob = self[name]
        del self._obstacles[name]
        self._bump((ob.occupancy.change_all(),) if ob.occupancy is not None else None)
        return ob

    def move(self, name: str, pose: Pose) -> None:
        """Give an obstacle a new world pose; bump the version."""
        self._obstacles[name] = replace(self[name], pose=pose)
        self._bump(None)

    def set_robot_pose(self, pose: Pose) -> None:
        """Place the robot's root link in the world; bump the version."""
        self.robot_pose = pose
        self._bump(None)

    # ------------------------------------------------------------------ occupancy maps
    @property
    def map_names(self) -> tuple[str, ...]:
        """Names of the point-cloud (octree) obstacles, in insertion order."""
        return tuple(o.name for o in self if o.type == "octree")

    def add_map(
        self, name: str, points: Any, *, pose: np.ndarray | None = None, resolution: float = DEFAULT_RESOLUTION
    ) -> Obstacle:
        """Add a point-cloud obstacle from ``points`` (N, 3) in the world frame, or in a sensor
        frame whose world pose is the 4x4 ``pose``; its cells are ``resolution`` (m) boxes."""
        ob = Obstacle(name=name, type="octree", occupancy=OccupancyMap.from_points(points, resolution, pose))
        self.add(ob)
        return ob

    def update_map(
        self,
        points: Any,
        *,
        pose: np.ndarray | None = None,
        mode: str = "replace",
        name: str | None = None,
        resolution: float = DEFAULT_RESOLUTION,
    ) -> MapChange:
        """Take in a scan: ``mode="replace"`` makes ``points`` the map's whole content (cells it
        no longer sees are cleared: free space seen again), ``"merge"`` adds their cells.
        ``points`` (N, 3) are in the world frame or in a sensor frame at the 4x4 ``pose``.
        ``name`` is the map obstacle (default: the scene's only one; a new map named ``map`` of
        ``resolution`` when there is none). Bumps the version and records the changed cells."""
        if name is None:
            maps = self.map_names
            if len(maps) > 1:
                raise SceneError(f"the scene has several maps ({', '.join(maps)}); name the one to update")
            name = maps[0] if maps else "map"
        if name in self._obstacles:
            ob = self[name]
        else:
            ob = Obstacle(name=name, type="octree", occupancy=OccupancyMap(resolution))
        if ob.occupancy is None:
            raise SceneError(f"obstacle {name!r} is a {ob.type}, not a map")
        new, change = ob.occupancy.updated(points, pose, mode)  # type: ignore[arg-type]
        self._obstacles[name] = replace(ob, occupancy=new)
        self._bump((change,))
        logger.debug("map %r: %s update, %d cells, %d changed", name, mode, new.n_cells, change.n_cells)
        return change

    def fingerprint(self) -> str:
        """A stable text digest of the obstacle set (for stores and logs)."""
        import hashlib

        text = repr((self.robot_pose, sorted((o.name, repr(o)) for o in self)))
        return hashlib.sha256(text.encode()).hexdigest()

    # ------------------------------------------------------------------ YAML
    @classmethod
    def from_yaml(cls, path: str | os.PathLike[str]) -> Scene:
        """Load a scene file; errors name the file, the obstacle entry and the field."""
        import yaml

        p = Path(path).expanduser()
        if not p.is_file():
            raise SceneError(f"scene file not found: {path}")
        try:
            doc = yaml.safe_load(p.read_text())
        except yaml.YAMLError as exc:
            # PyYAML's message spans several lines (context, snippet, caret); keep one line
            mark = getattr(exc, "problem_mark", None)
            at = f" at line {mark.line + 1}, column {mark.column + 1}" if mark is not None else ""
            problem = getattr(exc, "problem", None) or str(exc)
            raise SceneError(f"{p}: not valid YAML{at}: {' '.join(str(problem).split())}") from exc
        return cls.from_dict(doc, source=p)

    @classmethod
    def from_dict(cls, doc: Any, *, source: Path | None = None) -> Scene:
        """Build a scene from a parsed YAML mapping (see the module docstring for the schema)."""
        where = str(source) if source else "scene"
        if not isinstance(doc, Mapping):
            raise SceneError(f"{where}: top level must be a mapping with an 'obstacles' list")
        unknown = set(doc) - {"name", "version", "robot_pose", "obstacles"}
        if unknown:
            raise SceneError(
                f"{where}: unknown top-level field(s) {sorted(unknown)}; "
                "allowed: name, version, robot_pose, obstacles"
            )
        ver = doc.get("version", SCHEMA_VERSION)
        if ver != SCHEMA_VERSION:
            raise SceneError(f"{where}: schema version {ver!r} is not supported (expected {SCHEMA_VERSION})")
        robot_pose = _parse_pose(doc.get("robot_pose"), f"{where}: robot_pose")
        entries = doc.get("obstacles", [])
        if entries is None:
            entries = []
        if not isinstance(entries, list):
            raise SceneError(f"{where}: 'obstacles' must be a list")
        base = source.parent if source else Path.cwd()
        obstacles = []
        seen: set[str] = set()
        for i, entry in enumerate(entries):
            label = f"{where}: obstacle #{i}"
            if not isinstance(entry, Mapping):
                raise SceneError(f"{label}: must be a mapping")
            name = entry.get("name")
            if not isinstance(name, str) or not name:
                raise SceneError(f"{label}: field 'name' must be a non-empty string")
            label = f"{where}: obstacle {name!r}"
            if name in seen:
                raise SceneError(f"{label}: duplicate name")
            seen.add(name)
            typ = entry.get("type")
            if typ not in ENTRY_TYPES:
                raise SceneError(f"{label}: field 'type' must be one of {', '.join(ENTRY_TYPES)}, got {typ!r}")
            extra = set(entry) - _FIELDS[typ]
            if extra:
                raise SceneError(
                    f"{label}: field(s) {sorted(extra)} do not apply to a {typ}; "
                    f"allowed: {', '.join(sorted(_FIELDS[typ]))}"
                )
            if typ in ("pointcloud", "octree"):
                obstacles.append(_parse_map(entry, name, base, label, where))
                continue
            kwargs: dict[str, Any] = {"name": name, "type": typ}
            kwargs["pose"] = _parse_pose(entry.get("pose"), f"{label}: field 'pose'")
            try:
                if typ == "box":
                    kwargs["size"] = _vec(entry.get("size"), 3, f"{label}: field 'size'")
                if typ in ("sphere", "cylinder"):
                    kwargs["radius"] = _num(entry.get("radius"), f"{label}: field 'radius'")
                if typ == "cylinder":
                    kwargs["length"] = _num(entry.get("length"), f"{label}: field 'length'")
                if typ == "mesh":
                    f = entry.get("file")
                    if not isinstance(f, str):
                        raise SceneError(f"{label}: field 'file' must be a path string")
                    kwargs["file"] = (base / f).resolve()
                    if "scale" in entry:
                        kwargs["scale"] = _vec(entry["scale"], 3, f"{label}: field 'scale'")
                obstacles.append(Obstacle(**kwargs))
            except SceneError as exc:
                msg = str(exc)
                raise SceneError(msg if msg.startswith(where) else f"{where}: {msg}") from None
        name = doc.get("name", source.stem if source else "scene")
        return cls(obstacles, name=str(name), robot_pose=robot_pose, source=source)


def _parse_map(entry: Mapping[str, Any], name: str, base: Path, label: str, where: str) -> Obstacle:
    """A ``pointcloud``/``octree`` entry: points from ``file`` moved by ``pose`` or ``frame``."""
    f = entry.get("file")
    if not isinstance(f, str):
        raise SceneError(f"{label}: field 'file' must be a point cloud path (.npy, .ply, .pcd)")
    if "pose" in entry and "frame" in entry:
        raise SceneError(f"{label}: give the sensor pose as 'pose' or 'frame', not both")
    try:
        if "frame" in entry:
            sensor = pose_from_xyz_quat(_vec(entry["frame"], 7, f"{label}: field 'frame'"))
        else:
            sensor = _parse_pose(entry.get("pose"), f"{label}: field 'pose'").matrix()
        res = _num(entry.get("resolution", DEFAULT_RESOLUTION), f"{label}: field 'resolution'")
        points = load_points((base / f).resolve())
        occupancy = OccupancyMap.from_points(points, res, sensor)
    except SceneError as exc:
        msg = str(exc)
        raise SceneError(msg if msg.startswith(where) else f"{label}: {msg}") from None
    except ValueError as exc:  # OptionsError (a bad resolution or quaternion)
        raise SceneError(f"{label}: {exc}") from None
    return Obstacle(name=name, type="octree", occupancy=occupancy)


def _num(v: Any, where: str) -> float:
    if isinstance(v, bool) or not isinstance(v, int | float) or not math.isfinite(float(v)):
        raise SceneError(f"{where} must be a finite number, got {v!r}")
    return float(v)


def _vec(v: Any, n: int, where: str) -> tuple[float, ...]:
    if not isinstance(v, list | tuple) or len(v) != n:
        raise SceneError(f"{where} must be a list of {n} numbers, got {v!r}")
    return tuple(_num(x, where) for x in v)


def _parse_pose(v: Any, where: str) -> Pose:
    if v is None:
        return Pose()
    if not isinstance(v, Mapping) or set(v) - {"xyz", "rpy"}:
        raise SceneError(f"{where} must be a mapping with 'xyz' and/or 'rpy', got {v!r}")
    xyz = _vec(v.get("xyz", [0, 0, 0]), 3, f"{where}.xyz")
    rpy = _vec(v.get("rpy", [0, 0, 0]), 3, f"{where}.rpy")
    return Pose(xyz=xyz, rpy=rpy)  # type: ignore[arg-type]
