"""Collision checking of a robot against a scene and itself, with two backends.

* ``coal`` (default): pinocchio's GeometryModel with the scene's obstacles added to the universe
  joint; one ``pin.computeCollisions(..., stop_at_first_collision=True)`` call per configuration
  (forward kinematics, placements and narrow phase in C++). The yes/no query goes through a
  pinocchio broad-phase manager (``NaiveCollisionManager``: an AABB overlap test per object pair,
  then the narrow phase only on overlapping active pairs), about 5x faster than running the narrow
  phase on every active pair; the pair filter is the same (the manager's callback skips object
  pairs that are not active collision pairs). Queries that need per-pair results
  (:meth:`CollisionChecker.colliding_pairs`, clearance) run on the plain pair list.
* ``fcl``: python-fcl objects, transforms set from pinocchio's geometry placements in a Python
  loop over the active pairs. Slower; kept as an independent second opinion (the trajectory
  verifier re-checks with the other backend).

Self-collision pairs exclude geometries on the same joint body and on adjacent joints (parent and
child in the kinematic tree), an optional SRDF ``disable_collisions`` list and explicitly disabled
link pairs. Pairs already in contact at the reference configuration (the robot's rest pose) are
disabled too, as MoveIt's setup assistant does for its "default" pairs, with a log line each.

All geometry is expressed in the robot's root frame: obstacles are moved there with the scene's
``robot_pose``. A checker polls :attr:`Scene.version` and rebuilds its obstacles when it changed.
"""

from __future__ import annotations

import functools
import logging
import math
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Literal

import coal
import numpy as np
import pinocchio as pin

from .errors import OptionsError, UnknownNameError
from .robot import RobotModel
from .scene import Obstacle, Scene

logger = logging.getLogger(__name__)

BACKENDS = ("coal", "fcl")

#: Distance (m) below which two shapes count as touching when pairs are auto-disabled.
CONTACT_EPS = 1e-6


@dataclass(frozen=True)
class CollisionOptions:
    """Options of a :class:`CollisionChecker`.

    Attributes:
        backend: ``"coal"`` (pinocchio+coal, default) or ``"fcl"`` (python-fcl).
        self_collision: check non-adjacent robot link pairs against each other.
        disabled_pairs: extra link-name pairs never checked against each other.
        srdf: an SRDF file whose ``disable_collisions`` entries are honoured.
        disable_default_contacts: disable self pairs already touching at the reference pose.
        padding: safety margin (m) added to every primitive obstacle (boxes grow by padding on
            every face, spheres and cylinders by padding in radius and at both ends); meshes are
            not inflated. 0 checks the exact geometry.
    """

    backend: Literal["coal", "fcl"] = "coal"
    self_collision: bool = True
    disabled_pairs: tuple[tuple[str, str], ...] = ()
    srdf: Path | None = None
    disable_default_contacts: bool = True
    padding: float = 0.0

    def __post_init__(self) -> None:
        if not (math.isfinite(self.padding) and 0.0 <= self.padding < 0.5):
            raise OptionsError(f"collision padding must be in [0, 0.5) m, got {self.padding}")
        if self.backend not in BACKENDS:
            raise OptionsError(f"collision backend {self.backend!r} is unknown; choose one of {', '.join(BACKENDS)}")
        for pair in self.disabled_pairs:
            if len(pair) != 2:
                raise OptionsError(f"disabled pair {pair!r} must name exactly two links")
        if self.srdf is not None and not Path(self.srdf).is_file():
            raise OptionsError(f"SRDF file not found: {self.srdf}")


def _padded_dims(ob: Obstacle, pad: float) -> tuple[float, ...]:
    """Shape parameters of a primitive obstacle inflated by ``pad``: box (x, y, z) full extents,
    sphere (r,), cylinder (r, length); the argument order of both backends' constructors."""
    if ob.type == "box":
        assert ob.size is not None
        return tuple(v + 2 * pad for v in ob.size)
    if ob.type == "sphere":
        assert ob.radius is not None
        return (ob.radius + pad,)
    assert ob.type == "cylinder" and ob.radius is not None and ob.length is not None
    return (ob.radius + pad, ob.length + 2 * pad)


def _coal_shape(ob: Obstacle, pad: float = 0.0) -> coal.CollisionGeometry:
    ctor = {"box": coal.Box, "sphere": coal.Sphere, "cylinder": coal.Cylinder}.get(ob.type)
    if ctor is not None:
        return ctor(*_padded_dims(ob, pad))
    loader = coal.MeshLoader()
    return loader.load(str(ob.file), np.asarray(ob.scale, dtype=float))


class CollisionChecker:
    """Robot-vs-scene and self-collision checks and clearance queries.

    Args:
        robot: the robot model.
        scene: the obstacles (world frame); ``None`` means no obstacles.
        options: backend and pair filtering; defaults to :class:`CollisionOptions()`.
        reference: configuration at which touching self pairs are auto-disabled (default
            :meth:`RobotModel.home`).
    """

    def __init__(
        self,
        robot: RobotModel,
        scene: Scene | None = None,
        options: CollisionOptions | None = None,
        reference: np.ndarray | None = None,
    ) -> None:
        self.robot = robot
        self.scene = scene if scene is not None else Scene(name="empty")
        self.options = options or CollisionOptions()
        self.reference = robot.home() if reference is None else np.asarray(reference, dtype=float)
        self.checks = 0
        self._build_self_pairs()
        self._build_scene()

    @property
    def backend(self) -> str:
        """Name of the backend in use."""
        return self.options.backend

    # ------------------------------------------------------------------ set-up
    def _link_of(self, gid: int) -> str:
        gm = self.robot.collision_model
        return str(self.robot.model.frames[gm.geometryObjects[gid].parentFrame].name)

    def _build_self_pairs(self) -> None:
        model, gm = self.robot.model, self.robot.collision_model
        self.n_robot_geoms = len(gm.geometryObjects)
        disabled = {frozenset(p) for p in self.options.disabled_pairs}
        for a, b in self.options.disabled_pairs:
            for link in (a, b):
                if link not in self.robot.link_names:
                    raise UnknownNameError("link", link, self.robot.link_names)
        if self.options.srdf is not None:
            disabled |= _read_srdf_disabled(Path(self.options.srdf))
        pairs: list[tuple[int, int]] = []
        if self.options.self_collision:
            objs = gm.geometryObjects
            for i in range(len(objs)):
                for j in range(i + 1, len(objs)):
                    ji, jj = objs[i].parentJoint, objs[j].parentJoint
                    if ji == jj or model.parents[ji] == jj or model.parents[jj] == ji:
                        continue
                    if frozenset((self._link_of(i), self._link_of(j))) in disabled:
                        continue
                    pairs.append((i, j))
        self.self_pairs = pairs
        if pairs and self.options.disable_default_contacts:
            gm2 = self._make_geom_model([], pairs)
            gd2 = gm2.createData()
            q = self.robot.full_configuration(self.reference)
            pin.computeCollisions(self.robot.model, self.robot.data, gm2, gd2, q, False)
            keep = []
            for k, (i, j) in enumerate(pairs):
                if gd2.collisionResults[k].isCollision():
                    logger.info(
                        "disabling self-collision pair (%s, %s): in contact at the reference pose",
                        self._link_of(i),
                        self._link_of(j),
                    )
                else:
                    keep.append((i, j))
            self.self_pairs = keep

    def _make_geom_model(
        self, obstacles: Sequence[tuple[str, coal.CollisionGeometry, pin.SE3]], pairs: Sequence[tuple[int, int]]
    ) -> pin.GeometryModel:
        gm = self.robot.collision_model.copy()
        for name, shape, placement in obstacles:
            gm.addGeometryObject(pin.GeometryObject(f"scene::{name}", 0, 0, placement, shape))
        for i, j in pairs:
            gm.addCollisionPair(pin.CollisionPair(i, j))
        return gm

    def _build_scene(self) -> None:
        root_inv = np.linalg.inv(self.scene.robot_pose.matrix())
        obstacles = []
        self._obstacles_root: list[tuple[Obstacle, np.ndarray]] = []
        for ob in self.scene:
            m = root_inv @ ob.pose.matrix()
            obstacles.append((ob.name, _coal_shape(ob, self.options.padding), pin.SE3(m[:3, :3], m[:3, 3])))
            self._obstacles_root.append((ob, m))
        n = self.n_robot_geoms
        objs = self.robot.collision_model.geometryObjects
        scene_pairs = [(i, n + k) for i in range(n) for k in range(len(obstacles))]
        # pairs of a root-fixed robot geometry and an obstacle never change: check them once
        static = [(i, j) for (i, j) in scene_pairs if objs[i].parentJoint == 0]
        if static:
            gm_s = self._make_geom_model(obstacles, static)
            gd_s = gm_s.createData()
            pin.computeCollisions(
                self.robot.model, self.robot.data, gm_s, gd_s, self.robot.full_configuration(self.reference), False
            )
            for k, (i, j) in enumerate(static):
                if gd_s.collisionResults[k].isCollision():
                    logger.warning(
                        "robot link %s is fixed and always touches obstacle %s; that pair is ignored",
                        self._link_of(i),
                        obstacles[j - n][0],
                    )
        self.scene_pairs = [(i, j) for (i, j) in scene_pairs if objs[i].parentJoint != 0]
        self._obstacle_list = obstacles
        # collision model: scene pairs first (cheap, usually the ones that fire), then self pairs
        self._gm = self._make_geom_model(obstacles, self.scene_pairs + self.self_pairs)
        self._gd = self._gm.createData()
        # yes/no hot path: AABB broad phase over the same pairs. Naive (all object pairs) is the
        # fastest manager for a few tens of objects; the DynamicAABBTreeArray manager was seen to
        # disagree with the pair-list result, so it is not used.
        self._gd_bp = self._gm.createData()
        self._bp = pin.BroadPhaseManager_NaiveCollisionManager(self.robot.model, self._gm, self._gd_bp)
        self._gm_dist = self._make_geom_model(obstacles, self.scene_pairs)
        self._gd_dist = self._gm_dist.createData()
        self._dist_subsets: dict[frozenset[str], tuple[list[tuple[int, int]], pin.GeometryModel, pin.GeometryData]] = {}
        if self.options.backend == "fcl":
            self._fcl = _FclBackend(self)
        self._scene_version = self.scene.version
        logger.debug(
            "%s checker: %d scene pairs, %d self pairs, scene %r v%d",
            self.options.backend,
            len(self.scene_pairs),
            len(self.self_pairs),
            self.scene.name,
            self.scene.version,
        )

    def sync(self) -> None:
        """Rebuild the obstacle geometry if the scene changed since the last check."""
        if self._scene_version != self.scene.version:
            self._build_scene()

    # ------------------------------------------------------------------ queries
    def in_collision(self, q: np.ndarray) -> bool:
        """True when planning configuration ``q`` collides with the scene or itself."""
        if self._scene_version != self.scene.version:
            self._build_scene()
        self.checks += 1
        if self.options.backend == "fcl":
            return self._fcl.in_collision(q)
        return bool(
            pin.computeCollisions(self.robot.model, self.robot.data, self._bp, self.robot.full_configuration(q), True)
        )

    def segment_free(self, q0: np.ndarray, q1: np.ndarray, n: int) -> bool:
        """True when the states ``q0 + (q1 - q0) k / n`` for k = 1..n are collision-free.

        The check order is OMPL's DiscreteMotionValidator's (the end state first, then interval
        midpoints), so colliding motions fail early; ``q0`` itself is not checked (it is known
        valid). Configurations are built for the whole segment at once, which makes this about a
        quarter cheaper per state than one OMPL validity callback each.
        """
        if self._scene_version != self.scene.version:
            self._build_scene()
        order = _bisection_order(int(n))
        q0 = np.asarray(q0, dtype=float)
        d = np.asarray(q1, dtype=float) - q0
        t = np.asarray(order, dtype=float) / n
        qs = q0[None, :] + t[:, None] * d[None, :]
        if self.options.backend == "fcl" or not self.robot._simple:
            return all(not self.in_collision(q) for q in qs)
        fulls = np.repeat(self.robot._q_template[None, :], len(qs), axis=0)
        fulls[:, self.robot._plan_q_idx] = qs
        model, data, bp, collide = self.robot.model, self.robot.data, self._bp, pin.computeCollisions
        for k in range(len(fulls)):
            self.checks += 1
            if collide(model, data, bp, fulls[k], True):
                return False
        return True

    def is_valid(self, q: np.ndarray) -> bool:
        """True when ``q`` is within the joint limits and collision-free."""
        return self.robot.within_limits(q) and not self.in_collision(q)

    def colliding_pairs(self, q: np.ndarray) -> list[tuple[str, str]]:
        """All colliding (link, link-or-obstacle) name pairs at ``q`` (for error messages)."""
        self.sync()
        pin.computeCollisions(
            self.robot.model, self.robot.data, self._gm, self._gd, self.robot.full_configuration(q), False
        )
        out = []
        for k, cp in enumerate(self._gm.collisionPairs):
            if self._gd.collisionResults[k].isCollision():
                out.append((self._name(cp.first), self._name(cp.second)))
        return out

    def _name(self, gid: int) -> str:
        if gid < self.n_robot_geoms:
            return self._link_of(gid)
        return self._obstacle_list[gid - self.n_robot_geoms][0]

    def clearance(self, q: np.ndarray, links: Sequence[str] | None = None) -> float:
        """Minimum distance (m) between the robot (or only its ``links``) and any obstacle at
        ``q``; ``inf`` if there is no such pair.

        Zero or negative when in contact (coal reports penetration depth as a negative distance
        for primitive pairs).
        """
        self.sync()
        pairs = self.scene_pairs
        gm, gd = self._gm_dist, self._gd_dist
        if links is not None:
            key = frozenset(links)
            for link in key:
                if link not in self.robot.link_names:
                    raise UnknownNameError("link", link, self.robot.link_names)
            if key not in self._dist_subsets:
                sub = [(i, j) for i, j in self.scene_pairs if self._link_of(i) in key]
                gms = self._make_geom_model(self._obstacle_list, sub)
                self._dist_subsets[key] = (sub, gms, gms.createData())
            pairs, gm, gd = self._dist_subsets[key]
        if not pairs:
            return math.inf
        if self.options.backend == "fcl":
            return self._fcl.clearance(q, {i for i, _ in pairs})
        idx = pin.computeDistances(self.robot.model, self.robot.data, gm, gd, self.robot.full_configuration(q))
        return float(gd.distanceResults[idx].min_distance)

    def check_motion(self, q0: np.ndarray, q1: np.ndarray, resolution: float) -> bool:
        """True when the straight joint-space segment q0 → q1, sampled every ``resolution``
        (joint-space Euclidean step) including both ends, is collision-free."""
        q0, q1 = np.asarray(q0, float), np.asarray(q1, float)
        n = max(1, math.ceil(float(np.linalg.norm(q1 - q0)) / resolution))
        return all(not self.in_collision(q0 + (q1 - q0) * (k / n)) for k in range(n + 1))

    def first_invalid_segment(self, path: np.ndarray, resolution: float) -> int | None:
        """Index ``i`` of the first segment path[i] → path[i+1] that collides, or ``None``.

        A single-waypoint path is checked as a point (index 0 when it collides).
        """
        path = np.asarray(path, dtype=float)
        if len(path) == 1:
            return 0 if self.in_collision(path[0]) else None
        for i in range(len(path) - 1):
            if not self.check_motion(path[i], path[i + 1], resolution):
                return i
        return None


@functools.lru_cache(maxsize=4096)
def _bisection_order(n: int) -> tuple[int, ...]:
    """1..n in DiscreteMotionValidator order: n first, then midpoints of the open intervals."""
    out = [n]
    queue = [(1, n - 1)]
    head = 0
    while head < len(queue):
        lo, hi = queue[head]
        head += 1
        if lo > hi:
            continue
        mid = (lo + hi) // 2
        out.append(mid)
        queue.append((lo, mid - 1))
        queue.append((mid + 1, hi))
    return tuple(out)


class _FclBackend:
    """python-fcl implementation of the same pair set (see the module docstring)."""

    def __init__(self, checker: CollisionChecker) -> None:
        import fcl

        self._fcl = fcl
        self.c = checker
        robot = checker.robot
        self.model, self.data = robot.model, robot.model.createData()
        self.gm = robot.collision_model
        self.gd = self.gm.createData()
        self.robot_objs = [fcl.CollisionObject(_to_fcl(g)) for g in self.gm.geometryObjects]
        self.obst_objs = []
        for ob, m in checker._obstacles_root:
            o = fcl.CollisionObject(_obstacle_to_fcl(ob, checker.options.padding), fcl.Transform(m[:3, :3], m[:3, 3]))
            self.obst_objs.append(o)
        n = checker.n_robot_geoms
        self.scene_pairs = [(self.robot_objs[i], self.obst_objs[j - n], i) for i, j in checker.scene_pairs]
        self.self_pairs = [(self.robot_objs[i], self.robot_objs[j], i) for i, j in checker.self_pairs]
        self.req = fcl.CollisionRequest()
        self.dreq = fcl.DistanceRequest()
        self.moving = sorted({i for i, _ in checker.scene_pairs} | {k for p in checker.self_pairs for k in p})

    def _place(self, q: np.ndarray) -> None:
        pin.updateGeometryPlacements(
            self.model, self.data, self.gm, self.gd, self.c.robot.full_configuration(q)
        )
        fcl = self._fcl
        for i in self.moving:
            m = self.gd.oMg[i]
            self.robot_objs[i].setTransform(fcl.Transform(m.rotation, m.translation))

    def in_collision(self, q: np.ndarray) -> bool:
        self._place(q)
        collide = self._fcl.collide
        for a, b, _ in self.scene_pairs:
            if collide(a, b, self.req, self._fcl.CollisionResult()):
                return True
        for a, b, _ in self.self_pairs:
            if collide(a, b, self.req, self._fcl.CollisionResult()):
                return True
        return False

    def clearance(self, q: np.ndarray, robot_geoms: set[int] | None = None) -> float:
        self._place(q)
        best = math.inf
        for a, b, i in self.scene_pairs:
            if robot_geoms is not None and i not in robot_geoms:
                continue
            d = self._fcl.distance(a, b, self.dreq, self._fcl.DistanceResult())
            best = min(best, d)
        return best


def _mesh_to_fcl(path: str, scale: np.ndarray) -> object:
    import fcl
    import trimesh

    mesh: Any = trimesh.load(path, force="mesh")
    verts = np.asarray(mesh.vertices, dtype=np.float64) * np.asarray(scale, dtype=np.float64)
    tris = np.asarray(mesh.faces, dtype=np.int64)
    bvh = fcl.BVHModel()
    bvh.beginModel(len(verts), len(tris))
    bvh.addSubModel(verts, tris)
    bvh.endModel()
    return bvh


def _to_fcl(gobj: pin.GeometryObject) -> object:
    import fcl

    g = gobj.geometry
    if isinstance(g, coal.Box):
        return fcl.Box(*(2.0 * np.asarray(g.halfSide)))
    if isinstance(g, coal.Sphere):
        return fcl.Sphere(g.radius)
    if isinstance(g, coal.Cylinder):
        return fcl.Cylinder(g.radius, 2.0 * g.halfLength)
    if isinstance(g, coal.Capsule):
        return fcl.Capsule(g.radius, 2.0 * g.halfLength)
    if isinstance(g, coal.Cone):
        return fcl.Cone(g.radius, 2.0 * g.halfLength)
    if gobj.meshPath and Path(gobj.meshPath).is_file():
        return _mesh_to_fcl(gobj.meshPath, gobj.meshScale)
    raise OptionsError(
        f"geometry {gobj.name!r} ({type(g).__name__}) cannot be converted for the fcl backend; use backend 'coal'"
    )


def _obstacle_to_fcl(ob: Obstacle, pad: float = 0.0) -> object:
    import fcl

    ctor = {"box": fcl.Box, "sphere": fcl.Sphere, "cylinder": fcl.Cylinder}.get(ob.type)
    if ctor is not None:
        return ctor(*_padded_dims(ob, pad))
    return _mesh_to_fcl(str(ob.file), np.asarray(ob.scale))


def _read_srdf_disabled(path: Path) -> set[frozenset[str]]:
    """Link pairs of an SRDF's ``<disable_collisions link1=.. link2=..>`` entries."""
    import xml.etree.ElementTree as ET

    try:
        root = ET.parse(path).getroot()
    except ET.ParseError as exc:
        raise OptionsError(f"SRDF {path} is not valid XML: {exc}") from exc
    out = set()
    for el in root.iter("disable_collisions"):
        a, b = el.get("link1"), el.get("link2")
        if a and b:
            out.add(frozenset((a, b)))
    return out
