"""The python-fcl side of :class:`~ahmp_ompl.collision.CollisionChecker`: the same pairs and
margins as the coal backend, narrow phase by python-fcl.

Two implementations of one contract (``in_collision(q, base=None)``, ``clearance(q, geoms)``):

* :class:`FclBroadphase` (what the ``fcl`` backend uses). One compiled call
  (:func:`ahmp_ompl.collision._fcl_kernels.fk_broadphase_many`) computes the joint placements (1-DOF
  revolute, continuous and prismatic joints; pinocchio's forward kinematics for any other
  robot), places every robot geometry, boxes it (its local AABB carried by its placement: an oriented box) and
  tests every checked pair: robot-obstacle pairs (obstacle boxes are built once per scene
  version) and the allowed self pairs go on to the narrow phase only when neither their
  root-frame AABBs nor a separating axis of their oriented boxes keep them the pair's margin
  apart. An octree obstacle adds a third filter: the grid of its occupied cells grown by the
  padding, so a link inside the map's bounding box but away from its cells is not tested. Only
  the fcl objects of the candidate pairs get their transforms. Motion checks send their states
  through the kernel by chunks (:meth:`FclBroadphase.first_colliding`). Every candidate is first tested
  for collision (the first hit ends the check); the margin tests follow, octrees last: a robot
  geometry grown by the margin (:func:`grown_shape`, which contains every point within the
  margin of it) that misses the other object is far enough (one collision test), and only
  otherwise does fcl's distance decide (it costs milliseconds against an octree).
  ``clearance`` visits the pairs in increasing order of their AABB distance (a lower bound of the
  exact one) and stops when the bound reaches the best distance found.
* :class:`FclPairLoop`: the previous implementation, kept as the reference the tests and the
  benchmark compare against: every robot object placed, then ``fcl.collide`` (and
  ``fcl.distance`` where a margin applies) on every pair in a Python loop.

fcl's own broad phase (``fcl.DynamicAABBTreeCollisionManager``, the only manager python-fcl
binds) is not used: it needs every robot object placed before it can answer (placing is most of
an fcl check's cost from Python), its AABB test cannot grow boxes by a margin, and its Python
callbacks are not told which obstacle or self pair they were given. A lower bound on a
manager-based check (objects placed, robot manager against obstacle manager, no self pairs, no
margins) is measured by ``scripts/bench_collision.py`` next to this broad phase (docs/benchmarks.md).

Margins (the same as the coal backend, see :mod:`ahmp_ompl.collision`): primitive obstacles are
inflated by the padding (a plain collision test); mesh and octree obstacles keep the padding by
a distance test (collision, or exact distance < padding); checked self pairs keep the self
padding the same way.
"""

from __future__ import annotations

import functools
import math
from collections.abc import Sequence
from pathlib import Path
from typing import Any, Protocol

import coal
import numpy as np
import pinocchio as pin

from ..errors import OptionsError
from ..robot import RobotModel
from ..scene import Obstacle

#: Slack (m) added to every broad-phase test so that floating-point rounding of the AABBs can
#: only send more pairs to the narrow phase, never fewer.
AABB_SLACK = 1e-9

#: Configurations per compiled broad-phase call in motion checks: a colliding motion usually
#: fails on one of its first states (OMPL's order: the end state, then midpoints), so larger
#: chunks would place states that are never needed.
MOTION_CHUNK = 8

#: Octree obstacles: the occupancy grid of the broad phase uses blocks of this many map cells
#: per side (1: the cells themselves; fcl's octree distance costs milliseconds, so the tightest
#: filter pays)...
OCTREE_BLOCK_CELLS = 1
#: ... and never more than this many blocks (the block grows for very large maps).
OCTREE_MAX_BLOCKS = 8_000_000


def padded_dims(ob: Obstacle, pad: float) -> tuple[float, ...]:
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


def is_octree(ob: Obstacle) -> bool:
    """True for a point-cloud (octree) obstacle: its padding is a security margin (coal) or a
    distance test (fcl), not an inflated shape."""
    return ob.type == "octree"


def needs_distance_margin(ob: Obstacle) -> bool:
    """True for obstacles whose padding is a distance test (meshes, octrees), not an inflation."""
    return ob.type == "mesh" or is_octree(ob)


class Margins(Protocol):
    """The margins of :class:`~ahmp_ompl.collision.CollisionOptions`."""

    @property
    def padding(self) -> float: ...

    @property
    def self_padding(self) -> float: ...


class CheckerView(Protocol):
    """What the fcl backends read from a :class:`~ahmp_ompl.collision.CollisionChecker`."""

    robot: RobotModel
    n_robot_geoms: int
    scene_pairs: list[tuple[int, int]]
    self_pairs: list[tuple[int, int]]

    @property
    def options(self) -> Margins: ...

    @property
    def obstacles_root(self) -> Sequence[tuple[Obstacle, np.ndarray]]: ...

    @property
    def _obstacles_root(self) -> Sequence[tuple[Obstacle, np.ndarray]]: ...  # as just built


# ---------------------------------------------------------------------------- shapes
@functools.lru_cache(maxsize=8)
def fcl_octree(occupancy: Any) -> object:
    """One ``fcl.OcTree`` per map (maps are immutable; checkers of one map share it)."""
    return occupancy.fcl_octree()


def _mesh_vertices(path: str, scale: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    import trimesh

    mesh: Any = trimesh.load(path, force="mesh")
    verts = np.asarray(mesh.vertices, dtype=np.float64) * np.asarray(scale, dtype=np.float64)
    return verts, np.asarray(mesh.faces, dtype=np.int64)


def _bvh(verts: np.ndarray, tris: np.ndarray) -> object:
    import fcl

    bvh = fcl.BVHModel()
    bvh.beginModel(len(verts), len(tris))
    bvh.addSubModel(verts, tris)
    bvh.endModel()
    return bvh


def _box_aabb(half: Sequence[float] | np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    h = np.asarray(half, dtype=float)
    return np.zeros(3), h


def _verts_aabb(verts: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    lo, hi = verts.min(axis=0), verts.max(axis=0)
    return (lo + hi) / 2.0, (hi - lo) / 2.0


def robot_shape(gobj: pin.GeometryObject) -> tuple[object, tuple[np.ndarray, np.ndarray]]:
    """The fcl geometry of a robot collision object and its local AABB (centre, half extents)
    in the geometry frame."""
    import fcl

    g = gobj.geometry
    if isinstance(g, coal.Box):
        half = np.asarray(g.halfSide, dtype=float)
        return fcl.Box(*(2.0 * half)), _box_aabb(half)
    if isinstance(g, coal.Sphere):
        return fcl.Sphere(g.radius), _box_aabb([g.radius] * 3)
    if isinstance(g, coal.Cylinder):
        return fcl.Cylinder(g.radius, 2.0 * g.halfLength), _box_aabb([g.radius, g.radius, g.halfLength])
    if isinstance(g, coal.Capsule):
        return fcl.Capsule(g.radius, 2.0 * g.halfLength), _box_aabb([g.radius, g.radius, g.halfLength + g.radius])
    if isinstance(g, coal.Cone):
        return fcl.Cone(g.radius, 2.0 * g.halfLength), _box_aabb([g.radius, g.radius, g.halfLength])
    if gobj.meshPath and Path(gobj.meshPath).is_file():
        verts, tris = _mesh_vertices(gobj.meshPath, gobj.meshScale)
        return _bvh(verts, tris), _verts_aabb(verts)
    raise OptionsError(
        f"geometry {gobj.name!r} ({type(g).__name__}) cannot be converted for the fcl backend; use backend 'coal'"
    )


def grown_shape(gobj: pin.GeometryObject, pad: float) -> object | None:
    """An fcl primitive containing every point within ``pad`` of robot geometry ``gobj`` (its
    Minkowski sum with a ball of radius ``pad``): box and cylinder grown by ``pad`` on every
    side, sphere and capsule exactly; ``None`` for other shapes. A robot geometry whose grown
    shape does not touch an object is at least ``pad`` from it."""
    import fcl

    g = gobj.geometry
    if isinstance(g, coal.Box):
        return fcl.Box(*(2.0 * np.asarray(g.halfSide, dtype=float) + 2.0 * pad))
    if isinstance(g, coal.Sphere):
        return fcl.Sphere(g.radius + pad)
    if isinstance(g, coal.Cylinder):
        return fcl.Cylinder(g.radius + pad, 2.0 * g.halfLength + 2.0 * pad)
    if isinstance(g, coal.Capsule):
        return fcl.Capsule(g.radius + pad, 2.0 * g.halfLength)
    return None


def obstacle_shape(ob: Obstacle, pad: float) -> tuple[object, tuple[np.ndarray, np.ndarray]]:
    """The fcl geometry of an obstacle (primitives inflated by ``pad``) and its local AABB."""
    import fcl

    if is_octree(ob):
        assert ob.occupancy is not None
        box = ob.occupancy.aabb()
        assert box is not None, "empty maps are left out of the checked obstacles"
        lo, hi = box
        return fcl_octree(ob.occupancy), ((lo + hi) / 2.0, (hi - lo) / 2.0)
    dims = padded_dims(ob, pad) if ob.type in ("box", "sphere", "cylinder") else ()
    if ob.type == "box":
        return fcl.Box(*dims), _box_aabb([d / 2.0 for d in dims])
    if ob.type == "sphere":
        return fcl.Sphere(*dims), _box_aabb([dims[0]] * 3)
    if ob.type == "cylinder":
        return fcl.Cylinder(*dims), _box_aabb([dims[0], dims[0], dims[1] / 2.0])
    verts, tris = _mesh_vertices(str(ob.file), np.asarray(ob.scale))
    return _bvh(verts, tris), _verts_aabb(verts)


def fk_model(model: pin.Model) -> tuple[np.ndarray, ...] | None:
    """Arrays of :func:`ahmp_ompl.collision._fcl_kernels.forward` for ``model`` (q index, q kind, parent,
    kind, axis, joint placement), or ``None`` when a joint is not a 1-DOF revolute, continuous or
    prismatic joint (pinocchio then computes the placements)."""
    nj = model.njoints
    data = model.createData()
    pin.computeJointJacobians(model, data, pin.neutral(model))
    q_index = np.zeros(nj, dtype=np.int64)
    q_kind = np.zeros(nj, dtype=np.int64)
    parent = np.zeros(nj, dtype=np.int64)
    kind = np.zeros(nj, dtype=np.int64)
    axis = np.zeros((nj, 3))
    jplace = np.tile(np.eye(4), (nj, 1, 1))
    for j in range(1, nj):
        if model.nvs[j] != 1 or model.nqs[j] not in (1, 2):
            return None
        jac = np.asarray(pin.getJointJacobian(model, data, j, pin.ReferenceFrame.LOCAL), dtype=float)
        col = jac.reshape(6, model.nv)[:, model.idx_vs[j]]
        v, w = col[:3], col[3:]
        if np.linalg.norm(w) > 0.0 and np.linalg.norm(v) < 1e-12:
            kind[j], axis[j] = 0, w / np.linalg.norm(w)
        elif np.linalg.norm(v) > 0.0 and np.linalg.norm(w) < 1e-12 and model.nqs[j] == 1:
            kind[j], axis[j] = 1, v / np.linalg.norm(v)
        else:
            return None
        q_index[j], q_kind[j] = int(model.idx_qs[j]), int(model.nqs[j]) - 1
        parent[j] = int(model.parents[j])
        jplace[j] = model.jointPlacements[j].homogeneous
    return q_index, q_kind, parent, kind, axis, jplace


def _transform(m: np.ndarray) -> object:
    import fcl

    return fcl.Transform(m[:3, :3], m[:3, 3])


# ---------------------------------------------------------------------------- common set-up
class _FclScene:
    """fcl objects of the robot and of the obstacles, the pair lists and their margins."""

    def __init__(self, checker: CheckerView) -> None:
        import fcl

        self._fcl = fcl
        self.robot = checker.robot
        self.model, self.data = self.robot.model, self.robot.model.createData()
        self.gm = self.robot.collision_model
        shapes = [robot_shape(g) for g in self.gm.geometryObjects]
        self.robot_objs = [fcl.CollisionObject(s) for s, _ in shapes]
        self.robot_aabb = [a for _, a in shapes]
        pad = checker.options.padding
        # made while the checker rebuilds its geometry for the current world: the obstacles just
        # built (``checker.obstacles_root`` would ask the world again and start the rebuild anew)
        placed = list(checker._obstacles_root)
        self.obstacles = [ob for ob, _ in placed]
        self.obst_poses = [np.asarray(m, dtype=float) for _, m in placed]
        oshapes = [obstacle_shape(ob, pad) for ob in self.obstacles]
        self.obst_objs = [
            fcl.CollisionObject(s, _transform(m)) for (s, _), m in zip(oshapes, self.obst_poses, strict=True)
        ]
        self.obst_aabb = [a for _, a in oshapes]
        self.obst_margin = [pad if needs_distance_margin(ob) else 0.0 for ob in self.obstacles]
        n = checker.n_robot_geoms
        self.n_robot = n
        self.scene_pairs = [(i, j - n) for i, j in checker.scene_pairs]  # (robot geom, obstacle index)
        self.self_pairs = list(checker.self_pairs)
        self.self_margin = checker.options.self_padding
        self.req = fcl.CollisionRequest()
        self.dreq = fcl.DistanceRequest()

    def closer_than(self, a: object, b: object, margin: float) -> bool:
        """True when fcl objects ``a`` and ``b`` collide or (margin > 0) are closer than it."""
        fcl = self._fcl
        if fcl.collide(a, b, self.req, fcl.CollisionResult()):
            return True
        return margin > 0.0 and fcl.distance(a, b, self.dreq, fcl.DistanceResult()) < margin

    def distance(self, a: object, b: object) -> float:
        """fcl's distance between two placed objects (negative when they collide)."""
        return float(self._fcl.distance(a, b, self.dreq, self._fcl.DistanceResult()))


# ---------------------------------------------------------------------------- reference loop
class FclPairLoop(_FclScene):
    """The per-pair Python loop (the reference implementation; see the module docstring)."""

    def __init__(self, checker: CheckerView) -> None:
        super().__init__(checker)
        self.gd = self.gm.createData()
        self.moving = sorted({i for i, _ in self.scene_pairs} | {k for p in self.self_pairs for k in p})

    def place(self, q: np.ndarray, base: np.ndarray | None = None) -> None:
        """Set every checked robot object's transform for ``q`` (root displaced by ``base``)."""
        pin.updateGeometryPlacements(self.model, self.data, self.gm, self.gd, self.robot.full_configuration(q))
        fcl = self._fcl
        lift = None if base is None else pin.SE3(base[:3, :3], base[:3, 3])
        for i in self.moving:
            m = self.gd.oMg[i] if lift is None else lift * self.gd.oMg[i]
            self.robot_objs[i].setTransform(fcl.Transform(m.rotation, m.translation))

    def in_collision(self, q: np.ndarray, base: np.ndarray | None = None) -> bool:
        """True when ``q`` (robot root displaced by ``base``) violates any pair's margin."""
        self.place(q, base)
        r, o = self.robot_objs, self.obst_objs
        for i, k in self.scene_pairs:
            if self.closer_than(r[i], o[k], self.obst_margin[k]):
                return True
        return any(self.closer_than(r[i], r[j], self.self_margin) for i, j in self.self_pairs)

    def clearance(self, q: np.ndarray, robot_geoms: set[int] | None = None) -> float:
        """Minimum fcl distance between the robot (or ``robot_geoms``) and the obstacles."""
        self.place(q)
        best = math.inf
        for i, k in self.scene_pairs:
            if robot_geoms is None or i in robot_geoms:
                best = min(best, self.distance(self.robot_objs[i], self.obst_objs[k]))
        return best


# ---------------------------------------------------------------------------- broad phase
class _OctreeBlocks:
    """Occupancy grid of an octree obstacle for the broad phase: the blocks (in the map's frame;
    :data:`OCTREE_BLOCK_CELLS` cells per side) that meet an occupied cell grown by ``pad``, and
    the root-to-map transform."""

    def __init__(self, ob: Obstacle, pose_root: np.ndarray, pad: float) -> None:
        from ._fcl_kernels import grid_near  # numba loads with the first fcl checker, not on import

        self._grid_near = grid_near
        occ = ob.occupancy
        assert occ is not None
        res = float(occ.resolution)
        centres = np.asarray(occ.centers(), dtype=float)
        box = occ.aabb()
        assert box is not None, "empty maps are left out of the checked obstacles"
        lo_all, hi_all = box[0] - pad, box[1] + pad
        extent = hi_all - lo_all
        block = res * OCTREE_BLOCK_CELLS
        while np.prod(np.ceil(extent / block) + 1) > OCTREE_MAX_BLOCKS:
            block *= 2.0
        self.block, self.origin = block, lo_all
        shape = (np.floor(extent / block) + 1).astype(np.int64)
        self.shape = shape
        grid = np.zeros(tuple(shape), dtype=bool)
        lo = np.floor((centres - res / 2.0 - pad - lo_all) / block).astype(np.int64)
        hi = np.floor((centres + res / 2.0 + pad - lo_all) / block).astype(np.int64)
        lo, hi = np.clip(lo, 0, shape - 1), np.clip(hi, 0, shape - 1)
        # a cell grown by the padding spans a few blocks per axis: mark every offset up to the
        # widest span (clamped to each cell's own range)
        span = (hi - lo).max(axis=0) if len(lo) else np.zeros(3, dtype=np.int64)
        for dx in range(int(span[0]) + 1):
            for dy in range(int(span[1]) + 1):
                for dz in range(int(span[2]) + 1):
                    k = np.minimum(lo + np.array([dx, dy, dz]), hi)
                    grid[k[:, 0], k[:, 1], k[:, 2]] = True
        self.grid = grid
        inv = np.linalg.inv(pose_root)
        self.rot, self.pos = np.ascontiguousarray(inv[:3, :3]), np.ascontiguousarray(inv[:3, 3])
        self.origin = np.ascontiguousarray(self.origin, dtype=float)

    def near(self, centre: np.ndarray, half: np.ndarray, margin: float) -> bool:
        """True when the root-frame box (``centre``, ``half``) grown by ``margin`` meets an
        occupied block."""
        return bool(self._grid_near(self.grid, self.origin, self.block, self.rot, self.pos, centre, half,
                              margin + AABB_SLACK))


class FclBroadphase(_FclScene):
    """Compiled box broad phase, then fcl's narrow phase on the candidates (see the module
    docstring)."""

    def __init__(self, checker: CheckerView) -> None:
        from . import _fcl_kernels  # numba loads with the first fcl checker, not on import

        super().__init__(checker)
        self._kernels = _fcl_kernels
        objs = self.gm.geometryObjects
        n, m = self.n_robot, len(self.obstacles)
        # geometry placements = joint placement (of the joints that carry geometry) * offset
        joints = sorted({int(g.parentJoint) for g in objs})
        slot = {j: k for k, j in enumerate(joints)}
        self._geom_slot = np.array([slot[int(g.parentJoint)] for g in objs], dtype=np.int64)
        self._joint_slots = [(slot[j], j) for j in joints if j != 0]
        self._offsets = np.array([g.placement.homogeneous for g in objs], dtype=float)
        self._rc = np.array([c for c, _ in self.robot_aabb], dtype=float).reshape(n, 3)
        self._rh = np.array([h for _, h in self.robot_aabb], dtype=float).reshape(n, 3)
        # static obstacle AABBs in the root frame
        oc = np.zeros((m, 3))
        oh = np.zeros((m, 3))
        for k, ((c, h), pose) in enumerate(zip(self.obst_aabb, self.obst_poses, strict=True)):
            oc[k] = pose[:3, :3] @ c + pose[:3, 3]
            oh[k] = np.abs(pose[:3, :3]) @ h
        self._oc, self._oh = oc, oh
        self._blocks = {
            k: _OctreeBlocks(ob, self.obst_poses[k], self.obst_margin[k])
            for k, ob in enumerate(self.obstacles)
            if is_octree(ob)
        }
        # every checked pair as (a, b) indices into the stacked boxes (robot geoms, then obstacles)
        a = [i for i, _ in self.scene_pairs] + [i for i, _ in self.self_pairs]
        b = [n + k for _, k in self.scene_pairs] + [j for _, j in self.self_pairs]
        self._pa = np.array(a, dtype=np.int64)
        self._pb = np.array(b, dtype=np.int64)
        self._pmargin = np.array(
            [self.obst_margin[k] for _, k in self.scene_pairs] + [self.self_margin] * len(self.self_pairs), dtype=float
        )
        self._n_scene = len(self.scene_pairs)
        self._grow = self._pmargin + AABB_SLACK
        self._pair_obj = [(self.robot_objs[i], self.obst_objs[k]) for i, k in self.scene_pairs] + [
            (self.robot_objs[i], self.robot_objs[j]) for i, j in self.self_pairs
        ]
        self._pair_octree = [k if k in self._blocks else -1 for _, k in self.scene_pairs] + [-1] * len(
            self.self_pairs
        )
        self._scene_geoms = np.array([i for i, _ in self.scene_pairs], dtype=np.int64)
        self._joint_buf = np.zeros((len(joints), 4, 4))
        if 0 in slot:
            self._joint_buf[slot[0]] = np.eye(4)  # the root frame itself
        self._identity = np.eye(4)
        # kernel outputs: placements, boxes (robot rows rewritten per check, obstacle rows
        # static), candidate pair ids
        self._g = np.zeros((n, 4, 4))
        self._c = np.concatenate((np.zeros((n, 3)), oc))
        self._h = np.concatenate((np.zeros((n, 3)), oh))
        self._rot = np.zeros((n + m, 3, 3))  # oriented boxes: axes (robot rows per check) ...
        for k, pose in enumerate(self.obst_poses):
            self._rot[n + k] = pose[:3, :3]
        self._half = np.concatenate((self._rh, np.array([h for _, h in self.obst_aabb], dtype=float).reshape(m, 3)))
        self._cand = np.zeros(len(a), dtype=np.int64)
        # compiled forward kinematics when every joint allows it (one call per configuration)
        self._fk = fk_model(self.model)
        self._fk_joints = np.zeros((self.model.njoints, 4, 4))
        self._geom_joint = np.array([int(g.parentJoint) for g in objs], dtype=np.int64)
        self._count1 = np.zeros(1, dtype=np.int64)
        # margin pairs: a robot geometry grown by the margin that misses the other object is at
        # least the margin away (one cheap collision test instead of fcl's distance, which costs
        # milliseconds against an octree)
        fcl = self._fcl
        self._grown: dict[float, list[Any]] = {}
        for margin in {float(v) for v in self._pmargin if v > 0.0}:
            shapes = [grown_shape(gobj, margin) for gobj in objs]
            self._grown[margin] = [None if s is None else fcl.CollisionObject(s) for s in shapes]

    # -- placements and boxes
    def _joint_placements(self, q: np.ndarray) -> np.ndarray:
        pin.forwardKinematics(self.model, self.data, self.robot.full_configuration(q))
        buf, omi = self._joint_buf, self.data.oMi
        for k, j in self._joint_slots:
            buf[k] = omi[j].homogeneous
        return buf

    def broadphase(self, q: np.ndarray, base: np.ndarray | None = None) -> int:
        """Place and box every robot geometry at ``q`` (root displaced by ``base``) and collect
        the candidate pairs (see :func:`ahmp_ompl.collision._fcl_kernels.broadphase`); returns their
        number (ids in ``self._cand``)."""
        lift = self._identity if base is None else np.ascontiguousarray(base, dtype=float)
        if self._fk is not None:
            qi, qk, par, kind, axis, jpl = self._fk
            self._kernels.fk_broadphase_many(
                self.robot.full_configuration(q)[None], qi, qk, par, kind, axis, jpl, self._fk_joints, self._geom_joint, self._offsets,
                lift, self._rc, self._rh, self._pa, self._pb, self._grow, self._g[None], self._c[None], self._h[None],
                self._rot[None], self._half, self._cand[None], self._count1,
            )
            return int(self._count1[0])
        return int(self._kernels.broadphase(
            self._joint_placements(q), self._geom_slot, self._offsets, lift, self._rc, self._rh, self._pa, self._pb,
            self._grow, self._g, self._c, self._h, self._rot, self._half, self._cand,
        ))

    def placements(self, q: np.ndarray, base: np.ndarray | None = None) -> np.ndarray:
        """(n_geoms, 4, 4) root-frame placements of every robot geometry at ``q`` (displaced by
        ``base``)."""
        self.broadphase(q, base)
        return self._g.copy()

    def _place(self, i: int, g: np.ndarray) -> None:
        obj = self.robot_objs[i]
        obj.setRotation(g[i, :3, :3])
        obj.setTranslation(g[i, :3, 3])

    # -- queries
    def in_collision(self, q: np.ndarray, base: np.ndarray | None = None) -> bool:
        """True when ``q`` (robot root displaced by ``base``) violates any pair's margin."""
        count = self.broadphase(q, base)
        return bool(count) and self._narrow(self._cand[:count], self._g, self._c, self._h)

    def first_colliding(self, qs: np.ndarray) -> int | None:
        """Index of the first of the configurations ``qs`` (in the given order) that violates a
        margin, ``None`` when all are free. Configurations go through the box kernel by chunks of
        :data:`MOTION_CHUNK` (one compiled call per chunk)."""
        qs = np.asarray(qs, dtype=float)
        model, data, full = self.model, self.data, self.robot.full_configuration
        for start in range(0, len(qs), MOTION_CHUNK):
            chunk = qs[start : start + MOTION_CHUNK]
            k_n = len(chunk)
            g = np.empty((k_n, self.n_robot, 4, 4))
            c = np.repeat(self._c[None], k_n, axis=0)
            h = np.repeat(self._h[None], k_n, axis=0)
            rot = np.repeat(self._rot[None], k_n, axis=0)
            cand = np.empty((k_n, len(self._pa)), dtype=np.int64)
            counts = np.empty(k_n, dtype=np.int64)
            if self._fk is not None:
                fulls = np.array([full(q) for q in chunk])
                qi, qk, par, kind, axis, jpl = self._fk
                self._kernels.fk_broadphase_many(
                    fulls, qi, qk, par, kind, axis, jpl, self._fk_joints, self._geom_joint, self._offsets,
                    self._identity, self._rc, self._rh, self._pa, self._pb, self._grow, g, c, h, rot, self._half,
                    cand, counts,
                )
            else:
                joints = np.repeat(self._joint_buf[None], k_n, axis=0)
                for k in range(k_n):
                    pin.forwardKinematics(model, data, full(chunk[k]))
                    omi = data.oMi
                    for slot, j in self._joint_slots:
                        joints[k, slot] = omi[j].homogeneous
                self._kernels.broadphase_many(
                    joints, self._geom_slot, self._offsets, self._identity, self._rc, self._rh, self._pa, self._pb,
                    self._grow, g, c, h, rot, self._half, cand, counts,
                )
            for k in range(k_n):
                if counts[k] and self._narrow(cand[k, : counts[k]], g[k], c[k], h[k]):
                    return start + k
        return None

    def _narrow(self, cand: np.ndarray, g: np.ndarray, c: np.ndarray, h: np.ndarray) -> bool:
        """The narrow phase of the candidate pairs ``cand`` at placements ``g`` (boxes ``c``,
        ``h``): collision tests first, then the margin tests."""
        placed: set[int] = set()
        pa, pb, n_scene = self._pa, self._pb, self._n_scene
        fcl, req = self._fcl, self.req
        margins: list[tuple[int, int]] = []
        # first pass: plain collision tests (cheap, and most colliding states end here); the
        # margin tests of the pairs that do not collide come after
        for p in cand.tolist():
            k = self._pair_octree[p]
            i = int(pa[p])
            if k >= 0 and not self._blocks[k].near(c[i], h[i], self._pmargin[p]):
                continue
            if i not in placed:
                self._place(i, g)
                placed.add(i)
            if p >= n_scene:
                j = int(pb[p])
                if j not in placed:
                    self._place(j, g)
                    placed.add(j)
            a, b = self._pair_obj[p]
            if fcl.collide(a, b, req, fcl.CollisionResult()):
                return True
            if self._pmargin[p] > 0.0:
                margins.append((p, i))
        margins.sort(key=lambda m: self._pair_octree[m[0]] >= 0)  # octree distances cost most: last
        return any(self._within_margin(p, i, g) for p, i in margins)

    def _within_margin(self, p: int, i: int, g: np.ndarray) -> bool:
        """Pair ``p`` (robot geometry ``i`` first, both placed, not colliding) is closer than its
        margin."""
        fcl = self._fcl
        a, b = self._pair_obj[p]
        margin = float(self._pmargin[p])
        grown = self._grown[margin][i]
        if grown is not None:
            grown.setRotation(g[i, :3, :3])
            grown.setTranslation(g[i, :3, 3])
            if not fcl.collide(grown, b, self.req, fcl.CollisionResult()):
                return False
        return fcl.distance(a, b, self.dreq, fcl.DistanceResult()) < margin

    def clearance(self, q: np.ndarray, robot_geoms: set[int] | None = None) -> float:
        """Minimum fcl distance between the robot (or ``robot_geoms``) and the obstacles: the
        pairs in increasing order of their AABB distance, which bounds the exact one from below."""
        if not self._n_scene:
            return math.inf
        self.broadphase(q)
        g, c, h = self._g, self._c, self._h
        pa, pb = self._pa[: self._n_scene], self._pb[: self._n_scene]
        gap = np.maximum(np.abs(c[pa] - c[pb]) - h[pa] - h[pb], 0.0)
        lower = np.sqrt(np.einsum("pi,pi->p", gap, gap))
        if robot_geoms is not None:
            keep = np.isin(self._scene_geoms, np.fromiter(robot_geoms, dtype=np.int64))
            lower = np.where(keep, lower, np.inf)
        best = math.inf
        placed: set[int] = set()
        for p in np.argsort(lower, kind="stable").tolist():
            if not lower[p] < best:  # also stops at the excluded pairs (inf)
                break
            i = int(pa[p])
            if i not in placed:
                self._place(i, g)
                placed.add(i)
            best = min(best, self.distance(*self._pair_obj[p]))
        return best
