"""A compiled, conservative free-space certificate: bounding volumes that prove a configuration
collision-free without the exact narrow phase, for the states of roadmap edges.

Built from the robot model (the kinematic tree of pinocchio's model and the collision
primitives of its geometry model, any URDF) and from the checker's scene pairs, self pairs and
margins, never from constants of one robot:

* robot geometry: boxes are kept as oriented boxes; cylinders, capsules and spheres are covered
  by chains of spheres (each at most :data:`SPHERE_OVERSHOOT` outside the primitive); any other
  shape by the oriented box of its local AABB. Every geometry also has a bounding sphere, the
  coarse test that clears most pairs;
* obstacles, inflated by the padding exactly as the checker inflates them: boxes (half extents
  + padding) and spheres (radius + padding) as they are, cylinders by the box around the padded
  cylinder. Shapes it does not model (meshes, octrees, anything new) switch the certificate off
  for the scene (:meth:`FreeSpaceCertificate.build` returns ``None``): the exact check decides.

Guarantee. Every volume contains its shape, and every distance used is a lower bound: sphere
to sphere and sphere to box are exact for the volumes, box to box is the largest separation of
the 15 separating-axis-test axes (unit vectors). A state is *certified* when every scene pair's
bound exceeds :data:`CERTIFY_TOLERANCE` (the inflated obstacle and the real robot geometry are
apart, so the checker's padded test says free) and every self pair's bound exceeds
``self_padding`` + the tolerance. Certified implies free by the exact checker with its margins;
the converse is not claimed, and an uncertified state goes to the exact checker. So a roadmap
built with the certificate is the roadmap built without it, state for state.

Clearing states without evaluating them. With L_p the kinematic speed bound of pair p
(:class:`~ahmp_ompl.collision.MotionBounds`: no point moves faster than L_p per unit joint
motion, relative to the world for scene pairs, relative to each other for self pairs), a pair
whose bound exceeds its need by m stays apart within joint distance m / L_p; the state's
certified radius is the smallest of those, and the states of a motion inside it are certified
without computing them. Along a motion each pair is tracked on its own, the coverage of an
evaluated state counts on both sides of it, the endpoints' margins are computed once per
milestone (:class:`VertexMargins`) and translating links are cleared by swept boxes: see
:mod:`ahmp_ompl.collision._motion_kernels`.
"""

from __future__ import annotations

import logging
import math
import weakref
from collections.abc import Sequence
from typing import Any

import coal
import numpy as np

from ..errors import OptionsError, UnknownNameError
from ..world import WorldCached
from . import _fk_kernels as fk
from . import _motion_kernels as mk
from .cert_model import CertificateModel
from .checker import CollisionChecker, _joint_motions

logger = logging.getLogger(__name__)

#: A pair's distance bound must exceed its margin by this (m) to certify: far above the
#: narrow phase's round-off (~1e-9 m), far below any margin that matters.
CERTIFY_TOLERANCE = 1e-5
#: Largest distance (m) by which a covering sphere of a cylinder, capsule or sphere reaches
#: outside the primitive (the cover's looseness; smaller means more spheres).
SPHERE_OVERSHOOT = 0.001
#: Along a motion, a pair's distance bound is refined (bounding sphere -> capsule / box -> sphere
#: cover) until it certifies this many further states, or cannot be refined further.
HORIZON_STEPS = 32
#: When a state of a motion is evaluated, the pairs whose coverage ends within this many states
#: are refreshed too (aligns the pairs, so fewer states are evaluated; each refresh is a pair
#: evaluation). 2 blocks of 1,000 UVMS milestones: 8 -> 116k states / 529k pair evaluations,
#: 2 -> 116k / 438k, 1 -> 117k / 423k, 0 -> 118k / 407k.
REFRESH_AHEAD = 1
#: Distance (m) and sine of angle under which a primitive counts as lying on a joint axis (its
#: rotation about that axis then leaves the primitive unchanged).
SYMMETRY_TOLERANCE = 1e-9


def _sphere_chain(radius: float, half_length: float, capsule: bool) -> tuple[np.ndarray, np.ndarray]:
    """Centres (along z) and radii of spheres covering a z-aligned cylinder (or capsule) of
    ``radius`` and ``half_length`` centred at the origin."""
    if capsule:  # a capsule is the union of radius-r spheres on its segment: cover that segment
        seg = math.sqrt((radius + SPHERE_OVERSHOOT) ** 2 - radius**2)
        n = max(1, math.ceil(half_length / seg))
        zs = np.linspace(-half_length, half_length, n + 1)
        spacing = 2.0 * half_length / n
        r = math.sqrt(radius**2 + (spacing / 2.0) ** 2)
        return np.stack([np.zeros_like(zs), np.zeros_like(zs), zs], axis=1), np.full(len(zs), r)
    seg = math.sqrt((radius + SPHERE_OVERSHOOT) ** 2 - radius**2)  # half-height of one slice
    n = max(1, math.ceil(half_length / seg))
    half = half_length / n
    mids = -half_length + half * (2 * np.arange(n) + 1)
    r = math.sqrt(radius**2 + half**2)
    return np.stack([np.zeros(n), np.zeros(n), mids], axis=1), np.full(n, r)


def _robot_volume(geo: Any) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """(offset of the volume's frame in the geometry frame, half extents of the oriented box
    around the shape, covering sphere centres, radii) of one coal geometry."""
    zero = np.zeros(3)
    none = np.zeros((0, 3)), np.zeros(0)
    if isinstance(geo, coal.Box):
        return (zero, np.asarray(geo.halfSide, dtype=float), *none)
    if isinstance(geo, coal.Sphere):
        r = float(geo.radius)
        return zero, np.full(3, r), np.zeros((1, 3)), np.array([r])
    if isinstance(geo, (coal.Cylinder, coal.Capsule)):
        r, h = float(geo.radius), float(geo.halfLength)
        capsule = isinstance(geo, coal.Capsule)
        c, radii = _sphere_chain(r, h, capsule)
        return zero, np.array([r, r, h + r if capsule else h]), c, radii
    geo.computeLocalAABB()
    lo, hi = np.asarray(geo.aabb_local.min_, dtype=float), np.asarray(geo.aabb_local.max_, dtype=float)
    return ((lo + hi) / 2.0, (hi - lo) / 2.0, *none)


def _obstacle_volume(ob: Any, pad: float) -> tuple[int, np.ndarray, float] | None:
    """(kind, half extents, radius) of an inflated primitive obstacle; ``None`` when the
    certificate does not model its type."""
    if ob.type == "box":
        return fk.V_BOX, np.asarray(ob.size, dtype=float) / 2.0 + pad, 0.0
    if ob.type == "sphere":
        return fk.V_SPHERES, np.zeros(3), float(ob.radius) + pad
    if ob.type == "cylinder":
        r = float(ob.radius) + pad
        return fk.V_BOX, np.array([r, r, float(ob.length) / 2.0 + pad]), 0.0
    return None


def _symmetric_about(gobj: Any, point: np.ndarray, direction: np.ndarray) -> bool:
    """True when geometry ``gobj`` (placement in its joint frame) is unchanged as a set by any
    rotation about the line through ``point`` along ``direction`` (joint frame): a cylinder or
    capsule on that line, or a sphere centred on it."""
    geo = gobj.geometry
    centre = np.asarray(gobj.placement.translation, dtype=float)
    u = direction / np.linalg.norm(direction)
    off = centre - point
    on_line = float(np.linalg.norm(off - np.dot(off, u) * u)) < SYMMETRY_TOLERANCE
    if isinstance(geo, coal.Sphere):
        return on_line
    if isinstance(geo, (coal.Cylinder, coal.Capsule)):
        z = np.asarray(gobj.placement.rotation, dtype=float)[:, 2]
        return on_line and float(np.linalg.norm(np.cross(z, u))) < SYMMETRY_TOLERANCE
    return False


def _speed_vectors(checker: CollisionChecker) -> tuple[np.ndarray, np.ndarray]:
    """Per planning coordinate speed bounds of every scene pair and self pair: the
    pre-Cauchy-Schwarz form of :class:`MotionBounds` (a motion with unit direction u moves a
    pair's points at most ``sum_k r_k |u_k| <= ||r||``), without the joints whose rotation
    leaves the pair's distance unchanged: a joint turning a geometry that is symmetric about
    the joint's own axis, or turning one geometry about an axis fixed in the frame of the other
    (the joint's parent is the other's joint) on which that other is symmetric."""
    bounds, robot = checker._bounds, checker.robot
    model, objs = robot.model, robot.collision_model.geometryObjects
    motions = _joint_motions(model)

    def sym_own(g: int) -> set[int]:
        j = int(objs[g].parentJoint)
        if j == 0 or j not in motions or np.linalg.norm(motions[j][1]) == 0.0:
            return set()
        return {j} if _symmetric_about(objs[g], np.zeros(3), motions[j][1]) else set()

    def sym_child(g: int, chain: list[int]) -> set[int]:
        out = set()
        jg = int(objs[g].parentJoint)
        for j in chain:
            if j != 0 and int(model.parents[j]) == jg and j in motions and np.linalg.norm(motions[j][1]) > 0.0:
                placement = model.jointPlacements[j]
                axis = np.asarray(placement.rotation, dtype=float) @ motions[j][1]
                if _symmetric_about(objs[g], np.asarray(placement.translation, dtype=float), axis):
                    out.add(j)
        return out

    def scene_row(g: int) -> np.ndarray:
        return np.asarray(bounds.vector(g, frozenset(sym_own(g))), dtype=float)

    def self_row(g: int, h: int) -> np.ndarray:
        cg, ch = bounds.ancestors(bounds._joint_of(g)), bounds.ancestors(bounds._joint_of(h))
        common = frozenset(cg) & frozenset(ch)
        ex_g = common | sym_own(g) | sym_child(h, [j for j in cg if j not in common])
        ex_h = common | sym_own(h) | sym_child(g, [j for j in ch if j not in common])
        return np.asarray(bounds.vector(g, frozenset(ex_g)) + bounds.vector(h, frozenset(ex_h)), dtype=float)

    # the rows depend on the robot only (its geometry and joints, in ``bounds``): kept across the
    # scene versions, so a scene change rebuilds the certificate without them (~0.1 s on the UVMS)
    memo = _SPEED_ROWS.setdefault(bounds, {})
    for i, _ in checker.scene_pairs:
        if ("scene", i) not in memo:
            memo[("scene", i)] = scene_row(i)
    for g, h in checker.self_pairs:
        if ("self", g, h) not in memo:
            memo[("self", g, h)] = self_row(g, h)
    dof = robot.dof
    sp = np.array([memo[("scene", i)] for i, _ in checker.scene_pairs], dtype=float).reshape(-1, dof)
    pp = np.array([memo[("self", g, h)] for g, h in checker.self_pairs], dtype=float).reshape(-1, dof)
    return sp, pp


#: Speed-bound rows of :func:`_speed_vectors` per robot geometry (scene pairs) and self pair,
#: for each :class:`~ahmp_ompl.collision.checker.MotionBounds` (one per checker's robot).
_SPEED_ROWS: weakref.WeakKeyDictionary[Any, dict[tuple[Any, ...], np.ndarray]] = weakref.WeakKeyDictionary()


class FreeSpaceCertificate:
    """The certificate of one :class:`~ahmp_ompl.collision.CollisionChecker` in one scene
    version (see the module docstring). Build it with :meth:`build`."""

    def __init__(self, checker: CollisionChecker, model: CertificateModel, scene_version: int) -> None:
        self.checker = checker
        self._m = model
        self.scene_version = scene_version
        self._world = checker.scene.world
        n_joints = model.src.shape[0]
        n_geoms = model.g_joint.shape[0]
        n_spheres = model.s_geom.shape[0]
        self._sizes = (n_joints, n_geoms, max(n_spheres, 1))
        self._scratch = self._new_scratch()
        # largest speed of each pair along any unit joint direction (Cauchy-Schwarz on sp_r, pp_r)
        self._speed_norms = np.concatenate([np.linalg.norm(model.sp_r, axis=1), np.linalg.norm(model.pp_r, axis=1)])

    def _new_scratch(self) -> tuple[np.ndarray, ...]:
        """Work arrays of the kernels (one set per concurrent call: the kernels release the GIL)."""
        nj, ng, ns = self._sizes
        return (np.zeros(nj), np.zeros((nj, 3, 3)), np.zeros((nj, 3)), np.zeros((ng, 3, 3)), np.zeros((ng, 3)),
                np.zeros((ng, 3)), np.zeros((ns, 3)))

    @classmethod
    def build(cls, checker: CollisionChecker) -> FreeSpaceCertificate | None:
        """The certificate of ``checker``'s robot, scene and margins, or ``None`` (logged) when
        the robot has a joint that is not a 1-DOF revolute or prismatic joint or the scene has
        an obstacle type the certificate does not model."""
        checker.sync()
        robot, opts = checker.robot, checker.options
        model = robot.model
        motions = _joint_motions(model)
        nj = model.njoints
        parent = np.zeros(nj, dtype=np.int64)
        kind = np.zeros(nj, dtype=np.int64)
        axis = np.zeros((nj, 3))
        jrot = np.tile(np.eye(3), (nj, 1, 1))
        jpos = np.zeros((nj, 3))
        src = np.full(nj, -1, dtype=np.int64)
        mult = np.zeros(nj)
        off = np.zeros(nj)
        template = robot._q_template
        for j in range(1, nj):
            if j not in motions:
                logger.info("free-space certificate off: joint %s is not a 1-DOF joint", model.names[j])
                return None
            v, w = motions[j]
            nv_, nw = float(np.linalg.norm(v)), float(np.linalg.norm(w))
            if nw > 0.0 and nv_ < 1e-12:
                kind[j], axis[j] = fk.J_REVOLUTE, w / nw
            elif nv_ > 0.0 and nw < 1e-12:
                kind[j], axis[j] = fk.J_PRISMATIC, v / nv_
            else:
                logger.info("free-space certificate off: joint %s is neither revolute nor prismatic", model.names[j])
                return None
            parent[j] = int(model.parents[j])
            placement = model.jointPlacements[j]
            jrot[j], jpos[j] = np.asarray(placement.rotation), np.asarray(placement.translation)
            iq, nq = int(model.idx_qs[j]), int(model.nqs[j])
            off[j] = float(template[iq]) if nq == 1 else math.atan2(float(template[iq + 1]), float(template[iq]))
        for k, name in enumerate(robot.joint_names):
            j = int(model.getJointId(name))
            src[j], mult[j], off[j] = k, 1.0, 0.0
        for (idx_q, _nq), midx, m_mult, m_off, _ in robot._mimics:
            if midx is not None:
                j = robot._joint_id_from_q(idx_q)
                src[j], mult[j], off[j] = midx, float(m_mult), float(m_off)
        geoms = robot.collision_model.geometryObjects
        ng = len(geoms)
        g_joint = np.zeros(ng, dtype=np.int64)
        g_rot = np.zeros((ng, 3, 3))
        g_pos = np.zeros((ng, 3))
        g_centre = np.zeros((ng, 3))
        g_rad = np.zeros(ng)
        g_kind = np.zeros(ng, dtype=np.int64)
        g_half = np.zeros((ng, 3))
        s_lo = np.zeros(ng, dtype=np.int64)
        s_hi = np.zeros(ng, dtype=np.int64)
        s_geom: list[int] = []
        s_local: list[np.ndarray] = []
        s_rad: list[float] = []
        cap = np.zeros((ng, 3))
        for g, gobj in enumerate(geoms):
            geo = gobj.geometry
            if isinstance(geo, (coal.Cylinder, coal.Capsule)):
                cap[g] = (float(geo.radius), float(geo.halfLength), 1.0)
            elif isinstance(geo, coal.Sphere):
                cap[g] = (float(geo.radius), 0.0, 1.0)
            offset, half, centres, radii = _robot_volume(gobj.geometry)
            pl = gobj.placement
            rot = np.asarray(pl.rotation, dtype=float)
            g_joint[g], g_kind[g], g_half[g] = int(gobj.parentJoint), fk.V_BOX, half
            g_rot[g], g_pos[g] = rot, np.asarray(pl.translation, dtype=float) + rot @ offset
            g_rad[g] = float(np.linalg.norm(half))
            if len(radii):
                g_rad[g] = min(g_rad[g], float(np.max(np.linalg.norm(centres, axis=1) + radii)))
            s_lo[g] = len(s_geom)
            for c, r in zip(centres, radii, strict=True):
                s_geom.append(g)
                s_local.append(c)
                s_rad.append(float(r))
            s_hi[g] = len(s_geom)
        # geometries that only translate: every joint between them and the root is prismatic
        g_trans = np.zeros(ng, dtype=np.int64)
        for g in range(ng):
            j = int(g_joint[g])
            while j != 0 and kind[j] == fk.J_PRISMATIC:
                j = int(parent[j])
            g_trans[g] = int(j == 0)
        obstacles = checker._obstacles_root
        no = len(obstacles)
        o_kind = np.zeros(no, dtype=np.int64)
        o_rot = np.zeros((no, 3, 3))
        o_pos = np.zeros((no, 3))
        o_half = np.zeros((no, 3))
        o_rad = np.zeros(no)
        for k, (ob, mat) in enumerate(obstacles):
            vol = _obstacle_volume(ob, opts.padding)
            if vol is None:
                logger.info("free-space certificate off: obstacle %r is a %s (not modelled)", ob.name, ob.type)
                return None
            o_kind[k], o_half[k], o_rad[k] = vol
            o_rot[k], o_pos[k] = mat[:3, :3], mat[:3, 3]
        bounds = checker._bounds
        n = checker.n_robot_geoms
        sp = checker.scene_pairs
        sp_g = np.array([i for i, _ in sp], dtype=np.int64)
        sp_o = np.array([j - n for _, j in sp], dtype=np.int64)
        sp_l = np.array([bounds.geometry_bound(i) for i, _ in sp], dtype=float)
        pp = checker.self_pairs
        pp_g = np.array([i for i, _ in pp], dtype=np.int64)
        pp_h = np.array([j for _, j in pp], dtype=np.int64)
        pp_l = np.array([bounds.pair_bound(i, j) for i, j in pp], dtype=float)
        # per planning coordinate: the pre-Cauchy-Schwarz form of the speed bounds (a motion with
        # unit direction u moves the pair's points at most sum_k r_k |u_k| <= ||r||)
        sp_r, pp_r = _speed_vectors(checker)
        margins = np.array([CERTIFY_TOLERANCE, float(opts.self_padding) if pp else 0.0, HORIZON_STEPS,
                            REFRESH_AHEAD, mk.JUMP_FRACTION, mk.JUMP_AHEAD, mk.SKIP_FRACTION], dtype=float)
        model = CertificateModel(
            src=src, mult=mult, off=off, parent=parent, kind=kind, axis=axis, jrot=jrot, jpos=jpos,
            g_joint=g_joint, g_rot=g_rot, g_pos=g_pos, g_centre=g_centre, g_rad=g_rad, g_kind=g_kind, g_half=g_half,
            s_geom=np.array(s_geom, dtype=np.int64), s_local=np.array(s_local, dtype=float).reshape(-1, 3),
            s_rad=np.array(s_rad, dtype=float), s_lo=s_lo, s_hi=s_hi,
            o_kind=o_kind, o_rot=o_rot, o_pos=o_pos, o_half=o_half, o_rad=o_rad,
            sp_g=sp_g, sp_o=sp_o, sp_l=sp_l, pp_g=pp_g, pp_h=pp_h, pp_l=pp_l,
            margins=margins, cap=cap, sp_r=sp_r, pp_r=pp_r, g_trans=g_trans,
        ).contiguous()
        logger.debug("free-space certificate: %d geometries (%d spheres), %d obstacles, %d + %d pairs",
                     ng, len(s_geom), no, len(sp), len(pp))
        return cls(checker, model, checker.scene.version)

    @property
    def current(self) -> bool:
        """True while the checker's scene has not changed since the certificate was built."""
        world = self.checker.scene.world
        return world is self._world and self.scene_version == world.version

    def radius(self, q: np.ndarray) -> float:
        """Certified radius (joint-space distance) around planning configuration ``q``; -1 when
        ``q`` is not certified."""
        return float(fk.state_radius(np.ascontiguousarray(q, dtype=float), self._m, self._scratch))

    def certified(self, qs: np.ndarray) -> np.ndarray:
        """Boolean mask of the configurations (rows of ``qs``) certified free."""
        arr = np.ascontiguousarray(np.atleast_2d(qs), dtype=float)
        out = np.zeros(len(arr), dtype=np.bool_)
        fk.states_certified(arr, self._m, self._new_scratch(), out)
        return out

    def joint_placements(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Root-frame rotations (njoints, 3, 3) and translations (njoints, 3) of every joint at
        planning configuration ``q`` by the compiled forward kinematics (tested against
        pinocchio)."""
        m, s = self._m, self._scratch
        vals, orot, opos = s[0], s[1], s[2]
        src, mult, off = m.src, m.mult, m.off
        qa = np.asarray(q, dtype=float)
        for j in range(len(src)):
            vals[j] = off[j] if src[j] < 0 else off[j] + mult[j] * qa[src[j]]
        fk.forward(vals, m.parent, m.kind, m.axis, m.jrot, m.jpos, orot, opos)
        return orot.copy(), opos.copy()

    def motions(self, verts: np.ndarray, ea: np.ndarray, eb: np.ndarray, counts: np.ndarray,
                ends: VertexMargins | None = None) -> tuple[np.ndarray, np.ndarray, np.ndarray, int]:
        """The states of motions ``verts[ea] -> verts[eb]`` (``counts`` states each, k = 1..n,
        as :meth:`CollisionChecker.segment_free` checks them) that the certificate cannot clear:
        ``(starts, ks, n_uncertified, evaluated)``, motion e's uncertified k in
        ``ks[starts[e]:starts[e] + n_uncertified[e]]`` (ascending). ``evaluated`` counts the
        states the kernel evaluated plus the endpoints whose margins were computed for this call.

        ``ends``: the pair margins of ``verts`` as they are needed (:class:`VertexMargins`; one
        per roadmap, shared by its blocks: each milestone is an endpoint of ~2 k motions).
        Without it they are computed for this call's endpoints."""
        counts = np.ascontiguousarray(counts, dtype=np.int64)
        verts = np.ascontiguousarray(verts, dtype=float)
        ea = np.ascontiguousarray(ea, dtype=np.int64)
        eb = np.ascontiguousarray(eb, dtype=np.int64)
        starts = np.zeros(len(counts), dtype=np.int64)
        if len(counts) > 1:
            np.cumsum(counts[:-1], out=starts[1:])
        ks = np.zeros(int(counts.sum()), dtype=np.int64)
        n_unc = np.zeros(len(counts), dtype=np.int64)
        if ends is not None and ends.values.shape[0] != len(verts):
            raise OptionsError(f"endpoint margins of {ends.values.shape[0]} vertices given for {len(verts)} vertices")
        if ends is None:
            d = np.linalg.norm(verts[eb] - verts[ea], axis=1) if len(ea) else np.zeros(0)
            ends = VertexMargins(self, verts, float(np.max(d / counts)) if len(ea) else 0.0)
        fresh = ends.ensure(np.concatenate([ea, eb]))
        evaluated = mk.motions_uncertified(verts, ea, eb, counts, ends.values, ea, eb, self._m, self._new_scratch(),
                                           starts, ks, n_unc, np.zeros(len(self._speed_norms), dtype=np.int64))
        return starts, ks, n_unc, int(evaluated) + fresh

    def margins(self, qs: np.ndarray, want: np.ndarray | None = None) -> np.ndarray:
        """Pair margins (rows of ``qs`` x pairs, scene pairs then self pairs): each pair's distance
        lower bound at the configuration minus what the checker needs (m), refined until it
        exceeds ``want`` (per pair; default: fully refined); <= 0 means the pair is not
        certified there."""
        arr = np.ascontiguousarray(np.atleast_2d(qs), dtype=float)
        n_pairs = self._m.sp_g.shape[0] + self._m.pp_g.shape[0]
        w = np.full(n_pairs, np.inf) if want is None else np.ascontiguousarray(want, dtype=float)
        out = np.zeros((len(arr), n_pairs))
        mk.state_margins(arr, w, self._m, self._new_scratch(), out)
        return out


    def scene_pair_mask(self, links: Sequence[str] | None = None) -> np.ndarray:
        """Boolean mask of the certificate's scene pairs (the checker's ``scene_pairs``, in order)
        whose robot geometry belongs to one of ``links`` (all pairs when ``None``): the pairs
        :meth:`CollisionChecker.clearance` measures with those ``links``."""
        if links is None:
            return np.ones(self._m.sp_g.shape[0], dtype=np.bool_)
        key = frozenset(links)
        return np.array([self.checker._link_of(int(g)) in key for g in self._m.sp_g], dtype=np.bool_)

    def clearance_bound(self, qs: np.ndarray, links: Sequence[str] | None = None,
                        need: float = math.inf) -> np.ndarray:
        """Lower bounds (m) on ``checker.clearance(q, links)`` for the rows ``q`` of ``qs``.

        Relation. ``checker.clearance`` is the smallest distance between a robot geometry of
        ``links`` and an obstacle inflated by the checker's padding (its distance model holds
        the padded shapes), over exactly the pairs of :meth:`scene_pair_mask`. The certificate's
        volumes contain those shapes (robot volumes contain the robot's; an obstacle's volume
        contains the padded obstacle: equal for boxes and spheres, the box around the padded
        cylinder), so for every pair whose volumes are apart their distance bound is at most the
        shapes' distance. Hence, for each row, ``bound <= checker.clearance(q, links)``:
        ``-inf`` when some pair's volumes overlap (no bound), ``inf`` when there is no pair
        (as the clearance). ``need``: refine each pair only until it exceeds this (a smaller
        but still valid bound; ``inf``: fully refined)."""
        arr = np.ascontiguousarray(np.atleast_2d(qs), dtype=float)
        out = np.zeros(len(arr))
        fk.states_clearance_bound(arr, float(need), self.scene_pair_mask(links), self._m, self._new_scratch(), out,
                                  np.zeros((0, 0)))
        return out


class VertexMargins:
    """The pair margins (:meth:`FreeSpaceCertificate.margins`) of the rows of one vertex array,
    computed once per vertex as motions ask for them. Refined as far as a motion's evaluations
    refine them (:data:`HORIZON_STEPS` states of at most ``step``), so their value does not depend
    on which motions asked first: the answers do not depend on the block order or the executor.
    Concurrent use from threads is safe (a row may be computed twice, to the same values)."""

    def __init__(self, cert: FreeSpaceCertificate, verts: np.ndarray, step: float) -> None:
        self.cert = cert
        self.verts = np.ascontiguousarray(verts, dtype=float)
        self.want = cert._speed_norms * float(step) * HORIZON_STEPS
        self.values = np.zeros((len(self.verts), len(self.want)))
        self.done = np.zeros(len(self.verts), dtype=bool)

    def ensure(self, idx: np.ndarray) -> int:
        """Compute the margins of the vertices ``idx`` not computed yet; returns how many were."""
        need = np.unique(idx[~self.done[idx]]) if len(idx) else idx
        if len(need):
            self.values[need] = self.cert.margins(self.verts[need], self.want)
            self.done[need] = True
        return int(len(need))


class ClearanceBound:
    """Decides, without the exact narrow phase, which configurations are at least ``cap`` from
    every obstacle, so that ``checker.clearance(q, links, cap)`` is exactly ``cap`` there
    (:meth:`FreeSpaceCertificate.clearance_bound` of the checker's current scene version, rebuilt
    when the scene changes; never when the certificate does not model the robot or the scene)."""

    def __init__(self, checker: CollisionChecker, links: Sequence[str] | None = None) -> None:
        for link in links or ():
            if link not in checker.robot.link_names:
                raise UnknownNameError("link", link, checker.robot.link_names)
        self.checker = checker
        self.links = None if links is None else tuple(links)
        #: (certificate or None where it does not apply, its scene-pair mask) of the current world
        self._built: WorldCached[tuple[FreeSpaceCertificate | None, np.ndarray | None]] = WorldCached(
            lambda: self.checker.scene.world, self._build)

    def _build(self) -> tuple[FreeSpaceCertificate | None, np.ndarray | None]:
        try:
            cert: FreeSpaceCertificate | None = FreeSpaceCertificate.build(self.checker)
        except Exception:  # a robot or scene it mis-handles: every clearance measured exactly
            logger.exception("free-space certificate failed to build; clearances are measured exactly")
            cert = None
        return cert, None if cert is None else cert.scene_pair_mask(self.links)

    def _current(self) -> tuple[FreeSpaceCertificate | None, np.ndarray | None]:
        self.checker.sync()
        return self._built.get()

    def at_cap(self, qs: np.ndarray, cap: float) -> np.ndarray:
        """Boolean mask of the rows of ``qs`` whose clearance bound is at least ``cap`` +
        :data:`CERTIFY_TOLERANCE` (then ``min(clearance, cap) == cap``: every pair is farther than
        ``cap``, so the checker's collision query with that security margin finds none); all
        False when the certificate does not apply or no pair is measured."""
        return self.bounds(qs, cap)[0]

    def bounds(self, qs: np.ndarray, cap: float) -> tuple[np.ndarray, np.ndarray | None]:
        """(:meth:`at_cap` mask, per-pair lower bounds (rows of ``qs`` x the measured pairs, in the
        order of the checker's distance model for these links) or ``None`` when the certificate
        does not apply): the bounds let :meth:`CollisionChecker.clearance` skip the exact
        distance of pairs that cannot be the nearest."""
        arr = np.ascontiguousarray(np.atleast_2d(qs), dtype=float)
        cert, mask = self._current()
        if cert is None or mask is None or not mask.any() or not len(arr):
            return np.zeros(len(arr), dtype=np.bool_), None
        need = float(cap) + CERTIFY_TOLERANCE
        out = np.zeros(len(arr))
        pairs = np.zeros((len(arr), len(mask)))
        fk.states_clearance_bound(arr, need, mask, cert._m, cert._new_scratch(), out, pairs)
        return out >= need, pairs[:, mask]
