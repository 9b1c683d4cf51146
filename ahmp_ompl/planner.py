"""AHMP: the Adaptive Heuristic Motion Planner as an OMPL planner (``ob.Planner`` subclass).

Buchholz, Carlucho, Grimaldi, Koskinopoulou, Petillot, "Context-Aware Behavior Learning with
Heuristic Motion Memory for Underwater Manipulation", IROS 2025, arXiv:2507.14099.

The paper's Algorithm 1 concatenates ``A*(s -> oNode) || HMS[oNode].path || A*(oNode -> g)``, which
does not chain; we build the consistent version of ``shared/DESIGN.md``. Per query (start s, goal g,
evidence E):

1. the Bayesian network takes the current evidence E (:meth:`AHMP.set_observation`);
2. **exact reuse**: a cached primitive joining s and g (either direction) that is valid for the
   current world and whose P(success | E) clears ``success_floor`` is returned without search;
3. **off-ramp / on-ramp**: the highway node oNode near g and the on-ramp h_s near s on the same
   primitive (:meth:`HeuristicMotionSpace.select_offramp`);
4. path = A*(s -> h_s) || cached segment h_s -> oNode || A*(oNode -> g); if either search fails or
   there is no oNode, full A*(s -> g) on the roadmap;
5. the new path is cached as a primitive (length, energy proxy, execution time, clearance) and the
   highway priors are reinforced;
6. execution outcomes (:meth:`AHMP.record_outcome`) update the network's CPDs.

The roadmap is grown by OMPL's ``og.PRM`` on the problem's ``SpaceInformation`` (first ``solve``,
within its termination condition) and searched with our A* over its exported arrays
(:mod:`ahmp_ompl.roadmap`). The OMPL multi-query seam is kept: ``clearQuery()`` forgets the start
and goal and keeps the roadmap and the HMS; ``clear()`` forgets everything held in memory.

World changes: with a :class:`~ahmp_ompl.space.PlanningContext` the scene's version is polled; on a
plain OMPL problem the validity checker is taken as static (as OMPL's PRM does) and
:meth:`AHMP.invalidate` says the world changed. After a change, roadmap edges and vertices are
re-validated lazily (only those on a candidate path, LazyPRM-style) and primitives are re-checked
before use and dropped if they fail, so every returned path is valid in the current world at the
configured resolution.

Binding notes (OMPL 2.0.1 nanobind wheel): start and goal states are read through
``getPlannerInputStates()`` (``ProblemDefinition.getStartState`` hands out a wrapper that frees the
state it does not own); overriding ``getPlannerData`` in Python crashes when C++ calls it, so the
roadmap export is :meth:`AHMP.export_planner_data`.
"""

from __future__ import annotations

import contextlib
import logging
import math
import time
from collections import OrderedDict
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from ompl import base as ob
from ompl import geometric as og

from .belief import BayesianNetwork, Observation, PathFeatures
from .errors import ConfigurationError, InputError, OptionsError, PlanningError, StoreDamagedError
from .hms import HeuristicMotionSpace, Primitive
from .roadmap import (
    Roadmap,
    RoadmapBuilder,
    RoadmapOptions,
    SearchResult,
    array_to_state,
    astar,
    connect,
    state_to_array,
)

logger = logging.getLogger(__name__)

#: Representative edge length (rad) used when asking the network about one roadmap edge.
EDGE_FEATURE_LENGTH = 0.5
#: Cached start/goal connections (configurations seen recently; starts are usually old goals).
CONNECTION_CACHE_SIZE = 512
#: Waypoints past a ramp corner tried for a straight shortcut at each end of a highway path.
RAMP_SHORTCUT_TRIES = 3
#: Lazy re-validation rounds before a search gives up (each round removes >= 1 invalid edge).
MAX_LAZY_ROUNDS = 200

SOURCE_REUSE, SOURCE_HIGHWAY, SOURCE_SEARCH, SOURCE_DIRECT = "reuse", "highway", "search", "direct"


@dataclass(frozen=True)
class AHMPOptions:
    """Options of the AHMP planner (all validated).

    Attributes:
        max_samples: roadmap milestones grown by OMPL's PRM (paper: 1k / 5k / 10k / 30k).
        k_neighbors: PRM's k (neighbours each milestone tries to join).
        connect_k: nearest roadmap vertices tried when connecting a start or goal.
        tau: off-ramp / on-ramp radius (joint-space distance) around goal and start. 0.5 rad
            keeps highway detours short on the UVMS (at 0.75 and 1.5 the W2 benchmark's highway
            paths reached 1.6x and 2.1x the roadmap optimum; below 0.35 no highway was used).
        lam: lambda, weight of the uncertainty U_u in the off-ramp score exp(-lambda U_u).
        alpha: prior decay per unit path length in the highway prior update.
        success_floor: minimum P(success | E) for exact reuse of a cached primitive.
        goal_tolerance: distance under which a primitive end counts as the query's start/goal.
        seed: seed of the roadmap sampler (same seed, same roadmap); recorded in results.
        store: experience store file (SQLite); ``None`` keeps everything in memory.
        use_hms: reuse cached paths (off: plain A* on the roadmap, the ablation).
        use_belief: let the Bayesian network gate reuse and weight the off-ramp choice.
        cache_paths: cache every new path as a primitive.
        w_distance, w_uncertainty, w_energy, w_time: weights of the composite cost of the
            searches (distance, BN uncertainty x length, energy proxy, execution time); the
            defaults make it path length. An optimization objective set on the problem
            definition replaces them.
        caution_weight: when a cached primitive is refused because P(success | E) is below
            ``success_floor``, the replacement search weighs uncertainty by at least this much, so
            it looks for a safer motion instead of finding the same one again.
        energy_weights: per-joint weights of the energy proxy sum_j c_j |dq_j| (default 1 each).
        velocity_limits: per-joint speeds for the execution-time estimate (default: the robot's
            URDF limits with a context, else 1 each).
        clearance_links: links whose distance to the obstacles is the clearance feature of the
            Bayesian network (default: every link). On the UVMS the arm's links
            (``robot.links_moved_by("axis_e")``): the hull's fixed horizontal gap to an obstacle
            cannot close under the disturbances the planner models (heave and arm joints).
        autosave: write the store after each change.
    """

    max_samples: int = 5000
    k_neighbors: int = 10
    connect_k: int = 10
    tau: float = 0.5
    lam: float = 2.0
    alpha: float = 0.05
    success_floor: float = 0.5
    goal_tolerance: float = 1e-6
    seed: int | None = 0
    store: str | Path | None = None
    use_hms: bool = True
    use_belief: bool = True
    cache_paths: bool = True
    w_distance: float = 1.0
    w_uncertainty: float = 0.0
    w_energy: float = 0.0
    w_time: float = 0.0
    caution_weight: float = 2.0
    energy_weights: tuple[float, ...] | None = None
    velocity_limits: tuple[float, ...] | None = None
    clearance_links: tuple[str, ...] | None = None
    autosave: bool = True

    def __post_init__(self) -> None:
        for name, lo in (("max_samples", 1), ("k_neighbors", 1), ("connect_k", 1)):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, int) or v < lo:
                raise OptionsError(f"AHMPOptions.{name} must be an int >= {lo}, got {v!r}")
        for name in ("tau", "lam", "alpha", "goal_tolerance", "w_distance", "w_uncertainty", "w_energy", "w_time",
                     "caution_weight"):
            v = getattr(self, name)
            if not (isinstance(v, int | float) and math.isfinite(v) and v >= 0):
                raise OptionsError(f"AHMPOptions.{name} must be a finite number >= 0, got {v!r}")
        if self.tau <= 0:
            raise OptionsError(f"AHMPOptions.tau must be > 0, got {self.tau}")
        if not 0.0 <= self.success_floor <= 1.0:
            raise OptionsError(f"AHMPOptions.success_floor must lie in [0, 1], got {self.success_floor}")
        if self.w_distance + self.w_uncertainty + self.w_energy + self.w_time <= 0:
            raise OptionsError("AHMPOptions: at least one cost weight must be > 0")
        if self.seed is not None and (isinstance(self.seed, bool) or not isinstance(self.seed, int) or self.seed < 0):
            raise OptionsError(f"AHMPOptions.seed must be None or an int >= 0, got {self.seed!r}")
        for name in ("energy_weights", "velocity_limits"):
            v = getattr(self, name)
            if v is not None and not all(math.isfinite(x) and x > 0 for x in v):
                raise OptionsError(f"AHMPOptions.{name} must be positive numbers, got {v!r}")

    def roadmap_options(self) -> RoadmapOptions:
        """The roadmap part of these options."""
        return RoadmapOptions(
            max_samples=self.max_samples, k_neighbors=self.k_neighbors, seed=self.seed, connect_k=self.connect_k
        )


@dataclass
class QueryResult:
    """One AHMP query (one leg of a goal sequence).

    Attributes:
        status: ``exact_solution``, ``timeout``, ``invalid_start``, ``invalid_goal``, ``no_path``.
        source: ``reuse`` (exact reuse, no search), ``direct`` (the straight motion is valid:
            optimal for path length, no search), ``highway`` (via a cached primitive) or
            ``search`` (full A* on the roadmap); ``None`` when unsolved.
        path: (N, d) waypoints, start first.
        cost: cost of the path under the search cost (path length by default).
        expansions: A* node expansions spent on this query.
        time_s: wall time of the query.
        primitive_id: the primitive returned (reuse) or created/updated for this path.
        checks: validity checks spent (connections and lazy re-validation).
    """

    status: str
    source: str | None
    path: np.ndarray | None
    cost: float
    expansions: int
    time_s: float
    primitive_id: int | None = None
    checks: int = 0
    details: dict[str, Any] = field(default_factory=dict)

    @property
    def solved(self) -> bool:
        """True for an exact solution."""
        return self.status == "exact_solution" and self.path is not None

    @property
    def length(self) -> float:
        """Joint-space length of the path (``inf`` if none)."""
        if self.path is None:
            return math.inf
        return float(np.linalg.norm(np.diff(self.path, axis=0), axis=1).sum())

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready summary (per-leg record of ``ahmp plan --planner ahmp``)."""
        return {
            "status": self.status,
            "source": self.source,
            "path": None if self.path is None else self.path.tolist(),
            "cost": self.cost if math.isfinite(self.cost) else None,
            "path_length": self.length if self.path is not None else None,
            "expansions": self.expansions,
            "planning_time_s": self.time_s,
            "primitive_id": self.primitive_id,
            **self.details,
        }


class AHMP(ob.Planner):
    """The AHMP planner; a drop-in OMPL planner for ``SimpleSetup`` and ``ompl.tools.Benchmark``.

    Args:
        si: the problem's space information (any real-vector space with a validity checker).
        options: :class:`AHMPOptions` (defaults work on the UVMS).
        context: a :class:`~ahmp_ompl.space.PlanningContext` (robot + scene) giving clearance
            queries, scene versions, velocity limits and the store fingerprint; optional.
        belief: a Bayesian network to start from (default: the stated priors).
        name: planner name reported to OMPL.
    """

    def __init__(
        self,
        si: ob.SpaceInformation,
        options: AHMPOptions | None = None,
        *,
        context: Any | None = None,
        belief: BayesianNetwork | None = None,
        name: str = "AHMP",
    ) -> None:
        super().__init__(si, name)
        self.options = options or AHMPOptions()
        self.context = context
        self._si = si
        self._space = si.getStateSpace()
        self.dim = int(si.getStateDimension())
        self.belief = belief or BayesianNetwork()
        self.observation = Observation()
        self.hms = HeuristicMotionSpace(self.dim, self.options.alpha)
        self.roadmap: Roadmap | None = None
        self.prm: og.PRM | None = None
        self._builder: RoadmapBuilder | None = None
        self.last_result: QueryResult | None = None
        self.history: list[QueryResult] = []
        self._invalidations = 0
        self._ext_version: int | None = None
        self._world = 0
        self._edge_ok: np.ndarray | None = None
        self._vertex_ok: np.ndarray | None = None
        self._validated_world = 0
        self._has_invalid_edges = False
        self._vertex_clearance: np.ndarray | None = None
        self._conn_cache: OrderedDict[tuple[bytes, bool], tuple[int, list[tuple[int, float]]]] = OrderedDict()
        self._start: np.ndarray | None = None
        self._goal: np.ndarray | None = None
        self._store: Any | None = None
        self._dirty: set[int] = set()
        self._removed: set[int] = set()
        self._pending_outcomes: list[dict[str, Any]] = []
        self._cost_key: Any = None
        self._cost: np.ndarray | None = None
        self._cost_scale = 1.0
        self._wu = self.options.w_uncertainty
        self._clearance_memo: dict[bytes, float] = {}
        n = self.dim
        ew = self.options.energy_weights
        if ew is not None and len(ew) != n:
            raise OptionsError(f"AHMPOptions.energy_weights has {len(ew)} values for a {n}-D space")
        self._energy_w = np.asarray(ew if ew is not None else np.ones(n), dtype=float)
        vl = self.options.velocity_limits
        if vl is None and context is not None:
            lim = np.asarray(context.robot.velocity_limits, dtype=float)
            vl = tuple(np.where(np.isfinite(lim) & (lim > 0), lim, 1.0))
        if vl is not None and len(vl) != n:
            raise OptionsError(f"AHMPOptions.velocity_limits has {len(vl)} values for a {n}-D space")
        if self.options.clearance_links is not None and context is not None:
            for link in self.options.clearance_links:
                context.robot.frame_id(link)  # UnknownNameError listing the links
        self._vel = np.asarray(vl if vl is not None else np.ones(n), dtype=float)
        if self.options.store is not None:
            self._open_store()

    # ================================================================== OMPL contract
    def solve(self, ptc: ob.PlannerTerminationCondition) -> ob.PlannerStatus:
        """Plan for the problem definition's start and goal within ``ptc``."""
        try:
            return self._solve(ptc)
        except (ConfigurationError, OptionsError) as exc:
            logger.error("%s: %s", self.getName(), exc)
            return ob.PlannerStatus(ob.PlannerStatus.ABORT)
        except Exception:  # never let a Python error unwind through OMPL's C++ frames
            logger.exception("%s: planning failed", self.getName())
            return ob.PlannerStatus(ob.PlannerStatus.CRASH)

    def _solve(self, ptc: ob.PlannerTerminationCondition) -> ob.PlannerStatus:
        pdef = self.getProblemDefinition()
        pis = self.getPlannerInputStates()
        pis.restart()  # re-read the problem's states on every solve (they may have been replaced)
        self._start = self._goal = None
        st = pis.nextStart()  # OMPL's input states skip invalid starts and goals
        if st is not None:
            self._start = self._to_array(st)
        if self._start is None:
            logger.error("%s: no valid start state", self.getName())
            return ob.PlannerStatus(ob.PlannerStatus.INVALID_START)
        if pdef.getGoal() is None:
            logger.error("%s: the problem has no goal", self.getName())
            return ob.PlannerStatus(ob.PlannerStatus.INVALID_GOAL)
        # states handed out by the input-state sampler are owned by it: copy them at once
        gs = pis.nextGoal(ptc)
        if gs is not None:
            self._goal = self._to_array(gs)
        if self._goal is None:
            if hasattr(pdef.getGoal(), "getState"):  # a GoalState whose state is invalid
                logger.error("%s: the goal state is invalid", self.getName())
                return ob.PlannerStatus(ob.PlannerStatus.INVALID_GOAL)
            logger.error("%s: goal type not supported (it must give a goal state)", self.getName())
            return ob.PlannerStatus(ob.PlannerStatus.UNRECOGNIZED_GOAL_TYPE)
        res = self.query(self._start, self._goal, ptc=ptc, objective=self._objective(pdef))
        self.last_result = res
        if res.status == "invalid_start":
            return ob.PlannerStatus(ob.PlannerStatus.INVALID_START)
        if res.status == "invalid_goal":
            return ob.PlannerStatus(ob.PlannerStatus.INVALID_GOAL)
        if not res.solved or res.path is None:
            return ob.PlannerStatus(ob.PlannerStatus.TIMEOUT)
        path = og.PathGeometric(self._si)
        for q in res.path:
            path.append(self._to_state(q))
        pdef.addSolutionPath(path, False, 0.0, self.getName())
        return ob.PlannerStatus(ob.PlannerStatus.EXACT_SOLUTION)

    def clear(self) -> None:
        """Forget the roadmap, the HMS, the query and the learned network (the store file, if
        any, keeps its content; a new solve re-opens it)."""
        super().clear()
        self.roadmap = None
        self.prm = None
        self._builder = None
        self.hms = HeuristicMotionSpace(self.dim, self.options.alpha)
        self.belief = BayesianNetwork(self.belief.options)
        self._edge_ok = self._vertex_ok = self._vertex_clearance = None
        self._clearance_memo.clear()
        self._conn_cache.clear()
        self._start = self._goal = None
        self._cost_key = self._cost = None
        self._dirty.clear()
        self._removed.clear()
        self.history.clear()
        self.last_result = None
        if self._store is not None:
            self._store.close()
            self._store = None
        if self.options.store is not None:
            self._open_store()

    def clearQuery(self) -> None:  # noqa: N802 - OMPL's name
        """Forget start and goal; keep the roadmap, the HMS and the network.

        OMPL's base ``Planner::clearQuery`` calls ``clear()``, so it is not chained; only the
        planner-input-state bookkeeping is reset.
        """
        self.getPlannerInputStates().clear()
        self._start = self._goal = None

    # ================================================================== public API
    def set_observation(self, observation: Observation) -> None:
        """Current sensor evidence E (current speed, visibility, station-keeping error)."""
        self.observation = observation

    def invalidate(self) -> None:
        """Tell the planner the world changed (plain OMPL problems): cached edges and primitives
        are re-validated before use."""
        self._invalidations += 1

    def ensure_roadmap(self, ptc: Callable[[], bool] | None = None, progress: Callable[[int, int], None] | None = None) -> Roadmap:
        """Grow the roadmap (OMPL PRM growth) unless it is complete or was loaded from the store.

        Growth stopped by ``ptc`` resumes on the next call with the same PRM and sampler, so
        repeated short solves continue the build instead of restarting it; the partial roadmap
        answers queries meanwhile.
        """
        if self.roadmap is not None and self.roadmap.complete:
            return self.roadmap
        if self._builder is None:
            self._builder = RoadmapBuilder(self._si, self.options.roadmap_options())
        t0 = time.perf_counter()
        batched = self.context.batched_motion_validation() if self.context is not None else contextlib.nullcontext()
        with batched:
            roadmap = self._builder.grow(ptc=ptc, progress=progress)
        self._install_roadmap(roadmap, self._builder.prm)
        logger.info(
            "%s: roadmap of %d milestones, %d edges in %.2f s%s",
            self.getName(), roadmap.n_vertices, roadmap.n_edges, time.perf_counter() - t0,
            "" if roadmap.complete else " (stopped early; the next solve continues it)",
        )
        if self._store is not None:
            self._save_roadmap()  # a partial roadmap too: the next process resumes it
        if roadmap.complete:
            self._builder = None
        return roadmap

    def use_roadmap(self, roadmap: Roadmap, prm: og.PRM | None = None) -> None:
        """Adopt an existing roadmap (e.g. one shared with OMPL's PRM in a benchmark, or built by
        another AHMP instance on the same problem); the HMS is kept."""
        if roadmap.dim != self.dim:
            raise OptionsError(f"roadmap has dimension {roadmap.dim}, the problem {self.dim}")
        self._install_roadmap(roadmap, prm)

    def query(
        self,
        start: Sequence[float] | np.ndarray,
        goal: Sequence[float] | np.ndarray,
        *,
        observation: Observation | None = None,
        ptc: Callable[[], bool] | None = None,
        objective: ob.OptimizationObjective | None = None,
    ) -> QueryResult:
        """Answer one query (the algorithm in the module docstring); never raises on a plain
        'no path' — see :attr:`QueryResult.status`."""
        t0 = time.perf_counter()
        obs = observation or self.observation
        s = self._check_config(start, "start")
        g = self._check_config(goal, "goal")
        if not self._valid(s):
            return QueryResult("invalid_start", None, None, math.inf, 0, time.perf_counter() - t0)
        if not self._valid(g):
            return QueryResult("invalid_goal", None, None, math.inf, 0, time.perf_counter() - t0)
        stop = ptc if ptc is not None else (lambda: False)
        if self.roadmap is None or not self.roadmap.complete:
            self.ensure_roadmap(ptc=stop)
        self._sync_world()
        checks0 = self._checks()
        res = self._answer(s, g, obs, stop, objective)
        res.time_s = time.perf_counter() - t0
        res.checks = self._checks() - checks0
        self.history.append(res)
        self._flush()
        logger.debug(
            "%s query: %s via %s, %d expansions, %.2f ms",
            self.getName(), res.status, res.source, res.expansions, res.time_s * 1e3,
        )
        return res

    def plan_sequence(
        self,
        start: Sequence[float] | np.ndarray,
        goals: Sequence[Sequence[float] | np.ndarray],
        *,
        observation: Observation | None = None,
        time_limit: float | None = None,
    ) -> list[QueryResult]:
        """Plan s -> g1 -> g2 -> ... (each leg starts at the previous goal); stops at the first
        leg that fails. ``time_limit`` (s) bounds each leg, roadmap construction included."""
        out: list[QueryResult] = []
        current = np.asarray(start, dtype=float)
        for g in goals:
            deadline = None if time_limit is None else time.perf_counter() + time_limit

            def stop(d: float | None = deadline) -> bool:
                return d is not None and time.perf_counter() >= d

            res = self.query(current, g, observation=observation, ptc=stop)
            out.append(res)
            if not res.solved:
                break
            current = np.asarray(g, dtype=float)
        return out

    def record_outcome(
        self,
        primitive_id: int,
        success: bool,
        *,
        observation: Observation | None = None,
        tracking_error: float | None = None,
    ) -> None:
        """An execution outcome of primitive ``primitive_id`` under ``observation``: updates its
        counters and the network's CPDs (and the store's outcome log)."""
        prim = self.hms.primitives.get(primitive_id)
        if prim is None:
            raise PlanningError(f"no cached primitive with id {primitive_id}")
        obs = observation or self.observation
        self.belief.update(obs, self._features(prim), bool(success), tracking_error=tracking_error)
        if success:
            prim.successes += 1
        else:
            prim.failures += 1
        self._dirty.add(prim.pid)
        self._pending_outcomes.append(
            {
                "primitive_id": prim.pid,
                "success": bool(success),
                "current_speed": obs.current_speed,
                "visibility": obs.visibility,
                "station_keeping_error": obs.station_keeping_error,
                "tracking_error": tracking_error,
                "length": prim.length,
                "min_clearance": prim.min_clearance if math.isfinite(prim.min_clearance) else None,
            }
        )
        self._flush(belief=True)

    def primitive_uncertainty(self, prim: Primitive, observation: Observation | None = None) -> float:
        """U_i = 1 - P(success | E, features of M_i)."""
        return float(self.belief.uncertainty(observation or self.observation, self._features(prim)))

    def export_planner_data(self, data: ob.PlannerData) -> None:
        """Fill an ``ob.PlannerData`` with the roadmap: vertex tag 1 marks highway nodes, 0 the
        others; both edge directions with their lengths as ``ob.Cost``; the last query's start
        and goal are added as start/goal vertices joined to their roadmap connections."""
        if self.roadmap is None:
            return
        rm = self.roadmap
        highway = set(self.hms.highway_nodes.tolist())
        # PlannerData keeps state pointers: hold the states until it has copied them
        keep: list[ob.State] = []

        def state(q: np.ndarray) -> ob.State:
            st = self._to_state(q)
            keep.append(st)
            return st

        ids = [
            data.addVertex(ob.PlannerDataVertex(state(rm.vertices[v]), 1 if v in highway else 0))
            for v in range(rm.n_vertices)
        ]
        for v in range(rm.n_vertices):
            for k in range(rm.indptr[v], rm.indptr[v + 1]):
                data.addEdge(ids[v], ids[int(rm.indices[k])], ob.PlannerDataEdge(), ob.Cost(float(rm.weights[k])))
        if self._start is not None and self._goal is not None:
            si_ = data.addStartVertex(ob.PlannerDataVertex(state(self._start), 2))
            gi_ = data.addGoalVertex(ob.PlannerDataVertex(state(self._goal), 3))
            for q, idx, rev in ((self._start, si_, False), (self._goal, gi_, True)):
                for vid, c in self._connections(q, rev):
                    data.addEdge(idx, ids[vid], ob.PlannerDataEdge(), ob.Cost(c))
                    data.addEdge(ids[vid], idx, ob.PlannerDataEdge(), ob.Cost(c))
        data.decoupleFromPlanner()
        keep.clear()

    def save(self) -> None:
        """Write everything to the store now (no-op without a store)."""
        if self._store is None:
            return
        with self._store.transaction():
            stored = self._store.roadmap_meta()
            if self.roadmap is not None and (stored is None or not stored.get("complete", True)):
                self._save_roadmap()
            self._store.save_hms(self.hms.to_state())
            self._store.save_belief(self.belief.to_dict())
            self._save_world_meta()
        self._dirty.clear()
        self._removed.clear()

    # ================================================================== the algorithm
    def _answer(
        self, s: np.ndarray, g: np.ndarray, obs: Observation, stop: Callable[[], bool], objective: Any
    ) -> QueryResult:
        opts = self.options
        caution = False
        # 2. exact reuse
        if opts.use_hms and len(self.hms):
            matches = self.hms.find_exact_all(s, g, opts.goal_tolerance)
            scored = sorted(
                ((1.0 - self.primitive_uncertainty(p, obs) if opts.use_belief else 1.0, -p.length, p.pid, p, rev)
                 for p, rev in matches),
                key=lambda t: (t[0], t[1], -t[2]), reverse=True,
            )
            for p_ok, _, _, prim, rev in scored:
                if p_ok < opts.success_floor:
                    logger.debug("cached primitive %d not reused (P(success)=%.2f)", prim.pid, p_ok)
                    caution = True
                    break
                if not self._primitive_valid(prim):
                    continue
                prim.uses += 1
                self.hms.reinforce(prim)
                self._dirty.add(prim.pid)
                path = prim.waypoints[::-1].copy() if rev else prim.waypoints.copy()
                path[0], path[-1] = s, g
                return QueryResult(
                    "exact_solution", SOURCE_REUSE, path, self._path_cost(path, objective, obs), 0, 0.0, prim.pid,
                    details={"p_success": p_ok},
                )
        self._wu = max(opts.w_uncertainty, opts.caution_weight) if caution else opts.w_uncertainty
        cost = self._edge_cost(obs, objective)
        # a valid straight motion is optimal for path length (triangle inequality): no search
        if cost is None and objective is None and self._motion_ok(s, g):
            path = np.vstack([s, g])
            pid = self._cache(path, np.array([-1, -1], dtype=np.int64))
            return QueryResult("exact_solution", SOURCE_DIRECT, path, self._path_cost(path, None, obs), 0, 0.0, pid)
        # 3-4. highway
        expansions = 0
        if opts.use_hms and len(self.hms) and self.roadmap is not None:
            ramp = self.hms.select_offramp(
                self.roadmap.vertices, s, g, tau=opts.tau, lam=opts.lam if opts.use_belief else 0.0,
                uncertainty=lambda p: self.primitive_uncertainty(p, obs) if opts.use_belief else 0.0,
                usable=self._primitive_valid,
            )
            if ramp is not None:
                seg_q, seg_v = self.hms.segment(ramp.pid, ramp.i_on, ramp.i_off)
                first = self._ramp(s, seg_q[0], ramp.on_vertex, True, cost, obs, objective, stop)
                second = None
                if first is not None:
                    expansions += first[2]
                    second = self._ramp(g, seg_q[-1], ramp.off_vertex, False, cost, obs, objective, stop)
                if first is not None and second is not None:
                    expansions += second[2]
                    # first ends at the on-ramp waypoint, second starts at the off-ramp waypoint
                    path = np.vstack([first[0][:-1], seg_q, second[0][1:]])
                    vids = np.concatenate([first[1][:-1], seg_v, second[1][1:]]).astype(np.int64)
                    path, vids = _dedupe(path, vids)
                    if cost is None and objective is None:
                        path, vids = self._cut_ramp_corners(path, vids)
                    pid = self._cache(path, vids)
                    return QueryResult(
                        "exact_solution", SOURCE_HIGHWAY, path, self._path_cost(path, objective, obs), expansions, 0.0, pid,
                        details={"on_ramp": ramp.on_vertex, "off_ramp": ramp.off_vertex, "via_primitive": ramp.pid},
                    )
                if stop():
                    return QueryResult("timeout", None, None, math.inf, expansions, 0.0)
        # fallback: full A*
        res = self._search(self._conn(s, False, obs, objective), self._conn(g, True, obs, objective), cost, stop, g_q=g)
        expansions += res.expansions
        # under a composite cost the straight motion is a candidate too (not optimal by default)
        direct_cost = math.inf
        if cost is not None and objective is None and not res.stopped and self._motion_ok(s, g):
            direct_cost = self._path_cost(np.vstack([s, g]), None, obs)
        if not res.found and not math.isfinite(direct_cost):
            status = "timeout" if res.stopped or stop() else "no_path"
            return QueryResult(status, None, None, math.inf, expansions, 0.0)
        path_cost = math.inf
        if res.found:
            assert res.path is not None and self.roadmap is not None
            ids = list(res.path)
            path = np.vstack([s[None, :], self.roadmap.vertices[ids], g[None, :]])
            vids = np.array([-1] + ids + [-1], dtype=np.int64)
            path, vids = _dedupe(path, vids)
            path_cost = self._path_cost(path, objective, obs)
        if direct_cost <= path_cost:
            path, vids, source, path_cost = np.vstack([s, g]), np.array([-1, -1], dtype=np.int64), SOURCE_DIRECT, direct_cost
        else:
            source = SOURCE_SEARCH
        pid = self._cache(path, vids)
        return QueryResult("exact_solution", source, path, path_cost, expansions, 0.0, pid)

    def _cut_ramp_corners(self, path: np.ndarray, vids: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Shorten a highway path at both ends: join the start (goal) straight to the farthest of
        the next few waypoints it sees, skipping the corner at the ramp (at most
        ``RAMP_SHORTCUT_TRIES`` motion checks per end; with path length as the cost a valid
        straight motion is never longer than the waypoints it replaces)."""
        for _ in range(2):
            n = len(path)
            for j in range(min(n - 1, 1 + RAMP_SHORTCUT_TRIES), 1, -1):
                if self._motion_ok(path[0], path[j]):
                    path = np.vstack([path[:1], path[j:]])
                    vids = np.concatenate([vids[:1], vids[j:]])
                    break
            path, vids = path[::-1], vids[::-1]  # second pass: the goal end
        return path, vids

    def _ramp(
        self, q: np.ndarray, w: np.ndarray, vertex: int, onto: bool, cost: np.ndarray | None, obs: Observation,
        objective: Any, stop: Callable[[], bool],
    ) -> tuple[np.ndarray, np.ndarray, int] | None:
        """Join configuration ``q`` to the highway waypoint ``w`` (roadmap vertex ``vertex``, or
        -1 for a primitive's exact end): ``onto`` q -> w, else w -> q. Returns the joining
        waypoints (ordered along the motion, both ends included), their vertex ids and the A*
        expansions spent, or ``None``.

        For path length a valid straight motion is optimal and costs one motion check instead of
        connecting ``q`` to its roadmap neighbours; an end configuration is joined only that way.
        """
        assert self.roadmap is not None
        a, b = (q, w) if onto else (w, q)
        straight_first = (cost is None and objective is None) or vertex < 0
        if straight_first and self._motion_ok(a, b):
            ids = np.array([-1, vertex] if onto else [vertex, -1], dtype=np.int64)
            return np.vstack([a, b]), ids, 0
        if vertex < 0:
            return None
        if onto:
            res = self._search(self._conn(q, False, obs, objective), [(vertex, 0.0)], cost, stop, g_q=None)
        else:
            res = self._search([(vertex, 0.0)], self._conn(q, True, obs, objective), cost, stop, g_q=q)
        if not res.found:
            return None
        assert res.path is not None
        verts = self.roadmap.vertices[list(res.path)]
        ids = np.array(res.path, dtype=np.int64)
        if onto:
            return np.vstack([q[None, :], verts]), np.concatenate([[-1], ids]).astype(np.int64), res.expansions
        return np.vstack([verts, q[None, :]]), np.concatenate([ids, [-1]]).astype(np.int64), res.expansions

    def _search(
        self,
        starts: list[tuple[int, float]],
        goals: list[tuple[int, float]],
        cost: np.ndarray | None,
        stop: Callable[[], bool],
        g_q: np.ndarray | None,
    ) -> SearchResult:
        """A* with lazy re-validation of edges and vertices after a world change."""
        assert self.roadmap is not None
        total = 0
        scale = self._cost_scale
        for _ in range(MAX_LAZY_ROUNDS):
            ec = cost
            if self._has_invalid_edges:
                assert self._edge_ok is not None
                base = cost if cost is not None else np.asarray(self.roadmap.weights)
                ec = np.where(self._edge_ok < 0, np.inf, base)
            res = astar(
                self.roadmap, starts, goals, heuristic="euclidean" if scale > 0 else "zero",
                heuristic_scale=scale, edge_cost=ec, ptc=stop,
            )
            total += res.expansions
            if not res.found or self._validated_world == self._world:
                return SearchResult(res.path, res.cost, total, res.stopped)
            assert res.path is not None
            if self._lazy_check(res.path):
                return SearchResult(res.path, res.cost, total, res.stopped)
            starts = [(v, c) for v, c in starts if self._vertex_ok is None or self._vertex_ok[v] >= 0]
            goals = [(v, c) for v, c in goals if self._vertex_ok is None or self._vertex_ok[v] >= 0]
        return SearchResult(None, math.inf, total, False)

    def _lazy_check(self, path: Sequence[int]) -> bool:
        """Validate the unknown vertices and edges of a roadmap path; mark the bad ones."""
        assert self._edge_ok is not None and self._vertex_ok is not None and self.roadmap is not None
        rm = self.roadmap
        ok = True
        for v in path:
            if self._vertex_ok[v] == 0:
                self._vertex_ok[v] = 1 if self._valid(rm.vertices[v]) else -1
            if self._vertex_ok[v] < 0:
                ok = False
                self._invalidate_vertex(v)
        if not ok:
            return False
        for a, b in zip(path[:-1], path[1:], strict=True):
            k = self._edge_index(a, b)
            if self._edge_ok[k] == 0:
                good = self._motion_ok(rm.vertices[a], rm.vertices[b])
                self._edge_ok[k] = self._edge_ok[self._edge_index(b, a)] = 1 if good else -1
                if not good:
                    self._has_invalid_edges = True
            if self._edge_ok[k] < 0:
                ok = False
        return ok

    def _invalidate_vertex(self, v: int) -> None:
        assert self._edge_ok is not None and self.roadmap is not None
        rm = self.roadmap
        for k in range(rm.indptr[v], rm.indptr[v + 1]):
            u = int(rm.indices[k])
            self._edge_ok[k] = -1
            self._edge_ok[self._edge_index(u, v)] = -1
        self._has_invalid_edges = True

    def _edge_index(self, a: int, b: int) -> int:
        assert self.roadmap is not None
        rm = self.roadmap
        lo, hi = int(rm.indptr[a]), int(rm.indptr[a + 1])
        k = lo + int(np.searchsorted(rm.indices[lo:hi], b))
        if k >= hi or rm.indices[k] != b:
            raise PlanningError(f"roadmap has no edge {a}-{b}")
        return k

    # ------------------------------------------------------------------ costs
    def _objective(self, pdef: ob.ProblemDefinition) -> Any:
        if not pdef.hasOptimizationObjective():
            return None
        obj = pdef.getOptimizationObjective()
        return None if type(obj).__name__ == "PathLengthOptimizationObjective" else obj

    def _edge_cost(self, obs: Observation, objective: Any) -> np.ndarray | None:
        """Per-edge search cost aligned with the roadmap's CSR, or None for plain length."""
        assert self.roadmap is not None
        rm = self.roadmap
        o = self.options
        if objective is not None:
            key: Any = ("objective", id(objective))
            if self._cost_key != key:
                src = np.repeat(np.arange(rm.n_vertices), np.diff(rm.indptr))
                cost = np.array(
                    [objective.motionCost(self._to_state(rm.vertices[a]), self._to_state(rm.vertices[b])).value()
                     for a, b in zip(src.tolist(), rm.indices.tolist(), strict=True)]
                )
                self._cost_key, self._cost, self._cost_scale = key, cost, 0.0
            return self._cost
        if self._wu == 0 and o.w_energy == 0 and o.w_time == 0:
            self._cost_scale = o.w_distance
            if o.w_distance == 1.0:
                return None
            return o.w_distance * np.asarray(rm.weights)
        key = ("composite", obs, self.belief.num_outcomes if self._wu else 0, self._world, self._wu)
        if self._cost_key == key and self._cost is not None:
            return self._cost
        src = np.repeat(np.arange(rm.n_vertices), np.diff(rm.indptr))
        delta = np.abs(rm.vertices[rm.indices] - rm.vertices[src])
        w = np.asarray(rm.weights)
        cost = o.w_distance * w
        if o.w_energy:
            cost = cost + o.w_energy * (delta @ self._energy_w)
        if o.w_time:
            cost = cost + o.w_time * np.max(delta / self._vel, axis=1)
        if self._wu:
            clear = self._clearances()
            edge_clear = np.minimum(clear[src], clear[rm.indices])
            cost = cost + self._wu * w * self._uncertainty_of_clearance(obs, edge_clear)
        # admissible heuristic scale: every term is >= its coefficient x Euclidean length
        self._cost_scale = o.w_distance + o.w_energy * float(self._energy_w.min())
        self._cost_key, self._cost = key, cost
        return cost

    def _conn(self, q: np.ndarray, reverse: bool, obs: Observation, objective: Any) -> list[tuple[int, float]]:
        """Roadmap connections of ``q`` with their cost under the current search cost."""
        conns = self._connections(q, reverse)
        o = self.options
        if objective is None and self._wu == 0 and o.w_energy == 0 and o.w_time == 0:
            return conns if o.w_distance == 1.0 else [(v, o.w_distance * c) for v, c in conns]
        assert self.roadmap is not None
        out = []
        for v, c in conns:
            a, b = (self.roadmap.vertices[v], q) if reverse else (q, self.roadmap.vertices[v])
            out.append((v, self._motion_cost(a, b, c, obs, objective)))
        return out

    def _motion_cost(self, a: np.ndarray, b: np.ndarray, length: float, obs: Observation, objective: Any) -> float:
        """Cost of one straight motion under the objective or the composite cost."""
        if objective is not None:
            return float(objective.motionCost(self._to_state(a), self._to_state(b)).value())
        o = self.options
        delta = np.abs(np.asarray(b) - np.asarray(a))
        cost = o.w_distance * length
        if o.w_energy:
            cost += o.w_energy * float(delta @ self._energy_w)
        if o.w_time:
            cost += o.w_time * float(np.max(delta / self._vel))
        if self._wu:
            clear = min(self._clearance_at(a), self._clearance_at(b))
            cost += self._wu * length * float(self._uncertainty_of_clearance(obs, np.array([clear]))[0])
        return cost

    def _clearance_at(self, q: np.ndarray) -> float:
        """Clearance of one configuration, memoized for the current world (a path's cost and its
        connections ask for the same configurations again)."""
        key = np.asarray(q, dtype=np.float64).tobytes()
        hit = self._clearance_memo.get(key)
        if hit is None:
            fn = self._clearance_fn()
            hit = float(fn(q)) if fn is not None else math.inf
            if len(self._clearance_memo) >= CONNECTION_CACHE_SIZE * 16:
                self._clearance_memo.clear()
            self._clearance_memo[key] = hit
        return hit

    def _uncertainty_of_clearance(self, obs: Observation, clearance: np.ndarray) -> np.ndarray:
        lo, hi = self.belief.options.clearance_thresholds
        reps = np.array([lo / 2, (lo + hi) / 2, 2 * hi])
        table = np.array(
            [self.belief.uncertainty(obs, PathFeatures(EDGE_FEATURE_LENGTH, float(c))) for c in reps]
        )
        bins = np.digitize(clearance, [lo, hi])
        return np.asarray(table[bins])

    def _clearances(self) -> np.ndarray:
        assert self.roadmap is not None
        if self._vertex_clearance is None:
            fn = self._clearance_fn()
            if fn is None:
                self._vertex_clearance = np.full(self.roadmap.n_vertices, np.inf)
            else:
                t0 = time.perf_counter()
                self._vertex_clearance = np.array([fn(q) for q in self.roadmap.vertices])
                logger.info("vertex clearances of %d milestones in %.2f s", self.roadmap.n_vertices, time.perf_counter() - t0)
        return self._vertex_clearance

    def _clearance_fn(self) -> Callable[[np.ndarray], float] | None:
        if self.context is None:
            return None
        checker = self.context.exact_checker
        links = self.options.clearance_links
        if links is None:
            return checker.clearance  # type: ignore[no-any-return]
        return lambda q: float(checker.clearance(q, links))

    def _path_cost(self, path: np.ndarray, objective: Any, obs: Observation | None = None) -> float:
        """Cost of a path under the search cost (length with the default weights)."""
        lengths = np.linalg.norm(np.diff(path, axis=0), axis=1)
        o = self.options
        if objective is None and self._wu == 0 and o.w_energy == 0 and o.w_time == 0:
            return float(o.w_distance * lengths.sum())
        ev = obs or self.observation
        return float(sum(
            self._motion_cost(a, b, float(n), ev, objective)
            for a, b, n in zip(path[:-1], path[1:], lengths, strict=True)
        ))

    # ------------------------------------------------------------------ HMS helpers
    def _features(self, prim: Primitive) -> PathFeatures:
        if math.isnan(prim.min_clearance):  # computed on first use, not when caching
            prim.min_clearance = self._path_clearance(prim.waypoints, prim.vertex_ids)
            self._dirty.add(prim.pid)
        return PathFeatures(prim.length, prim.min_clearance, prim.duration)

    def _cache(self, path: np.ndarray, vids: np.ndarray) -> int | None:
        if not self.options.cache_paths:
            return None
        for prim, rev in self.hms.find_exact_all(path[0], path[-1], self.options.goal_tolerance):
            same = prim.waypoints[::-1] if rev else prim.waypoints
            if same.shape == path.shape and np.allclose(same, path, atol=1e-9):
                prim.uses += 1
                self.hms.reinforce(prim)
                self._dirty.add(prim.pid)
                return prim.pid
        delta = np.abs(np.diff(path, axis=0))
        length = float(np.linalg.norm(np.diff(path, axis=0), axis=1).sum())
        energy = float((delta @ self._energy_w).sum())
        duration = float(np.max(delta / self._vel, axis=1).sum()) if len(delta) else 0.0
        created = time.time()
        pid = None
        if self._store is not None:  # the id comes from the store: unique across processes
            record = {
                "waypoints": path, "vertex_ids": vids, "length": length, "energy": energy,
                "duration": duration, "min_clearance": math.nan, "world_version": self._world,
                "uses": 1, "successes": 0, "failures": 0, "created": created,
            }
            pid = self._store.add_primitive(record, self.dim, self.options.alpha)
        prim = self.hms.add(
            path, vids, length=length, energy=energy, duration=duration,
            min_clearance=math.nan, world_version=self._world, pid=pid,
        )
        prim.created = created
        prim.uses = 1
        self._dirty.add(prim.pid)
        return prim.pid

    def _path_clearance(self, path: np.ndarray, vids: np.ndarray) -> float:
        if self._clearance_fn() is None:
            return math.inf
        cached = self._vertex_clearance
        vals = [
            float(cached[v]) if cached is not None and v >= 0 else self._clearance_at(q)
            for q, v in zip(path, vids.tolist(), strict=True)
        ]
        return min(vals) if vals else math.inf

    def _primitive_valid(self, prim: Primitive) -> bool:
        """Valid in the current world: re-checked when validated against an older one; a
        primitive that fails is dropped from the HMS."""
        if prim.world_version == self._world:
            return True
        wp = prim.waypoints
        ok = all(self._valid(q) for q in wp) and all(
            self._motion_ok(a, b) for a, b in zip(wp[:-1], wp[1:], strict=True)
        )
        if ok:
            prim.world_version = self._world
            prim.min_clearance = math.nan  # obstacles moved: measure again when needed
            self._dirty.add(prim.pid)
            return True
        logger.info("%s: cached primitive %d collides in the changed world; dropped", self.getName(), prim.pid)
        self.hms.remove(prim.pid)
        self._removed.add(prim.pid)
        self._dirty.discard(prim.pid)
        return False

    # ------------------------------------------------------------------ world and roadmap state
    def _world_ext(self) -> int:
        if self.context is not None:
            return int(self.context.scene.version)
        return 0

    def _sync_world(self) -> None:
        ext = (self._world_ext(), self._invalidations)
        if self._ext_version is None:
            self._ext_version = ext  # type: ignore[assignment]
            return
        if ext != self._ext_version:
            self._ext_version = ext  # type: ignore[assignment]
            self._world += 1
            self._conn_cache.clear()
            self._clearance_memo.clear()
            self._vertex_clearance = None
            self._cost_key = None
            if self.roadmap is not None:
                self._edge_ok = np.zeros(self.roadmap.indices.size, dtype=np.int8)
                self._vertex_ok = np.zeros(self.roadmap.n_vertices, dtype=np.int8)
                self._has_invalid_edges = False
            logger.info("%s: world changed (version %d); cached motions will be re-validated", self.getName(), self._world)

    def _install_roadmap(self, roadmap: Roadmap, prm: og.PRM | None) -> None:
        self.roadmap = roadmap
        self.prm = prm
        self._edge_ok = np.ones(roadmap.indices.size, dtype=np.int8)
        self._vertex_ok = np.ones(roadmap.n_vertices, dtype=np.int8)
        self._validated_world = self._world
        self._has_invalid_edges = False
        self._vertex_clearance = None
        self._cost_key = None

    def _connections(self, q: np.ndarray, reverse: bool) -> list[tuple[int, float]]:
        assert self.roadmap is not None
        # real-vector motions are symmetric (both ends are valid), so a goal's connections serve
        # as the next leg's start connections
        key = (np.asarray(q, dtype=np.float64).tobytes(), False)
        hit = self._conn_cache.get(key)
        if hit is not None and hit[0] == self._world:
            self._conn_cache.move_to_end(key)
            return hit[1]
        conns = connect(self.roadmap, self._si, q, self.options.connect_k, reverse=reverse)
        if self._vertex_ok is not None and self._validated_world != self._world:
            out = []
            for v, c in conns:
                if self._vertex_ok[v] == 0:
                    self._vertex_ok[v] = 1 if self._valid(self.roadmap.vertices[v]) else -1
                if self._vertex_ok[v] > 0:
                    out.append((v, c))
            conns = out
        self._conn_cache[key] = (self._world, conns)
        if len(self._conn_cache) > CONNECTION_CACHE_SIZE:
            self._conn_cache.popitem(last=False)
        return conns

    # ------------------------------------------------------------------ OMPL glue
    def _to_state(self, q: Sequence[float] | np.ndarray) -> ob.State:
        return array_to_state(self._space, q)

    def _to_array(self, state: ob.State) -> np.ndarray:
        return state_to_array(self._space, state)

    def _check_config(self, q: Sequence[float] | np.ndarray, what: str) -> np.ndarray:
        arr = np.asarray(q, dtype=float).reshape(-1)
        if arr.size != self.dim or not np.all(np.isfinite(arr)):
            raise ConfigurationError(f"{what} must be {self.dim} finite numbers, got {list(arr)}")
        return arr

    def _valid(self, q: np.ndarray) -> bool:
        st = self._to_state(q)
        return bool(self._si.satisfiesBounds(st) and self._si.isValid(st))

    def _motion_ok(self, a: np.ndarray, b: np.ndarray) -> bool:
        return bool(self._si.checkMotion(self._to_state(a), self._to_state(b)))

    def _checks(self) -> int:
        if self.context is not None:
            return int(self.context.checker.checks)
        return 0

    # ------------------------------------------------------------------ persistence
    def fingerprint(self) -> Any:
        """The store fingerprint of this problem (robot hash, joints, bounds, resolution)."""
        from . import __version__
        from .store import FORMAT_VERSION, Fingerprint

        bounds = self._space.getBounds() if hasattr(self._space, "getBounds") else None
        lower = tuple(float(bounds.low[i]) for i in range(self.dim)) if bounds is not None else ()
        upper = tuple(float(bounds.high[i]) for i in range(self.dim)) if bounds is not None else ()
        if self.context is not None:
            names = tuple(self.context.robot.joint_names)
            robot_hash = self.context.robot.urdf_hash
            resolution = float(self.context.options.motion_resolution)
        else:
            names = tuple(f"q{i}" for i in range(self.dim))
            robot_hash = None
            resolution = float(self._si.getStateValidityCheckingResolution())
        return Fingerprint(FORMAT_VERSION, __version__, robot_hash, names, lower, upper, resolution)

    def _scene_fingerprint(self) -> str | None:
        if self.context is None:
            return None
        return f"{self.context.scene.fingerprint()}:padding={self.context.checker.options.padding:g}"

    def _open_store(self) -> None:
        from .store import ExperienceStore

        assert self.options.store is not None
        self._store = ExperienceStore(self.options.store, self.fingerprint())
        loaded = self._store.load_roadmap()
        if loaded is not None:
            arrays, meta = loaded
            try:
                rm = Roadmap.from_arrays(arrays)
            except InputError as exc:
                raise StoreDamagedError(
                    f"experience store {self.options.store} is damaged: {exc}; delete it and "
                    f"rebuild it with `ahmp roadmap build --store {self.options.store}`"
                ) from exc
            if meta.get("max_samples") != self.options.max_samples or meta.get("seed") != self.options.seed:
                logger.info(
                    "store %s holds a roadmap of %s samples (seed %s); using it instead of building %d (seed %s)",
                    self.options.store, meta.get("max_samples"), meta.get("seed"), self.options.max_samples, self.options.seed,
                )
            self._install_roadmap(rm, None)
            resume = meta.get("resume")
            if not rm.complete and resume is not None:
                try:
                    self._builder = RoadmapBuilder.resume(self._si, self.options.roadmap_options(), rm, resume)
                    logger.info("store %s: partial roadmap of %d of %s milestones; the next solve resumes it",
                                self.options.store, rm.n_vertices, meta.get("max_samples"))
                except (OptionsError, InputError) as exc:
                    logger.info("store %s: partial roadmap not resumed (%s); a new one is grown", self.options.store, exc)
        state = self._store.load_hms()
        if state is not None:
            self.hms = HeuristicMotionSpace.from_state(state)
        belief = self._store.load_belief()
        if belief is not None:
            self.belief = BayesianNetwork.from_dict(belief)
        # a store saved against the same scene is valid as is; another scene -> re-validate lazily
        saved_scene = self._store.get_meta("scene_fingerprint")
        if saved_scene is not None and saved_scene != self._scene_fingerprint():
            logger.info("store %s was saved for another scene; its motions will be re-validated", self.options.store)
            self._world = 1
            if self.roadmap is not None:
                self._edge_ok = np.zeros(self.roadmap.indices.size, dtype=np.int8)
                self._vertex_ok = np.zeros(self.roadmap.n_vertices, dtype=np.int8)
        for prim in self.hms:
            prim.world_version = 0
        self._validated_world = 0
        logger.info(
            "%s: store %s: roadmap %s, %d primitives, %d outcomes learned",
            self.getName(), self.options.store, "loaded" if self.roadmap is not None else "absent",
            len(self.hms), self.belief.num_outcomes,
        )

    def _save_roadmap(self) -> None:
        assert self._store is not None and self.roadmap is not None
        builder = self._builder
        meta = {
            "max_samples": self.options.max_samples,
            "k_neighbors": self.options.k_neighbors,
            "seed": self.options.seed,
            "n_vertices": self.roadmap.n_vertices,
            "n_edges": self.roadmap.n_edges,
            "complete": bool(self.roadmap.complete),
            "resume": builder.resume_state() if builder is not None and not self.roadmap.complete else None,
        }
        self._store.save_roadmap(self.roadmap.to_arrays(), meta)
        self._save_world_meta()

    def _save_world_meta(self) -> None:
        assert self._store is not None
        fp = self._scene_fingerprint()
        if fp is not None:
            self._store.set_meta("scene_fingerprint", fp)

    def _flush(self, belief: bool = False) -> None:
        if self._store is None or not self.options.autosave:
            return
        if self._dirty or self._removed or belief or self._pending_outcomes:
            with self._store.transaction():
                self._store.save_hms(self.hms.to_state(), changed=set(self._dirty), removed=set(self._removed))
                if belief:
                    self._store.save_belief(self.belief.to_dict())
                if self._pending_outcomes:
                    self._store.append_outcomes(self._pending_outcomes)
                self._save_world_meta()
            self._dirty.clear()
            self._removed.clear()
            self._pending_outcomes = []
        self._pull_store()

    def _pull_store(self) -> None:
        """Take in what other processes committed (nothing to save is pending here, so the
        stored network replaces ours as is); costs one PRAGMA when nothing changed."""
        assert self._store is not None
        pull = self._store.pull_hms()
        if pull is None:
            return
        added = self.hms.merge(pull.new, counters=pull.counters, weights=pull.weights, removed=pull.removed)
        belief = self._store.load_belief()
        if belief is not None:
            self.belief = BayesianNetwork.from_dict(belief)
        if pull:
            logger.debug("%s: store %s: %d primitives from other processes", self.getName(), self.options.store, added)

    def close(self) -> None:
        """Flush and close the store."""
        if self._store is not None:
            self.save()
            self._store.close()
            self._store = None


def _dedupe(path: np.ndarray, vids: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Drop consecutive duplicate waypoints (a start equal to its first roadmap vertex...)."""
    keep = np.ones(len(path), dtype=bool)
    keep[1:] = np.linalg.norm(np.diff(path, axis=0), axis=1) > 1e-12
    out_p, out_v = path[keep], vids[keep]
    if len(out_p) == 1:  # start == goal
        out_p, out_v = np.vstack([out_p, out_p]), np.concatenate([out_v, out_v])
    return out_p, out_v


def make_ahmp(context: Any, options: AHMPOptions | None = None, **kwargs: Any) -> AHMP:
    """An AHMP planner wired to a :class:`~ahmp_ompl.space.PlanningContext`."""
    return AHMP(context.si, options, context=context, **kwargs)


__all__ = ["AHMP", "AHMPOptions", "QueryResult", "make_ahmp"]
