"""Map updates that repair the motion memory instead of resetting it.

After :meth:`~ahmp_ompl.scene.Scene.update_map` (or adding/removing a point-cloud map) the world
changed only in some cells. :class:`MapRepair` asks the :class:`~ahmp_ompl.world.World`
for those cells, grows them by the obstacle padding (a verdict depends only on obstacles within
the padding of the robot), and compares them with swept-volume boxes
(:mod:`ahmp_ompl.ahmp.sweep`): roadmap edges and vertices, and cached primitives, whose boxes do
not meet them keep their validity in the new world; the rest is re-checked as after any change
(lazily on candidate paths; a primitive before reuse). Anything that is not a map update
(:meth:`World.changes` gives ``None``) keeps the full reset: when in doubt, re-check.
"""

from __future__ import annotations

import logging
import math
import time
from collections import OrderedDict
from typing import Any

import numpy as np

from ..belief import MapEvidence, Observation, PathFeatures, apply_map_evidence
from ..octomap import ChangeRegion
from ..roadmap.validity import RoadmapValidity
from ..world import World
from .sweep import SWEEP_SLACK, RoadmapSweep, RobotSweep

logger = logging.getLogger(__name__)


#: Distance (m) around a path's swept boxes within which map cells are its surroundings.
MAP_EVIDENCE_RADIUS = 0.15
#: A cell that fewer points than this fell in is weak evidence (sparse or noisy return).
MAP_WEAK_POINTS = 3
#: Change regions kept (pairs of worlds: a clearance may carry from any older world).
REGION_MEMO = 16
#: Robot boxes kept for the configurations whose clearances are carried (as many as the
#: clearance memo holds).
BOX_MEMO = 8192


class MapRepair:
    """The planner's side of local map changes (see the module docstring).

    Args:
        context: the planning context (robot, scene, checker); ``None``: every change is global.
        world: the planner's world tracker.
        name: the planner's name for log lines.
    """

    def __init__(self, context: Any, world: World, name: str = "AHMP") -> None:
        self.context = context
        self.world = world
        self.name = name
        self._sweep: RobotSweep | None = None
        self._roadmap_sweep: RoadmapSweep | None = None
        # change regions between pairs of worlds (clearances carry from several older worlds)
        self._regions: OrderedDict[tuple[int, int], ChangeRegion | None] = OrderedDict()
        # robot boxes at configurations whose clearance was carried (FK once per configuration)
        self._q_boxes: OrderedDict[bytes, tuple[np.ndarray, np.ndarray]] = OrderedDict()
        self._prim_boxes: dict[int, tuple[np.ndarray, np.ndarray, np.ndarray]] = {}
        self._evidence: dict[tuple[int, int], MapEvidence] = {}
        #: counters of the map updates so far: edge slots / vertices seen and re-checked
        #: (``edges``, ``edges_stale``, ``vertices``, ``vertices_stale``), ``primitives_carried``,
        #: ``primitives_rechecked``, and ``carry_seconds`` (the last roadmap carry)
        self.stats: dict[str, float] = {}

    def clear(self) -> None:
        """Forget the boxes (a new roadmap or HMS)."""
        self._roadmap_sweep = None
        self._regions.clear()
        self._q_boxes.clear()
        self._prim_boxes.clear()
        self._evidence.clear()

    def region(self, old: int, new: int) -> ChangeRegion | None:
        """The cells changed from world ``old`` to ``new`` grown by the padding, or ``None``
        when the change is not (only) a map update."""
        if self.context is None or old < 0 or new < old:
            return None
        key = (old, new)
        if key in self._regions:
            self._regions.move_to_end(key)
            return self._regions[key]
        changes = self.world.changes(old, new)
        region = None
        if changes is not None:
            pad = float(self.context.checker.options.padding)
            region = ChangeRegion(changes, inflate=pad + SWEEP_SLACK)
        self._regions[key] = region
        while len(self._regions) > REGION_MEMO:
            self._regions.popitem(last=False)
        return region

    def robot_sweep(self) -> RobotSweep:
        """The robot's box builder for the scene's current robot pose."""
        assert self.context is not None
        key = repr(self.context.scene.robot_pose)
        if self._sweep is None or self._sweep.robot_pose_key != key:
            self.context.checker.sync()
            self._sweep = RobotSweep(self.context.checker)
            self._roadmap_sweep = None
            self._prim_boxes.clear()
            self._q_boxes.clear()
        return self._sweep

    def roadmap_sweep(self, roadmap: Any) -> RoadmapSweep | None:
        """Boxes of ``roadmap``'s vertices and edges (computed once per roadmap)."""
        if self.context is None or roadmap is None:
            return None
        sweep = self.robot_sweep()
        if self._roadmap_sweep is None or not self._roadmap_sweep.matches(roadmap, sweep):
            t0 = time.perf_counter()
            self._roadmap_sweep = RoadmapSweep(sweep, roadmap)
            logger.info(
                "%s: swept boxes of %d vertices and %d edge slots in %.2f s",
                self.name, roadmap.n_vertices, roadmap.indices.size, time.perf_counter() - t0,
            )
        return self._roadmap_sweep

    def carry_validity(self, validity: RoadmapValidity, world: int, roadmap: Any) -> RoadmapValidity | None:
        """``validity`` carried into ``world`` after a map update (only what lies near changed
        cells starts unknown), or ``None`` when the change was not a map update."""
        region = self.region(validity.world, world)
        if region is None:
            return None
        t0 = time.perf_counter()
        rs = self.roadmap_sweep(roadmap)
        if rs is None or rs.n_slots != validity.edge.size or rs.n_vertices != validity.vertex.size:
            return None
        stale_e, stale_v = rs.stale(region)
        out = validity.carried(world, stale_e, stale_v)
        st = self.stats
        st["edges"] = st.get("edges", 0) + stale_e.size
        st["edges_stale"] = st.get("edges_stale", 0) + int(stale_e.sum())
        st["vertices"] = st.get("vertices", 0) + stale_v.size
        st["vertices_stale"] = st.get("vertices_stale", 0) + int(stale_v.sum())
        st["carry_seconds"] = time.perf_counter() - t0
        logger.info(
            "%s: map update: %d of %d edge slots and %d of %d vertices lie near changed cells",
            self.name, int(stale_e.sum()), stale_e.size, int(stale_v.sum()), stale_v.size,
        )
        return out

    def carry_primitive(self, prim: Any, world: int) -> dict[str, Any] | None:
        """The field changes (for :meth:`~ahmp_ompl.hms.HeuristicMotionSpace.update`) that carry
        ``prim`` into ``world`` when only map cells changed since it was validated and none comes
        near its swept boxes; ``None``: re-check it. ``prim`` itself is not changed."""
        region = self.region(int(prim.world_version), world)
        if region is None:
            self._count("primitives_rechecked")
            return None
        lo, hi = self._boxes(prim)
        if region.hits(lo, hi).any():
            self._count("primitives_rechecked")
            return None
        changes: dict[str, Any] = {"world_version": world}
        clear = float(prim.min_clearance)
        if math.isfinite(clear) and region.hits(lo - clear, hi + clear).any():
            changes["min_clearance"] = math.nan  # a changed cell may now be the nearest obstacle
        self._count("primitives_carried")
        return changes

    def clearance_carries(self, old: int, new: int, q: np.ndarray, value: float) -> bool:
        """True when a clearance ``value`` (m; or the cap it was capped at) measured at ``q`` in
        world ``old`` holds in world ``new``: only map cells changed, and none comes within
        ``value`` of the robot's boxes at ``q`` (so no added cell is nearer than the old
        minimum and no removed one was it). Not for contact (``value <= 0``): measure again."""
        if not (math.isfinite(value) and value > 0.0):
            return False
        region = self.region(old, new)
        if region is None:
            return False
        if region.empty:
            return True
        sweep = self.robot_sweep()  # first: a new robot pose forgets the boxes
        key = np.asarray(q, dtype=np.float64).tobytes()
        boxes = self._q_boxes.get(key)
        if boxes is None:
            lo, hi = sweep.boxes(q)
            boxes = (lo[0], hi[0])
            self._q_boxes[key] = boxes
            while len(self._q_boxes) > BOX_MEMO:
                self._q_boxes.popitem(last=False)
        return not bool(region.hits(boxes[0] - value, boxes[1] + value).any())

    def stale_parts(self, prim: Any, world: int) -> tuple[np.ndarray, np.ndarray] | None:
        """(waypoints, segments) of ``prim`` whose swept boxes meet the cells changed since it
        was validated, as bool arrays: only those need re-checking in ``world`` (the others keep
        their verdict, as roadmap edges do); ``None`` when the change was not a map update."""
        region = self.region(int(prim.world_version), world)
        if region is None:
            return None
        lo, hi = self._boxes(prim)
        n = len(prim.waypoints)
        hits = np.asarray(region.hits(lo, hi).reshape(-1, max(self.robot_sweep().n_geoms, 1)).any(axis=1))
        return hits[:n], hits[n:]

    def evidence(self, prim: Any, observation: Observation, features: PathFeatures) -> tuple[Observation, PathFeatures]:
        """``observation`` and ``features`` of ``prim`` with what the scene's point-cloud maps
        say about its surroundings (:func:`~ahmp_ompl.belief.apply_map_evidence`): the share of
        weak cells (fewer than :data:`MAP_WEAK_POINTS` points) within
        :data:`MAP_EVIDENCE_RADIUS` of its swept boxes. Unchanged without maps."""
        if self.context is None:
            return observation, features
        maps = [o.occupancy for o in self.context.scene if o.type == "octree" and o.occupancy is not None]
        if not maps:
            return observation, features
        key = (prim.pid, self.world.version)
        ev = self._evidence.get(key)
        if ev is None:
            lo, hi = self._boxes(prim)
            g = max(self.robot_sweep().n_geoms, 1)  # one box per waypoint / segment: the robot's
            lo, hi = lo.reshape(-1, g, 3).min(axis=1), hi.reshape(-1, g, 3).max(axis=1)
            near = weak = 0
            margin = 0.0
            for occ in maps:
                idx = occ.cells_in_boxes(lo - MAP_EVIDENCE_RADIUS, hi + MAP_EVIDENCE_RADIUS)
                near += idx.size
                weak += int((occ.counts[idx] < MAP_WEAK_POINTS).sum())
                margin = max(margin, float(occ.resolution))
            ev = MapEvidence(weak / near if near else 0.0, margin)
            if len(self._evidence) > 4096:
                self._evidence.clear()
            self._evidence[key] = ev
        return apply_map_evidence(observation, features, ev)

    def _boxes(self, prim: Any) -> tuple[np.ndarray, np.ndarray]:
        sweep = self.robot_sweep()  # first: a new robot pose forgets the boxes
        hit = self._prim_boxes.get(prim.pid)
        if hit is None or hit[0] is not prim.waypoints:
            lo, hi = sweep.path_boxes(prim.waypoints)
            hit = (prim.waypoints, lo, hi)
            self._prim_boxes[prim.pid] = hit
        return hit[1], hit[2]

    def _count(self, key: str) -> None:
        self.stats[key] = self.stats.get(key, 0) + 1


__all__ = ["MapRepair"]
