"""The planner's side of the experience store: what AHMP loads, what it writes and when.

:class:`PlannerStore` wraps one :class:`~ahmp_ompl.store.ExperienceStore` for one planner. It
loads the roadmap (partial ones with the state to resume their growth), the Heuristic Motion
Space and the Bayesian network, says whether they were saved for the current scene, and writes
the changes a query made (the primitives it touched or dropped, the network after an outcome,
the outcome log) in one transaction. New primitives get their ids from SQLite at once, so
several processes planning with one store never hand out the same id; after each flush the
planner takes in what other processes committed (:meth:`PlannerStore.pull`).
"""

from __future__ import annotations

import logging
import math
from dataclasses import dataclass
from importlib.metadata import PackageNotFoundError, version
from pathlib import Path
from typing import Any

import numpy as np
from ompl import base as ob

from ..belief import BayesianNetwork
from ..errors import InputError, OptionsError, StoreDamagedError, StoreError
from ..hms import HeuristicMotionSpace, Primitive
from ..roadmap import Roadmap, RoadmapBuilder, RoadmapOptions
from ..roadmap.graph import csr_is_symmetric
from ..store import FORMAT_VERSION, ExperienceStore, Fingerprint

logger = logging.getLogger(__name__)

#: World tag of a primitive that was never validated in this process (loaded for another scene,
#: or added by another process): it is re-checked before its first use.
NEVER_VALIDATED = -1
#: Roadmap meta key: the roadmap's edge symmetry was checked when it was written (a load skips
#: the check; stores written before the flag existed are checked at load).
SYMMETRIC_CHECKED = "symmetric_checked"


@dataclass(frozen=True)
class Loaded:
    """What a store held when it was opened.

    Attributes:
        roadmap: the stored roadmap, or ``None``.
        roadmap_meta: its metadata (max_samples, seed, ...).
        hms: the stored motion space, or ``None``.
        belief: the stored network, or ``None``.
        same_scene: the store was last saved for the current scene (its motions and roadmap
            edges were validated in this world); ``False`` also when unknown.
    """

    roadmap: Roadmap | None
    roadmap_meta: dict[str, Any]
    hms: HeuristicMotionSpace | None
    belief: BayesianNetwork | None
    same_scene: bool


class PlannerStore:
    """One planner's experience store file.

    Args:
        path: the store file.
        fingerprint: the planning problem's fingerprint (checked against the file's).
        scene_fingerprint: the current scene's fingerprint (``None`` without a scene).
    """

    def __init__(self, path: str | Path, fingerprint: Fingerprint, scene_fingerprint: str | None) -> None:
        self.path = Path(path)
        self.scene_fingerprint = scene_fingerprint
        self._store = ExperienceStore(self.path, fingerprint)
        self._removed: set[int] = set()
        self._outcomes: list[dict[str, Any]] = []

    def load(self) -> Loaded:
        """Read the roadmap, the HMS and the network."""
        roadmap: Roadmap | None = None
        meta: dict[str, Any] = {}
        stored = self._store.load_roadmap()
        if stored is not None:
            arrays, meta = stored
            try:  # symmetry checked when this package wrote it (the flag); the blobs by their CRC-32
                roadmap = Roadmap.from_arrays(arrays, symmetric_checked=bool(meta.get(SYMMETRIC_CHECKED)),
                                              copy=False)
            except InputError as exc:
                raise StoreDamagedError(
                    f"experience store {self.path} is damaged: {exc}; delete it and rebuild it with "
                    f"`ahmp roadmap build --store {self.path}`"
                ) from exc
        state = self._store.load_hms()
        hms = HeuristicMotionSpace.from_state(state) if state is not None else None
        bn = self._store.load_belief()
        belief = BayesianNetwork.from_dict(bn) if bn is not None else None
        saved_scene = self._store.get_meta("scene_fingerprint")
        same = saved_scene is None or saved_scene == self.scene_fingerprint
        if not same:
            logger.info("store %s was saved for another scene; its motions will be re-validated", self.path)
        return Loaded(roadmap, dict(meta), hms, belief, same)

    @property
    def has_roadmap(self) -> bool:
        """True when the file holds a roadmap."""
        return self._store.has_roadmap()

    # ------------------------------------------------------------------ changes of one query
    def dropped(self, pid: int) -> None:
        """Primitive ``pid`` was removed from the HMS."""
        self._removed.add(pid)

    def outcome(self, prim: Primitive, record: dict[str, Any]) -> None:
        """An execution outcome of ``prim`` (counted with :meth:`HeuristicMotionSpace.record_outcome`,
        which marks it dirty) to append to the log."""
        self._outcomes.append(record)

    # ------------------------------------------------------------------ writing
    def save_roadmap(self, roadmap: Roadmap, meta: dict[str, Any]) -> None:
        """Store the roadmap, complete or partial (and the scene it is valid for)."""
        with self._store.transaction():
            self._store.save_roadmap(*_roadmap_record(roadmap, meta))
            self._save_scene()

    def roadmap_stored_complete(self) -> bool:
        """True when the file holds a complete roadmap."""
        meta = self._store.roadmap_meta()
        return meta is not None and bool(meta.get("complete", True))

    def add_primitive(self, record: dict[str, Any], dim: int, alpha: float) -> int:
        """Insert a new primitive now and return the id SQLite gave it."""
        return self._store.add_primitive(record, dim, alpha)

    def pull(self, hms: HeuristicMotionSpace, belief: BayesianNetwork) -> BayesianNetwork:
        """Take what other processes committed into ``hms`` (their new primitives are kept as
        never validated in this process's world) and return the network to use (the stored one
        when another process changed it). Costs one PRAGMA when nothing changed."""
        pull = self._store.pull_hms()
        if pull is None:
            return belief
        added = hms.merge(pull.new, counters=pull.counters, weights=pull.weights, removed=pull.removed,
                          world_version=NEVER_VALIDATED)
        if added:
            logger.debug("store %s: %d primitives from other processes", self.path, added)
        stored = self._store.load_belief()
        return BayesianNetwork.from_dict(stored) if stored is not None else belief

    def flush(self, hms: HeuristicMotionSpace, belief: BayesianNetwork, *, save_belief: bool = False) -> None:
        """Write the primitives changed (:meth:`HeuristicMotionSpace.dirty`) or dropped since the
        last flush, the pending outcomes and (``save_belief``) the network, in one transaction."""
        changed = hms.dirty()
        if changed or self._removed or save_belief or self._outcomes:
            self._write(hms, belief, changed=changed, save_belief=save_belief)

    def save_all(self, roadmap: Roadmap | None, meta: dict[str, Any], hms: HeuristicMotionSpace,
                 belief: BayesianNetwork) -> None:
        """Write everything now (the roadmap too unless the file holds a complete one)."""
        stored = self.roadmap_stored_complete()
        self._write(hms, belief, changed=None, save_belief=True, roadmap=None if stored else roadmap, meta=meta)

    def _write(
        self, hms: HeuristicMotionSpace, belief: BayesianNetwork, *, changed: set[int] | None, save_belief: bool,
        roadmap: Roadmap | None = None, meta: dict[str, Any] | None = None,
    ) -> None:
        """One transaction: the roadmap (if given), the primitives (``changed``; ``None``: all),
        the dropped ones, the network (``save_belief``), the pending outcomes and the scene."""
        with self._store.transaction():
            if roadmap is not None:
                self._store.save_roadmap(*_roadmap_record(roadmap, meta or {}))
            self._store.save_hms(hms.to_state(), changed=changed, removed=set(self._removed))
            if save_belief:
                self._store.save_belief(belief.to_dict())
            if self._outcomes:
                self._store.append_outcomes(self._outcomes)
            self._save_scene()
        hms.mark_clean(changed)  # only after the transaction: a failed write keeps them dirty
        self._removed.clear()
        self._outcomes = []

    def _save_scene(self) -> None:
        if self.scene_fingerprint is not None:
            self._store.set_meta("scene_fingerprint", self.scene_fingerprint)

    def close(self) -> None:
        """Close the file (call :meth:`save_all` or :meth:`flush` first)."""
        self._store.close()


def _package_version() -> str:
    try:
        return version("ahmp_ompl")
    except PackageNotFoundError:  # a source tree on sys.path without an install
        return "0+unknown"


def _roadmap_record(roadmap: Roadmap, meta: dict[str, Any]) -> tuple[dict[str, np.ndarray], dict[str, Any]]:
    """The arrays and metadata of ``roadmap`` to store, its edge symmetry checked now (once, at
    write time; the flag :data:`SYMMETRIC_CHECKED` lets a load skip the check: 0.1-0.4 s at 100k).

    Raises:
        StoreError: the roadmap's edges are not stored both ways with one weight (a build bug).
    """
    if not csr_is_symmetric(roadmap.indptr, roadmap.indices, roadmap.weights):
        raise StoreError(f"refusing to store a roadmap whose edges are not symmetric ({roadmap!r}): "
                         "every edge must be stored both ways with one weight")
    return roadmap.to_arrays(), {**meta, SYMMETRIC_CHECKED: True}


def problem_fingerprint(si: ob.SpaceInformation, context: Any | None) -> Fingerprint:
    """The store fingerprint of a planning problem: robot hash, planning joints, bounds and the
    motion-check step its roadmap edges are validated at (the certified step with a context)."""
    space = si.getStateSpace()
    dim = int(si.getStateDimension())
    bounds = space.getBounds() if hasattr(space, "getBounds") else None
    lower = tuple(float(bounds.low[i]) for i in range(dim)) if bounds is not None else ()
    upper = tuple(float(bounds.high[i]) for i in range(dim)) if bounds is not None else ()
    if context is not None:
        names = tuple(context.robot.joint_names)
        robot_hash = context.robot.urdf_hash
        resolution = float(context.motion_step)
    else:
        names = tuple(f"q{i}" for i in range(dim))
        robot_hash = None
        resolution = float(si.getStateValidityCheckingResolution())
    return Fingerprint(FORMAT_VERSION, _package_version(), robot_hash, names, lower, upper, resolution)


def scene_fingerprint(context: Any | None) -> str | None:
    """What the stored motions were validated against: the scene and both safety margins."""
    if context is None:
        return None
    opts = context.checker.options
    return f"{context.scene.fingerprint()}:padding={opts.padding:g}:self_padding={opts.self_padding:g}"


def resume_builder(
    si: ob.SpaceInformation, options: RoadmapOptions, roadmap: Roadmap, meta: dict[str, Any], store: Path
) -> RoadmapBuilder | None:
    """A builder that continues a stored roadmap's growth (a partial one towards
    ``max_samples``, a complete one past it when a query needs more), or ``None``."""
    resume = meta.get("resume")
    if resume is None:
        return None
    try:
        builder = RoadmapBuilder.resume(si, options, roadmap, resume)
    except (OptionsError, InputError) as exc:
        logger.info("store %s: roadmap growth cannot be resumed (%s)", store, exc)
        return None
    if not roadmap.complete:
        logger.info("store %s: partial roadmap of %d of %s milestones; the next solve resumes it",
                    store, roadmap.n_vertices, meta.get("max_samples"))
    return builder


def outcome_record(prim: Primitive, success: bool, obs: Any, tracking_error: float | None) -> dict[str, Any]:
    """The outcome-log record of one execution of ``prim``."""
    return {
        "primitive_id": prim.pid,
        "success": bool(success),
        "current_speed": obs.current_speed,
        "visibility": obs.visibility,
        "station_keeping_error": obs.station_keeping_error,
        "tracking_error": tracking_error,
        "length": prim.length,
        "min_clearance": prim.min_clearance if math.isfinite(prim.min_clearance) else None,
    }


__all__ = [
    "FORMAT_VERSION", "NEVER_VALIDATED", "Loaded", "PlannerStore", "outcome_record", "problem_fingerprint",
    "resume_builder", "scene_fingerprint",
]
