"""Where the robot can be along a motion: world-frame boxes that contain its swept volume, so that a
map update re-checks only the roadmap edges, vertices and cached primitives near changed cells.

A robot geometry ``g`` at configuration ``q`` lies in the ball of its bounding sphere (centre
``c_g`` in its joint's frame, radius ``rho_g``, as in :class:`~ahmp_ompl.collision.MotionBounds`);
the robot at ``q`` lies in the box of those balls (:meth:`RobotSweep.boxes`); a geometry whose
joints up to the root are all prismatic (a vehicle hull on heave) keeps its orientation, and its
box is the world box of its oriented local box instead (tighter than the ball's). Along a straight
motion ``a -> b`` every intermediate state is within ``|b - a| / 2`` (joint space) of ``a`` or
``b``, and no point of the geometry moves faster than ``L`` (the checker's
:attr:`~ahmp_ompl.collision.CollisionChecker.obstacle_speed_bound`) per unit joint motion, so the
motion lies in ``box(a) U box(b)`` grown by ``L |b - a| / 2`` (:meth:`RobotSweep.motion_boxes`).
A validity verdict of a state or a motion depends only on the obstacles within the padding of
those boxes: if no changed cell (grown by the padding) meets an edge's box, the edge's verdict
in the new map is its verdict in the old one. Only robot geometry that is checked against the
scene counts (root-fixed links are checked once, at the reference configuration).
"""

from __future__ import annotations

from typing import Any

import numpy as np
import pinocchio as pin

#: Extra margin (m) on every box: floating-point slack on the bounds.
SWEEP_SLACK = 1e-4


class RobotSweep:
    """Swept-volume boxes of a robot's checked geometries in a scene's world frame (see the
    module docstring). Boxes are per geometry, shape (N, G, 3): a link near the base does not
    inherit the sweep of the tool.

    Args:
        checker: a :class:`~ahmp_ompl.collision.CollisionChecker` (robot, scene pairs, bounds).
    """

    def __init__(self, checker: Any) -> None:
        robot = checker.robot
        self.robot = robot
        gm = robot.collision_model
        checked = sorted({i for i, _ in checker.scene_pairs}) or [
            i for i, g in enumerate(gm.geometryObjects) if g.parentJoint != 0
        ]
        #: robot geometry indices the boxes are of (those checked against the scene)
        self.geoms = tuple(checked)
        self.n_geoms = len(checked)
        self._joints = np.array([int(gm.geometryObjects[i].parentJoint) for i in checked], dtype=np.int64)
        self._world = np.asarray(checker.scene.robot_pose.matrix(), dtype=float)
        model = robot.model
        ref = model.createData()
        pin.forwardKinematics(model, ref, pin.neutral(model))
        centres, halves = [], []
        for i in checked:
            g = gm.geometryObjects[i]
            geo = g.geometry
            geo.computeLocalAABB()
            centres.append(np.asarray(g.placement.act(np.asarray(geo.aabb_center, dtype=float)), dtype=float))
            if _constant_orientation(model, int(g.parentJoint)):
                # only prismatic joints above it: its local AABB keeps one world orientation,
                # so the world box of that oriented box is tighter than its bounding sphere's
                rot = self._world[:3, :3] @ np.asarray(ref.oMi[int(g.parentJoint)].rotation) @ g.placement.rotation
                half = 0.5 * (np.asarray(geo.aabb_local.max_, dtype=float) - np.asarray(geo.aabb_local.min_, dtype=float))
                halves.append(np.abs(rot) @ half)
            else:
                halves.append(np.full(3, float(geo.aabb_radius)))
        self._centres = np.array(centres).reshape(-1, 3)
        #: per geometry: half extents (m) of its world box around its centre
        self._half = np.array(halves).reshape(-1, 3)
        #: per geometry and planning coordinate: point speed bound (MotionBounds.vector)
        self.rates = np.array([checker._bounds.vector(i) for i in checked]).reshape(len(checked), robot.dof)
        self._data = robot.model.createData()
        self.robot_pose_key = repr(checker.scene.robot_pose)

    def boxes(self, configurations: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """World-frame (lo, hi) corners, (N, G, 3) each, of every checked geometry at each
        configuration."""
        qs = np.atleast_2d(np.asarray(configurations, dtype=float))
        n, g = len(qs), self.n_geoms
        centres = np.zeros((n, g, 3))
        if g:
            model, data, robot = self.robot.model, self._data, self.robot
            uniq = np.unique(self._joints)
            slot = np.searchsorted(uniq, self._joints)
            rot = np.empty((n, len(uniq), 3, 3))
            tr = np.empty((n, len(uniq), 3))
            fk, full, omi = pin.forwardKinematics, robot.full_configuration, data.oMi
            joints = [int(j) for j in uniq]
            for k in range(n):
                fk(model, data, full(qs[k]))
                for u, j in enumerate(joints):
                    m = omi[j]
                    rot[k, u] = m.rotation
                    tr[k, u] = m.translation
            centres = np.einsum("ngij,gj->ngi", rot[:, slot], self._centres) + tr[:, slot]
            centres = centres @ self._world[:3, :3].T + self._world[:3, 3]
        r = self._half[None, :, :] + SWEEP_SLACK
        return centres - r, centres + r

    def motion_boxes(
        self, qa: np.ndarray, qb: np.ndarray, lo_a: np.ndarray, hi_a: np.ndarray, lo_b: np.ndarray, hi_b: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray]:
        """Per-geometry boxes (E, G, 3) of the straight motions ``qa[i] -> qb[i]`` from the
        endpoint boxes: geometry g moves at most ``rates[g] . |dq| / 2`` from the nearer end."""
        dq = np.abs(np.asarray(qb, dtype=float) - np.asarray(qa, dtype=float))
        grow = 0.5 * (dq @ self.rates.T)  # (E, G)
        lo = np.minimum(lo_a, lo_b) - grow[:, :, None]
        hi = np.maximum(hi_a, hi_b) + grow[:, :, None]
        return lo, hi

    def path_boxes(self, waypoints: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Per-geometry boxes of a path's waypoints and segments, stacked ((2N - 1) G, 3)."""
        wp = np.atleast_2d(np.asarray(waypoints, dtype=float))
        lo, hi = self.boxes(wp)
        if len(wp) >= 2:
            slo, shi = self.motion_boxes(wp[:-1], wp[1:], lo[:-1], hi[:-1], lo[1:], hi[1:])
            lo, hi = np.concatenate([lo, slo]), np.concatenate([hi, shi])
        return lo.reshape(-1, 3), hi.reshape(-1, 3)


class RoadmapSweep:
    """Per-geometry boxes of one roadmap's vertices and (undirected) edges, computed once.

    Args:
        sweep: the robot's :class:`RobotSweep`.
        roadmap: a :class:`~ahmp_ompl.roadmap.Roadmap` (CSR edges, both directions).
    """

    def __init__(self, sweep: RobotSweep, roadmap: Any) -> None:
        self.roadmap_id = id(roadmap)
        self.n_vertices = int(roadmap.n_vertices)
        self.robot_pose_key = sweep.robot_pose_key
        v = np.asarray(roadmap.vertices, dtype=float)
        vlo, vhi = sweep.boxes(v)
        indptr = np.asarray(roadmap.indptr)
        src = np.repeat(np.arange(len(indptr) - 1), np.diff(indptr))
        dst = np.asarray(roadmap.indices, dtype=np.int64)
        self.n_slots = int(dst.size)
        a, b = np.minimum(src, dst), np.maximum(src, dst)
        pairs, self._slot_edge = np.unique(a * max(self.n_vertices, 1) + b, return_inverse=True)
        ua, ub = pairs // max(self.n_vertices, 1), pairs % max(self.n_vertices, 1)
        elo, ehi = sweep.motion_boxes(v[ua], v[ub], vlo[ua], vhi[ua], vlo[ub], vhi[ub])
        # float32 boxes rounded outwards (memory: E x G x 6 values); slack covers the rounding
        self._vlo, self._vhi = _down(vlo), _up(vhi)
        self._elo, self._ehi = _down(elo), _up(ehi)

    def stale(self, region: Any) -> tuple[np.ndarray, np.ndarray]:
        """(edge slots, vertices) whose boxes meet ``region`` (a ChangeRegion), as bool arrays."""
        v = _any_hits(region, self._vlo, self._vhi)
        e = _any_hits(region, self._elo, self._ehi)
        return e[self._slot_edge], v

    def matches(self, roadmap: Any, sweep: RobotSweep) -> bool:
        """True when these boxes belong to ``roadmap`` and the robot's current world pose."""
        return (
            id(roadmap) == self.roadmap_id
            and int(roadmap.n_vertices) == self.n_vertices
            and int(roadmap.indices.size) == self.n_slots
            and sweep.robot_pose_key == self.robot_pose_key
        )


def _constant_orientation(model: pin.Model, joint: int) -> bool:
    """True when every joint from the root down to ``joint`` is prismatic (or the root): the
    joint frame's world orientation does not depend on the configuration."""
    while joint > 0:
        name = model.joints[joint].shortname()
        if not (name.startswith("JointModelP") and not name.startswith("JointModelPlanar")):
            return False
        joint = int(model.parents[joint])
    return True


def _any_hits(region: Any, lo: np.ndarray, hi: np.ndarray) -> np.ndarray:
    """Per row of (N, G, 3) boxes: True when any of its G boxes meets ``region``
    (:meth:`~ahmp_ompl.octomap.ChangeRegion.hits`; compiled, stopping at the first hit)."""
    n = lo.shape[0]
    out = np.zeros(n, dtype=bool)
    grid = getattr(region, "_grid", None)
    if grid is None or n == 0 or lo.shape[1] == 0:
        return out
    from ._sweep_kernels import any_box_hits  # noqa: PLC0415 - deferred: imports numba

    any_box_hits(lo, hi, np.asarray(region.origin, dtype=np.float64), float(region.step),
                 np.asarray(region._shape, dtype=np.int64), grid, out)
    return out


def _down(x: np.ndarray) -> np.ndarray:
    return np.nextafter(x.astype(np.float32), np.float32(-np.inf))


def _up(x: np.ndarray) -> np.ndarray:
    return np.nextafter(x.astype(np.float32), np.float32(np.inf))


__all__ = ["RoadmapSweep", "RobotSweep"]
