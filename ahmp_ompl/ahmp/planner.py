"""AHMP: the Adaptive Heuristic Motion Planner as an OMPL planner (``ob.Planner`` subclass).

Buchholz, Carlucho, Grimaldi, Koskinopoulou, Petillot, "Context-Aware Behavior Learning with
Heuristic Motion Memory for Underwater Manipulation", IROS 2025, arXiv:2507.14099.

The paper's Algorithm 1 concatenates ``A*(s -> oNode) || HMS[oNode].path || A*(oNode -> g)``, which
does not chain (the first part already ends at oNode). We build the consistent version. Per
query (start s, goal g, evidence E), each step a named phase of :class:`AHMP` taking the query's
:class:`~ahmp_ompl.ahmp.query.QueryContext` (the world version read once, the cost model with its
clearance oracle, the termination condition):

1. the Bayesian network takes the current evidence E (:meth:`AHMP.set_observation`);
2. **reuse** (:meth:`AHMP._reuse`): a cached primitive joining s and g (either direction), valid
   in the current world, planned under the same evidence level and network state (kept in the
   experience store with the primitive, so this holds across processes), is returned without
   search — and without touching the roadmap, so an answer from memory returns at once;
3. **direct** (:meth:`AHMP._direct`): under the path-length cost a valid straight motion is
   optimal (triangle inequality);
4. **highway** (:meth:`AHMP._highway`): the off-ramp oNode near g and the on-ramp near s on one
   primitive (:meth:`HeuristicMotionSpace.select_offramp`), path = A*(s -> on-ramp) || cached
   segment || A*(oNode -> g);
5. **search** (:meth:`AHMP._search_phase`): full A* on the roadmap; while start and goal are
   not connected the roadmap keeps growing (as OMPL's PRM does) until they are or the
   termination condition fires — TIMEOUT only then;
6. the new path is cached as a primitive (length, energy proxy, execution time, clearance) and
   the highway priors are reinforced; execution outcomes (:meth:`AHMP.record_outcome`) update
   the network's CPDs.

The roadmap is PRM's seeded roadmap (the milestones and edges OMPL's ``og.PRM`` grows for the
seed), built by the batched builder (:mod:`ahmp_ompl.roadmap.batch`; OMPL's own PRM growth only
where it does not apply) and searched with our A* over its arrays (:mod:`ahmp_ompl.roadmap`); an
``og.PRM`` holding it is made only when a caller asks for one (:attr:`AHMP.prm`). The OMPL multi-query seam is kept:
``clearQuery()`` forgets the start and goal and keeps the roadmap and the HMS; ``clear()``
forgets everything held in memory.

World changes: :class:`~ahmp_ompl.world.World` owns the world's version (the scene's
:attr:`~ahmp_ompl.scene.Scene.world` with a planning context, which its collision caches ask too; :meth:`AHMP.invalidate` on a plain OMPL problem, whose validity
checker is otherwise taken as static, as OMPL's PRM does). Every cache is tagged with the world
(and roadmap) it was computed for; after a change, roadmap edges and vertices are re-validated
lazily on candidate paths and primitives before use (dropped if they fail).

Binding notes (OMPL 2.0.1 nanobind wheel): start and goal states are read through
``getPlannerInputStates()`` (``ProblemDefinition.getStartState`` hands out a wrapper that frees the
state it does not own); overriding ``getPlannerData`` in Python crashes when C++ calls it, so the
roadmap export is :meth:`AHMP.export_planner_data`.
"""

from __future__ import annotations

import bisect
import collections
import contextlib
import logging
import math
import threading
import time
from collections.abc import Callable, Sequence
from dataclasses import replace
from typing import TYPE_CHECKING, Any, Protocol

import numpy as np
from ompl import base as ob
from ompl import geometric as og

from ..belief import BayesianNetwork, Observation, PathFeatures
from ..collision.motions import CertifiedMotions
from ..dofcost import dof_costs
from ..errors import ConfigurationError, OptionsError, PlanningError
from ..hms import HeuristicMotionSpace, Primitive
from ..ompl_state import array_to_state, state_to_array
from ..results import Source, Status
from ..roadmap import Roadmap, RoadmapBuilder, SearchResult, connect, search
from ..roadmap.lazy import MAX_LAZY_ROUNDS, lazy_astar
from ..roadmap.validity import INVALID, UNKNOWN, VALID, RoadmapValidity
from ..shortening import ShortenOptions, shorten
from ..store import Fingerprint
from ..world import TaggedCache, World
from .cost import ClearanceOracle, CostModel, CostWeights, clearance_cap
from .options import UNBOUNDED_QUERY_GROWTH, VEHICLE_W_ENERGY, AHMPOptions
from .persistence import (
    NEVER_VALIDATED,
    PlannerStore,
    outcome_record,
    problem_fingerprint,
    resume_builder,
    scene_fingerprint,
)
from .query import QueryContext
from .repair import MapRepair
from .result import HISTORY_LIMIT, QueryResult

if TYPE_CHECKING:
    from ..roadmap.batch import Executor

logger = logging.getLogger(__name__)

#: Cached start/goal connections (configurations seen recently; starts are usually old goals).
CONNECTION_CACHE_SIZE = 512
#: Start and goal validity answers kept per world (configurations seen recently).
VALIDITY_CACHE_SIZE = 1024
#: Growth past the roadmap while start and goal are not connected: each round adds this
#: fraction of the current milestones (at least GROWTH_MIN_MILESTONES), then searches again.
GROWTH_FRACTION = 0.1
GROWTH_MIN_MILESTONES = 100
#: Step of the search cost's risk -ln P(success) per clearance bin in a motion's decision context
#: (:meth:`AHMP._decision_key`): a recorded outcome re-decides the cached motions of an evidence
#: once it moves a bin's P(success) by about 10 % (a risk step of 0.1, 0.3 per unit of length at
#: the benches' w_uncertainty 3); smaller moves keep the choice (and exact reuse).
DECISION_RISK_STEP = 0.1
#: Re-validation rounds of a lazy roadmap's first search through the ``connect_k`` nearest
#: vertices when a wider try follows (``AHMPOptions.connect_fallback_k``): a first visit's
#: single connection can lead a lazy search into a pocket whose candidate edges fail one by
#: one (each round masks at least one); past this many rounds the wider connections are
#: tried, with every verdict learned so far kept.
LAZY_NARROW_ROUNDS = 8
#: Path-length costs of repeated motions kept for exact reuse (AHMP._reuse_cost): more than the
#: queries a session repeats; past it the kept values are forgotten (recomputed in ~15 us each).
REUSE_COSTS_KEPT = 4096
#: Cached paths whose clearance upper bound (AHMP._clearance_upper) is kept: more than an HMS
#: of a long session holds; past it the kept values are forgotten (recomputed in ~0.1 ms each).
CLEARANCE_UPPER_KEPT = 4096
#: Waypoints of the cached segment that a highway path's corner shortening reaches into from
#: each ramp (AHMP._shorten): the segment was shortened when it was cached, so what a new
#: highway path adds to shorten are its two ramps' corners; a shortcut from a ramp's end
#: skips up to this many segment waypoints.
CORNER_WAYPOINTS = 3


class PlannerContext(Protocol):
    """What AHMP uses of a :class:`~ahmp_ompl.space.PlanningContext` (robot + scene)."""

    robot: Any
    scene: Any
    checker: Any
    exact_checker: Any
    options: Any
    motion_step: float

    def batched_motion_validation(self) -> contextlib.AbstractContextManager[None]:
        """Faster motion checks for roadmap construction."""
        ...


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
        context: PlannerContext | None = None,
        belief: BayesianNetwork | None = None,
        name: str = "AHMP",
    ) -> None:
        super().__init__(si, name)
        self.options = options if options is not None else AHMPOptions()
        self.context = context
        self._si = si
        self._space = si.getStateSpace()
        self.dim = int(si.getStateDimension())
        self.belief = belief if belief is not None else BayesianNetwork()
        self.observation = Observation()
        self.hms = HeuristicMotionSpace(self.dim, self.options.alpha)
        #: the one world version every cache of this planner asks: the scene's with a planning
        #: context, else the planner's own (moved only by :meth:`invalidate`)
        self.world: World = context.scene.world if context is not None else World()
        #: map updates: what lies near changed cells is re-checked, the rest carried forward
        self.map_repair = MapRepair(context, self.world, self.getName())
        self.roadmap: Roadmap | None = None
        self._prm: og.PRM | RoadmapBuilder | None = None  # a builder's PRM is read when asked for
        self._builder: RoadmapBuilder | None = None
        self._validity: RoadmapValidity | None = None
        #: the roadmap's edges are unchecked (a lazy roadmap: never trusted, see _install_roadmap)
        self._lazy = False
        self._connection_cache: TaggedCache[list[tuple[int, float]]] = TaggedCache(CONNECTION_CACHE_SIZE)
        #: validity of configurations asked in this world (starts are usually earlier goals)
        self._validity_cache: TaggedCache[bool] = TaggedCache(VALIDITY_CACHE_SIZE)
        #: batched certified motion checks (a planning context on this problem's si), else None
        self._motions = _motion_checks(context, si)
        self._edge_costs: tuple[Any, np.ndarray | None] | None = None
        #: per cached path: (world, the primitive, an upper bound of its clearance there, m)
        self._clearance_uppers: dict[int, tuple[int, Primitive, float]] = {}
        self.last_result: QueryResult | None = None
        self.history: collections.deque[QueryResult] = collections.deque(maxlen=HISTORY_LIMIT)
        self._start: np.ndarray | None = None
        self._goal: np.ndarray | None = None
        self._weights = self._cost_weights(context)
        self._screen = self._clearance_screen()
        self._clearance = ClearanceOracle(self._clearance_fn(), cap=self._clearance_cap,
                                          carry=self.map_repair.clearance_carries, screen=self._screen)
        self._store: PlannerStore | None = None
        #: the last decision key (see _decision_key): network, its outcome count, evidence, key
        self._decision_memo: tuple[BayesianNetwork, int, Observation, tuple[int, ...]] | None = None
        #: path-length costs of repeated motions (see _reuse_cost): (pid, reversed) ->
        #: (the primitive, w_distance, the query's ends as bytes, cost)
        self._reuse_costs: dict[tuple[int, bool], tuple[Primitive, float, bytes, float]] = {}
        #: a roadmap whose search structures are not being prepared yet (see _install_roadmap)
        self._unprepared: Roadmap | None = None
        if self.options.store is not None:
            self._open_store()
        elif self.options.roadmap is not None:
            self.use_roadmap(self.options.roadmap)

    def _cost_weights(self, context: PlannerContext | None) -> CostWeights:
        n, o = self.dim, self.options
        if o.energy_weights is not None and len(o.energy_weights) != n:
            raise OptionsError(f"AHMPOptions.energy_weights has {len(o.energy_weights)} values for a {n}-D space")
        vl = o.velocity_limits
        if vl is None and context is not None:
            lim = np.asarray(context.robot.velocity_limits, dtype=float)
            vl = tuple(np.where(np.isfinite(lim) & (lim > 0), lim, 1.0))
        if vl is not None and len(vl) != n:
            raise OptionsError(f"AHMPOptions.velocity_limits has {len(vl)} values for a {n}-D space")
        if o.clearance_links is not None and context is not None:
            for link in o.clearance_links:
                context.robot.frame_id(link)  # UnknownNameError listing the links
        energy = np.ones(n) if o.energy_weights is None else np.asarray(o.energy_weights, dtype=float)
        vehicle = self._vehicle_joints(context)
        if o.energy_weights is None and vehicle:
            # a vehicle: its DOFs cost its thrusters' power per unit travel (ahmp_ompl.dofcost)
            assert context is not None
            energy = dof_costs(context.robot, vehicle).energy_weights()
        w_energy = o.w_energy if o.w_energy is not None else (VEHICLE_W_ENERGY if vehicle else 0.0)
        return CostWeights(
            o.w_distance, w_energy, o.w_time, energy,
            np.asarray(vl if vl is not None else np.ones(n), dtype=float),
        )

    def _vehicle_joints(self, context: PlannerContext | None) -> tuple[str, ...]:
        """The context's vehicle joints when it plans this problem's joints (else none)."""
        if context is None or context.robot.dof != self.dim:
            return ()
        return tuple(getattr(context, "vehicle_joints", ()) or ())

    @property
    def cost_weights(self) -> CostWeights:
        """The composite cost's weights in use (``AHMPOptions.w_energy`` unset resolved)."""
        return self._weights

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
            return Status.INVALID_START.to_ompl()
        goal = pdef.getGoal()
        if goal is None:
            logger.error("%s: the problem has no goal", self.getName())
            return Status.INVALID_GOAL.to_ompl()
        # states handed out by the input-state sampler are owned by it: copy them at once.
        # A goal state is read without waiting; only a sampled goal region may need time.
        gs = pis.nextGoal()
        if gs is None and hasattr(goal, "getState"):
            logger.error("%s: the goal state is invalid", self.getName())
            return Status.INVALID_GOAL.to_ompl()
        if gs is None:
            gs = pis.nextGoal(ptc)
        if gs is None:
            logger.error("%s: goal type not supported (it must give a goal state)", self.getName())
            return Status.UNRECOGNIZED_GOAL_TYPE.to_ompl()
        self._goal = self._to_array(gs)
        res = self.query(self._start, self._goal, ptc=ptc, objective=self._objective(pdef))
        self.last_result = res
        if not res.solved or res.path is None:
            return res.status.to_ompl()
        path = og.PathGeometric(self._si)
        for q in res.path:
            path.append(self._to_state(q))
        pdef.addSolutionPath(path, False, 0.0, self.getName())
        return Status.EXACT_SOLUTION.to_ompl()

    def clear(self) -> None:
        """Forget everything held in memory: the roadmap, the HMS, the query and the learned
        network. A store file keeps its content; it is read again at once (its roadmap reloaded,
        not regrown). A prebuilt ``AHMPOptions.roadmap`` is adopted again."""
        super().clear()
        self.roadmap = None
        self._prm = None
        self._lazy = False
        self._builder = None
        self._validity = None
        self.hms = HeuristicMotionSpace(self.dim, self.options.alpha)
        self.belief = BayesianNetwork(self.belief.options)
        self._clearance.clear()
        self._connection_cache.clear()
        self._validity_cache.clear()
        self._reuse_costs.clear()
        self.map_repair.clear()
        self._edge_costs = None
        self._start = self._goal = None
        self.history.clear()
        self.last_result = None
        if self._store is not None:
            self._store.close()
            self._store = None
        if self.options.store is not None:
            self._open_store()
        elif self.options.roadmap is not None:
            self.use_roadmap(self.options.roadmap)
        self._prepare_now()  # not in the next solve's time (OMPL's Benchmark clears before each run)

    def setup(self) -> None:
        """OMPL's configuration step (``SimpleSetup.setup``, ``Benchmark``'s "configuring
        planners"): also waits until the compiled search is loaded and the roadmap's k-d tree
        built (both started in the background after the first query on a roadmap), so that no timed
        solve pays for them."""
        super().setup()
        self._prepare_now()

    def _prepare_now(self) -> None:
        """The compiled search and the roadmap's k-d tree, ready now (waits for a background
        preparation that is still running)."""
        self._unprepared = None
        search.warm()
        if self.roadmap is not None:
            self.roadmap.prepare()
        if self._motions is not None:
            self._motions.prepare()
        if self._screen is not None and self.options.use_belief:
            self._screen.prepare()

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
        """Tell the planner the world changed (plain OMPL problems; with a planning context the
        scene's world moves, so its collision caches are rebuilt too): cached edges, connections
        and primitives are re-validated before use."""
        self.world.invalidate()

    def prepare(self) -> None:
        """Do now, between queries, the one-off work the current world needs, so that the next
        answer pays none of it: the compiled search and the roadmap's k-d tree, the collision
        geometry, free-space certificate and clearance bound of the current scene version, and
        the re-validation of every cached motion (those that collide now are dropped).

        With the network on, the cached motions whose clearance feature is not measured in this
        world are measured too (otherwise the first decision that needs one measures it: ~1 ms
        for a path of ~60 samples).

        OMPL's ``setup()`` does the first part once; call this after changing the scene (or
        after :meth:`invalidate`), e.g. while the robot executes the previous motion. Without it
        the first answer after a change does this work itself (tens of milliseconds)."""
        self._prepare_now()
        world = self.world.version
        if self.options.use_hms:
            stale = [prim for prim in self.hms if prim.world_version != world]
            bad = [prim.pid for prim in stale if not self._primitive_valid(prim, world)]
            for pid in bad:
                self._drop(pid)
            if self.options.use_belief and self._clearance.available:
                for prim in self.hms:
                    self._features(prim)  # measured only where not known in this world
        self._flush()  # the re-validated motions' new world, in the store now rather than with the next answer

    def ensure_roadmap(
        self, ptc: Callable[[], bool] | None = None, progress: Callable[[int, int], None] | None = None,
        executor: Executor | None = None,
    ) -> Roadmap:
        """Build the roadmap (the batched builder; OMPL's PRM growth where it does not apply) to
        ``max_samples`` unless it is complete or was loaded from the store.

        A build stopped by ``ptc`` resumes on the next call where it stopped (its milestones and
        edges kept, the seeded sampler's stream continued), so repeated short solves continue
        the build instead of restarting it; the partial roadmap answers queries meanwhile.
        ``executor`` validates the blocks of a batched build
        (:func:`~ahmp_ompl.roadmap.batch.build_roadmap_batched`: a thread pool's ``map``, or
        worker processes / Ray actors, :mod:`ahmp_ompl.roadmap.shard`); the roadmap is the same.
        """
        if self.roadmap is not None and (self.roadmap.complete or self.roadmap is self.options.roadmap):
            return self.roadmap
        self._require_si_setup()
        t0 = time.perf_counter()
        roadmap = self._grow(self.options.max_samples, ptc, progress, executor)
        logger.info(
            "%s: roadmap of %d milestones, %d edges in %.2f s%s",
            self.getName(), roadmap.n_vertices, roadmap.n_edges, time.perf_counter() - t0,
            "" if roadmap.complete else " (stopped early; the next solve continues it)",
        )
        if self._store is not None:  # a partial roadmap too: the next process resumes it
            self._store.save_roadmap(roadmap, self._roadmap_meta())
        return roadmap

    @property
    def clearance(self) -> ClearanceOracle:
        """The clearance oracle of this planner's cost models and path features (memoized per world)."""
        return self._clearance

    def roadmap_validity(self) -> RoadmapValidity | None:
        """The roadmap's edge and vertex flags in the current world (carried across a map update,
        fresh unknown flags after any other change; trusted in the world it was built in), or
        ``None`` without a roadmap."""
        if self._validity is None:
            return None
        return self._validity_for(self.world.version)

    @property
    def roadmap_mode(self) -> str:
        """``"lazy"`` when the roadmap's edges are checked as searches use them (a lazy build, or
        a lazy roadmap from the store), else ``"eager"``."""
        return "lazy" if self._lazy else "eager"

    @property
    def prm(self) -> og.PRM | None:
        """OMPL's PRM holding the roadmap's graph, for callers that want OMPL's own queries on
        it. AHMP never creates one itself: a roadmap built in batches is replayed into a new
        ``og.PRM`` here, on first access (no collision check; ~2 s at 30k milestones on the
        UVMS); the PRM passed to :meth:`use_roadmap` otherwise, or the one that grew the roadmap
        where OMPL's growth was used. ``None`` for a roadmap loaded from a store or adopted without one."""
        prm = self._prm
        return prm.prm if isinstance(prm, RoadmapBuilder) else prm

    def use_roadmap(
        self, roadmap: Roadmap, prm: og.PRM | RoadmapBuilder | None = None, *, edges_checked: bool = True
    ) -> None:
        """Adopt an existing roadmap valid in the current world (e.g. one shared with OMPL's PRM
        in a benchmark, or built by another AHMP instance on the same problem); the HMS is kept.
        ``prm``: the ``og.PRM`` holding it, or the builder that replays one when :attr:`prm` is
        first read (``None``: :attr:`prm` is ``None``).
        ``edges_checked=False`` for a lazy roadmap (:func:`~ahmp_ompl.roadmap.lazy_builder.build_lazy_roadmap`:
        valid milestones, unchecked edges, each checked when a search first uses it)."""
        if roadmap.dim != self.dim:
            raise OptionsError(f"roadmap has dimension {roadmap.dim}, the problem {self.dim}")
        self._builder = None
        self._install_roadmap(roadmap, prm, trusted_in=self.world.version, edges_checked=edges_checked)

    def query(
        self,
        start: Sequence[float] | np.ndarray,
        goal: Sequence[float] | np.ndarray,
        *,
        observation: Observation | None = None,
        ptc: Callable[[], bool] | None = None,
        objective: ob.OptimizationObjective | None = None,
    ) -> QueryResult:
        """Answer one query (the phases in the module docstring); never raises on a plain
        'not solved' — see :attr:`QueryResult.status`. Without ``ptc`` the roadmap grows past
        ``max_samples`` at most to ``max_milestones``."""
        t0 = time.perf_counter()
        self._require_si_setup()
        obs = observation if observation is not None else self.observation
        s = self._check_config(start, "start")
        g = self._check_config(goal, "goal")
        start_ok, goal_ok = self._valid(s), self._valid(g)
        checks0 = self._checks()  # spent past the start and goal checks
        if not start_ok:
            res = QueryResult(status=Status.INVALID_START)
        elif not goal_ok:
            res = QueryResult(status=Status.INVALID_GOAL)
        else:
            cap = self.options.max_milestones
            if ptc is None:
                unbounded = UNBOUNDED_QUERY_GROWTH * self.options.max_samples
                cap = unbounded if cap is None else min(cap, unbounded)
            res = self._answer(s, g, obs, ptc if ptc is not None else (lambda: False), objective, cap)
        res = replace(res, time_s=time.perf_counter() - t0, checks=self._checks() - checks0)
        self.history.append(res)
        self._flush()
        if self._unprepared is not None:  # ready for the next queries' searches
            _prepare_in_background(self._unprepared, self._motions, self._screen if self.options.use_belief else None)
            self._unprepared = None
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
        obs = observation if observation is not None else self.observation
        seen, features = self.map_repair.evidence(prim, obs, self._features(prim))  # as it was asked
        self.belief.update(seen, features, bool(success), tracking_error=tracking_error)
        self.hms.record_outcome(prim, bool(success))
        if self._store is not None:
            self._store.outcome(prim, outcome_record(prim, success, obs, tracking_error))
        self._flush(belief=True)

    def primitive_uncertainty(self, prim: Primitive, observation: Observation | None = None) -> float:
        """U_i = 1 - P(success | E, features of M_i)."""
        obs = observation if observation is not None else self.observation
        obs, features = self.map_repair.evidence(prim, obs, self._features(prim))
        return float(self.belief.uncertainty(obs, features))

    def export_planner_data(self, data: ob.PlannerData) -> None:
        """Fill an ``ob.PlannerData`` with the roadmap: vertex tag 1 marks highway nodes, 0 the
        others; both edge directions with their lengths as ``ob.Cost``; the last query's start
        and goal are added as start/goal vertices joined to their roadmap connections."""
        if self.roadmap is None:
            return
        self._require_si_setup()
        rm = self.roadmap
        highway = set(self.hms.highway_nodes.tolist())
        keep: list[ob.State] = []  # PlannerData keeps state pointers until it copies them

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
                for vid, c in self._connections(q, rev, self.world.version):
                    data.addEdge(idx, ids[vid], ob.PlannerDataEdge(), ob.Cost(c))
                    data.addEdge(ids[vid], idx, ob.PlannerDataEdge(), ob.Cost(c))
        data.decoupleFromPlanner()
        keep.clear()

    def save(self) -> None:
        """Write everything to the store now (no-op without a store)."""
        if self._store is not None:
            self._store.save_all(self.roadmap, self._roadmap_meta(), self.hms, self.belief)

    def close(self) -> None:
        """Flush and close the store."""
        if self._store is not None:
            self.save()
            self._store.close()
            self._store = None

    # ================================================================== the algorithm
    def _answer(
        self, s: np.ndarray, g: np.ndarray, obs: Observation, stop: Callable[[], bool], objective: Any,
        growth_cap: int | None,
    ) -> QueryResult:
        qc = self._query_context(obs, objective, stop, growth_cap)
        reused, caution, stale = self._reuse(s, g, qc)
        if reused is not None:
            return reused
        opts = self.options
        wu = max(opts.w_uncertainty, opts.caution_weight) if caution else opts.w_uncertainty
        if wu != qc.cost.w_uncertainty:  # the cautious cost; else the reuse phase's model serves on
            qc = qc.with_cost(self._cost_model(obs, objective, wu, qc.world))
        direct = self._direct(s, g, qc)
        if direct is not None:
            return direct
        if self.roadmap is None and stop():  # no budget left to grow a first roadmap (e.g. solve(0.0))
            return QueryResult(status=Status.TIMEOUT)
        if self.roadmap is None or not self.roadmap.complete:
            self.ensure_roadmap(ptc=stop)
            if stop():  # the budget went into growing the roadmap: kept, the next solve continues it
                return QueryResult(status=Status.TIMEOUT)
        # a cached motion chosen under other evidence is not repeated as a highway either: plan afresh
        highway, expansions = (None, 0) if stale else self._highway(s, g, qc)
        if highway is not None:
            return highway
        if expansions and stop():
            return QueryResult(status=Status.TIMEOUT, expansions=expansions)
        return self._search_phase(s, g, qc, expansions)

    def _query_context(
        self, obs: Observation, objective: Any, stop: Callable[[], bool], growth_cap: int | None
    ) -> QueryContext:
        """The query's context: the world version read once, the cost model under the
        options' uncertainty weight (the reuse phase's; a cautious query replaces it)."""
        world = self.world.version
        cost = self._cost_model(obs, objective, self.options.w_uncertainty, world)
        return QueryContext(world=world, cost=cost, stop=stop, objective=objective, growth_cap=growth_cap)

    def _reuse(self, s: np.ndarray, g: np.ndarray, qc: QueryContext) -> tuple[QueryResult | None, bool, bool]:
        """Phase 2, exact reuse. Returns the answer (or ``None``), whether no cached motion clears
        the success floor (the next phases then search with caution), and whether cached motions
        were passed over because they were chosen under another decision context (the highway
        phase is then skipped too).

        A cached motion is repeated without search only where a fresh plan would choose it
        again: it was planned under this query's decision context (:meth:`_decision_key`: the
        discretised evidence and the network's state), so the same cost model preferred it — in
        calm water the short motion, in a strong current the safe detour, each answered from
        memory once seen. A motion chosen under another context is not repeated: the query is
        planned afresh, under the cost model of the evidence now; so is one without a context
        (from a store written before contexts were kept: chosen under unknown conditions). The
        contexts are kept in the experience store, so a new process repeats a motion under the
        conditions it was chosen under only. Among the reusable ones the lowest cost under this
        query's cost model wins."""
        opts = self.options
        if not (opts.use_hms and len(self.hms)):
            return None, False, False
        matches = self.hms.find_exact_all(s, g, opts.goal_tolerance)
        if not matches:
            return None, False, False
        obs, world, cost = qc.observation, qc.world, qc.cost
        key = self._decision_key(cost)
        candidates = []
        stale = False
        p_ok: dict[int, float] = {}  # asked only where it decides (a path's clearance on first use)

        def p_success(prim: Primitive) -> float:
            if prim.pid not in p_ok:
                p_ok[prim.pid] = 1.0 - self.primitive_uncertainty(prim, obs) if opts.use_belief else 1.0
            return p_ok[prim.pid]

        for prim, rev in matches:
            # a motion is repeated only under the decision context a search chose it in; one
            # chosen under other or unknown conditions (a store written before contexts were
            # kept) is planned afresh, and that plan records its context
            if key not in prim.chosen_under:
                logger.debug("cached primitive %d was chosen under %s evidence: planning afresh", prim.pid,
                             "other" if prim.chosen_under else "unknown")
                stale = True
                continue
            path = prim.waypoints[::-1].copy() if rev else prim.waypoints.copy()
            path[0], path[-1] = s, g
            candidates.append((self._reuse_cost(prim, rev, path, cost), prim.pid, prim, path))
        for path_cost, _, prim, path in sorted(candidates, key=lambda t: (t[0], t[1])):
            if not self._primitive_valid(prim, world):
                self._drop(prim.pid)
                continue
            self.hms.use(prim)
            details = {"p_success": p_ok[prim.pid]} if prim.pid in p_ok else {}
            return QueryResult(
                status=Status.EXACT_SOLUTION, source=Source.REUSE, path=path, cost=path_cost,
                primitive_id=prim.pid, details=details,
            ), False, False
        likely = any(p_success(prim) >= opts.success_floor for prim, _ in matches)
        return None, not likely, stale

    def _reuse_cost(self, prim: Primitive, rev: bool, path: np.ndarray, cost: CostModel) -> float:
        """``cost.path(path)`` of a cached motion repeated as ``path``; under path length it is
        kept per motion and direction for the query ends it was computed for (a repeated query
        asks it again with the same ends and the same weight)."""
        if cost.kind != "length":
            return cost.path(path)
        ends = path[0].tobytes() + path[-1].tobytes()
        key = (prim.pid, rev)
        hit = self._reuse_costs.get(key)
        if hit is not None and hit[0] is prim and hit[1] == cost.weights.w_distance and hit[2] == ends:
            return hit[3]
        value = cost.path(path)
        if len(self._reuse_costs) >= REUSE_COSTS_KEPT:
            self._reuse_costs.clear()
        self._reuse_costs[key] = (prim, cost.weights.w_distance, ends, value)
        return value

    def _decision_key(self, cost: CostModel) -> tuple[int, ...]:
        """What a fresh plan's choice depends on besides the query and the world: the network's
        discretised evidence (current, visibility, station-keeping states) and, under it, the
        search cost's risk per clearance bin, -ln P(success | evidence, clearance)
        (:meth:`CostModel.risk_table`, what the search weighs), in steps of :data:`DECISION_RISK_STEP`;
        ``()`` when the network takes no part in the planning.

        An outcome recorded under other evidence, or one that leaves these three numbers where
        they were, does not change what a search would choose here, so it does not stop the
        exact reuse of the motions chosen under this evidence; an outcome that moves them does
        (the choice is then made again). A motion chosen in a strong current keeps another key
        than calm water's (the evidence differs), so it is never repeated in calm water."""
        if not (self.options.use_belief or self.options.w_uncertainty):
            return ()
        obs = cost.observation
        # the network changes only by recorded outcomes (BayesianNetwork.update counts them), so
        # the key is kept per evidence, network object and outcome count: a repeated query's
        # reuse and caching do not ask the network for the same three risks again
        memo = self._decision_memo
        if (memo is not None and memo[0] is self.belief and memo[1] == self.belief.num_outcomes
                and memo[2] == obs):
            return memo[3]
        o = self.belief.options
        key = (
            bisect.bisect_right(o.current_thresholds, obs.current_speed),
            bisect.bisect_right(o.visibility_thresholds, obs.visibility),
            bisect.bisect_right(o.skerr_thresholds, obs.station_keeping_error),
            *(int(round(float(r) / DECISION_RISK_STEP)) for r in cost.risk_table()),
        )
        self._decision_memo = (self.belief, self.belief.num_outcomes, obs, key)
        return key

    def _direct(self, s: np.ndarray, g: np.ndarray, qc: QueryContext) -> QueryResult | None:
        """Phase 3: where a valid straight motion is optimal (path length, or a composite cost of
        norms without the uncertainty term: :attr:`CostModel.straight_is_optimal`): no search."""
        if not qc.cost.straight_is_optimal or not self._motion_ok(s, g):
            return None
        return self._solved(Source.DIRECT, np.vstack([s, g]), np.array([-1, -1], dtype=np.int64), qc)

    def _highway(self, s: np.ndarray, g: np.ndarray, qc: QueryContext) -> tuple[QueryResult | None, int]:
        """Phase 4: via one cached primitive, entered near s and left near g. Returns the answer
        (or ``None``) and the A* expansions spent."""
        opts = self.options
        if not (opts.use_hms and len(self.hms)) or self.roadmap is None:
            return None, 0
        ramp = self._select_ramp(s, g, qc)
        if ramp is None:
            return None, 0
        seg_q, seg_v = self.hms.segment(ramp.pid, ramp.i_on, ramp.i_off)
        straight = self._straight_ramps(s, g, seg_q[0], seg_q[-1], ramp, qc.cost)
        first = self._ramp(s, seg_q[0], ramp.on_vertex, True, qc, straight[0])
        if first is None:
            return None, 0
        second = self._ramp(g, seg_q[-1], ramp.off_vertex, False, qc, straight[1])
        if second is None:
            return None, first[2]
        # first ends at the on-ramp waypoint, second starts at the off-ramp waypoint
        path = np.vstack([first[0][:-1], seg_q, second[0][1:]])
        vids = np.concatenate([first[1][:-1], seg_v, second[1][1:]]).astype(np.int64)
        path, vids = _dedupe(path, vids)
        details = {"on_ramp": ramp.on_vertex, "off_ramp": ramp.off_vertex, "via_primitive": ramp.pid}
        # shortened at its two corners only: the motions of each ramp and a few segment waypoints
        corners = (len(first[0]) - 1 + CORNER_WAYPOINTS, len(second[0]) - 1 + CORNER_WAYPOINTS)
        return self._solved(Source.HIGHWAY, path, vids, qc, first[2] + second[2], details, corners), 0

    def _select_ramp(self, s: np.ndarray, g: np.ndarray, qc: QueryContext) -> Any:
        """The off-ramp choice over primitives valid in the query's world and, with the network on, likely
        enough to succeed under ``obs`` (the success floor of exact reuse: a motion refused for
        reuse is not repeated as a highway either). The HMS is not changed while it is scanned:
        primitives that fail re-validation are dropped after the scan.

        The network is asked a candidate's exact P(success) only where it decides, and a path's
        clearance is measured only where the network's answer depends on it: the uncertainty of
        a path whose clearance is not measured yet is bounded over the clearance states it can
        still be in (:meth:`_uncertainty_bounds`); where that leaves one value (most highway
        paths: they run along a measured path's tight segment), it is the exact uncertainty."""
        assert self.roadmap is not None
        opts = self.options
        obs, world = qc.observation, qc.world
        verdicts: dict[int, bool] = {}
        bounds: dict[int, tuple[float, float]] = {}

        def unc_bounds(prim: Primitive) -> tuple[float, float]:
            if prim.pid not in bounds:
                bounds[prim.pid] = self._uncertainty_bounds(prim, obs, world)
            return bounds[prim.pid]

        def unc(prim: Primitive) -> float:
            if not opts.use_belief:
                return 0.0
            lo, hi = unc_bounds(prim)
            return lo if lo == hi else self.primitive_uncertainty(prim, obs)

        def usable(prim: Primitive) -> bool:
            if opts.use_belief:
                lo, hi = unc_bounds(prim)
                if 1.0 - lo < opts.success_floor:  # below the floor in every clearance state
                    return False
                if 1.0 - hi < opts.success_floor and 1.0 - unc(prim) < opts.success_floor:
                    return False
            if prim.pid not in verdicts:
                verdicts[prim.pid] = self._primitive_valid(prim, world)
            return verdicts[prim.pid]

        ramp = self.hms.select_offramp(
            self.roadmap.vertices, s, g, tau=opts.tau, lam=opts.lam if opts.use_belief else 0.0,
            uncertainty=unc, usable=usable, uncertainty_bounds=unc_bounds if opts.use_belief else None,
        )
        for pid, ok in verdicts.items():
            if not ok:
                self._drop(pid)
        return ramp

    def _uncertainty_bounds(self, prim: Primitive, obs: Observation, world: int) -> tuple[float, float]:
        """``(lo, hi)`` around :meth:`primitive_uncertainty` of ``prim`` under ``obs``, without
        measuring its clearance: exact when the clearance is known, else the extremes over the
        network's clearance states the path can be in (what the measurement could give). The
        path's clearance is at most that of any of its samples measured already (a highway path
        shares the samples of the path it runs along: :meth:`ClearanceOracle.known_upper`), so
        the states above that value's are left out; the network sees the clearance only through
        its state, so one state left is the exact answer."""
        if not self._clearance.available or self._clearance_known(prim, world):
            u = self.primitive_uncertainty(prim, obs)
            return u, u
        thresholds = self.belief.options.clearance_thresholds
        top = bisect.bisect_right(thresholds, self._clearance_upper(prim, world))
        seen, features = self.map_repair.evidence(prim, obs, PathFeatures(prim.length, math.inf, prim.duration))
        us = [float(self.belief.uncertainty(seen, PathFeatures(features.length, c, features.duration)))
              for c in _clearance_states(thresholds) if bisect.bisect_right(thresholds, c) <= top]
        return min(us), max(us)

    def _clearance_upper(self, prim: Primitive, world: int) -> float:
        """:meth:`ClearanceOracle.known_upper` of ``prim``'s path in ``world`` (m), kept per path
        and world once finite (it only tightens as more samples are measured: a kept value stays
        an upper bound)."""
        hit = self._clearance_uppers.get(prim.pid)
        if hit is not None and hit[0] == world and hit[1] is prim:
            return hit[2]
        # below the network's lowest clearance threshold the state is settled: no tighter bound needed
        value = self._clearance.known_upper(prim.waypoints, world,
                                            min(self.belief.options.clearance_thresholds, default=-math.inf))
        if math.isfinite(value):
            if len(self._clearance_uppers) >= CLEARANCE_UPPER_KEPT:
                self._clearance_uppers.clear()
            self._clearance_uppers[prim.pid] = (world, prim, value)
        return value

    def _clearance_known(self, prim: Primitive, world: int) -> bool:
        """True when ``prim``'s clearance feature holds in ``world`` (no measurement needed)."""
        return not math.isnan(prim.min_clearance) and self._clearance.settled(prim.min_clearance, world)

    def _search_phase(self, s: np.ndarray, g: np.ndarray, qc: QueryContext, expansions: int) -> QueryResult:
        """Phase 5: full A* on the roadmap, growing it while start and goal are not connected."""
        cost, stop = qc.cost, qc.stop
        grown = 0
        while True:
            assert self.roadmap is not None
            res = self._search_widening(s, g, qc)
            expansions += res.expansions
            if res.found or res.stopped or stop():
                break
            added = self._grow_past(stop, qc.growth_cap)
            if added == 0:
                break
            grown += added
        details = {"grown": grown} if grown else {}
        # under a composite cost the straight motion is a candidate too (not optimal by default)
        direct_cost = math.inf
        if cost.kind == "composite" and not res.stopped and self._motion_ok(s, g):
            direct_cost = cost.path(np.vstack([s, g]))
        if not res.found and not math.isfinite(direct_cost):
            return QueryResult(status=Status.TIMEOUT, expansions=expansions, details=details)
        path_cost = math.inf
        if res.found:
            assert res.path is not None and self.roadmap is not None
            ids = list(res.path)
            path = np.vstack([s[None, :], self.roadmap.vertices[ids], g[None, :]])
            vids = np.array([-1, *ids, -1], dtype=np.int64)
            path, vids = _dedupe(path, vids)
            path_cost = cost.path(path)
        source = Source.SEARCH
        if direct_cost <= path_cost:
            path, vids, source = np.vstack([s, g]), np.array([-1, -1], dtype=np.int64), Source.DIRECT
        return self._solved(source, path, vids, qc, expansions, details)

    def _search_widening(self, s: np.ndarray, g: np.ndarray, qc: QueryContext) -> SearchResult:
        """A* from ``s`` to ``g`` through their ``connect_k`` nearest vertices; where that gives
        no valid connection or no path (on a lazy roadmap: none within
        :data:`LAZY_NARROW_ROUNDS` re-validation rounds), once more through their
        ``connect_fallback_k`` nearest (the verdicts of the first try are kept)."""
        k = self.options.connect_k
        wide = self.options.connect_fallback_k
        starts, goals = self._conn(s, False, qc), self._conn(g, True, qc)
        if wide is None or wide <= k:
            return self._search(starts, goals, qc)
        if starts and goals:
            res = self._search(starts, goals, qc, narrow=True)
            if res.found or res.stopped or qc.stop():
                return res
        else:
            res = SearchResult(None, math.inf, 0, False)
        logger.debug("%s: %d nearest connections gave no path; trying %d", self.getName(), k, wide)
        again = self._search(self._conn(s, False, qc, wide), self._conn(g, True, qc, wide), qc)
        return replace(again, expansions=again.expansions + res.expansions)

    def _solved(
        self, source: Source, path: np.ndarray, vids: np.ndarray, qc: QueryContext,
        expansions: int = 0, details: dict[str, Any] | None = None, corners: tuple[int, int] | None = None,
    ) -> QueryResult:
        cost = qc.cost
        path, vids = self._shorten(path, vids, cost, corners)  # returned as cached: a primitive names this path
        pid = self._cache(path, vids, qc.world)
        if pid is not None:  # remember under which context this motion was chosen (see _reuse)
            key = self._decision_key(cost)
            prim = self.hms.primitives[pid]
            chosen = {k for k in prim.chosen_under if k[:3] != key[:3]} | {key}  # the latest per evidence
            if chosen != prim.chosen_under:  # the store keeps it: a new process repeats it only here
                self.hms.update(prim, chosen_under=chosen)
        return QueryResult(
            status=Status.EXACT_SOLUTION, source=source, path=path, cost=cost.path(path), expansions=expansions,
            primitive_id=pid, details=details or {},
        )

    def _shorten(
        self, path: np.ndarray, vids: np.ndarray, cost: CostModel, corners: tuple[int, int] | None = None,
    ) -> tuple[np.ndarray, np.ndarray]:
        """``path`` shortened under the query's cost with the planner's own motion check
        (``AHMPOptions.shorten``; :func:`ahmp_ompl.shortening.shorten`): a shortcut that would
        raise the cost (a safe detour under the network's uncertainty) is not taken.

        ``corners``: ``(head, tail)`` motions at the path's start and end that are new (a highway
        path's ramps and the first segment waypoints, :data:`CORNER_WAYPOINTS`): only those two
        stretches are shortened, the cached segment between them (shortened when it was cached)
        is kept; the whole path when the stretches meet."""
        opts = self.options
        if not opts.shorten or len(path) <= 2 or not self._certified_motions():
            return path, vids
        vehicle = set(self._vehicle_joints(self.context))
        mask = None
        if vehicle:
            assert self.context is not None
            mask = np.array([n in vehicle for n in self.context.robot.joint_names], dtype=bool)
        sopts = ShortenOptions(shortcuts=opts.shortcuts, seed=opts.seed or 0)

        def run(pts: np.ndarray, ids: np.ndarray, how: ShortenOptions) -> tuple[np.ndarray, np.ndarray]:
            out = shorten(pts, self._motion_ok, cost.path, vehicle=mask, vertex_ids=ids, options=how)
            return out.path, out.vertex_ids

        if corners is None:
            return run(path, vids, sopts)
        # a corner: its straight cut and its dropped waypoints (no random shortcuts: in a few
        # waypoints those mostly retry what dropping one waypoint tried)
        cut = ShortenOptions(shortcuts=0, seed=sopts.seed)
        if corners[0] + corners[1] >= len(path) - 1:
            return run(path, vids, cut)
        h, m = corners[0], len(path) - 1 - corners[1]  # head path[:h + 1], tail path[m:]
        head, head_ids = run(path[:h + 1], vids[:h + 1], cut)
        tail, tail_ids = run(path[m:], vids[m:], cut)
        new = np.vstack([head, path[h + 1:m], tail])
        new_ids = np.concatenate([head_ids, vids[h + 1:m], tail_ids]).astype(np.int64)
        return (new, new_ids) if cost.path(new) <= cost.path(path) else (path, vids)

    def _certified_motions(self) -> bool:
        """Motion checks are certified (the batched checks of a planning context on this problem,
        whose checker bounds the step by the distance to collision). A plain OMPL problem's
        checks sample states at the validity resolution and can clip an obstacle's corner between
        two samples; shortcuts run along obstacles, where that happens, so such paths are not
        shortened."""
        return (self._motions is not None and self.context is not None
                and getattr(self.context.checker, "certified_step", None) is not None)

    def _straight_ramps(
        self, s: np.ndarray, g: np.ndarray, on: np.ndarray, off: np.ndarray, ramp: Any, cost: CostModel
    ) -> tuple[bool | None, bool | None]:
        """Validity of the straight on-ramp s -> ``on`` and off-ramp ``off`` -> g where
        :meth:`_ramp` would try them, both checked in one batch (one certificate call instead of
        two); ``None`` where a ramp is not joined straight first or the batch is not available."""
        tries = [cost.straight_is_optimal or ramp.on_vertex < 0, cost.straight_is_optimal or ramp.off_vertex < 0]
        if self._motions is None or not all(tries):
            return None, None
        ok = self._motions.valid(np.vstack([s, off]), np.vstack([on, g]))
        return bool(ok[0]), bool(ok[1])

    def _ramp(
        self, q: np.ndarray, w: np.ndarray, vertex: int, onto: bool, qc: QueryContext,
        straight: bool | None = None,
    ) -> tuple[np.ndarray, np.ndarray, int] | None:
        """Join configuration ``q`` to the highway waypoint ``w`` (roadmap vertex ``vertex``, or
        -1 for a primitive's exact end): ``onto`` q -> w, else w -> q. Returns the joining
        waypoints (ordered along the motion, both ends included), their vertex ids and the A*
        expansions spent, or ``None``.

        For path length a valid straight motion is optimal and costs one motion check instead of
        connecting ``q`` to its roadmap neighbours; an end configuration is joined only that way.
        ``straight``: that motion's validity when it was checked already (:meth:`_straight_ramps`).
        """
        assert self.roadmap is not None
        a, b = (q, w) if onto else (w, q)
        if (qc.cost.straight_is_optimal or vertex < 0) and (self._motion_ok(a, b) if straight is None else straight):
            ids = np.array([-1, vertex] if onto else [vertex, -1], dtype=np.int64)
            return np.vstack([a, b]), ids, 0
        if vertex < 0:
            return None
        if onto:
            res = self._search(self._conn(q, False, qc), [(vertex, 0.0)], qc)
        else:
            res = self._search([(vertex, 0.0)], self._conn(q, True, qc), qc)
        if not res.found:
            return None
        assert res.path is not None
        verts = self.roadmap.vertices[list(res.path)]
        ids = np.array(res.path, dtype=np.int64)
        if onto:
            return np.vstack([q[None, :], verts]), np.concatenate([[-1], ids]).astype(np.int64), res.expansions
        return np.vstack([verts, q[None, :]]), np.concatenate([ids, [-1]]).astype(np.int64), res.expansions

    # ------------------------------------------------------------------ search
    def _search(
        self, starts: list[tuple[int, float]], goals: list[tuple[int, float]], qc: QueryContext,
        narrow: bool = False,
    ) -> SearchResult:
        """A* under the query's cost with lazy re-validation in a world the roadmap was not grown
        in. ``narrow``: a first try that a wider one follows if it fails (on a lazy roadmap it
        gets :data:`LAZY_NARROW_ROUNDS` rounds instead of as many as it needs)."""
        assert self.roadmap is not None
        cost = qc.cost
        rounds = (LAZY_NARROW_ROUNDS if narrow else None) if self._lazy else MAX_LAZY_ROUNDS
        return lazy_astar(
            self.roadmap, self._validity_for(qc.world), starts, goals, edge_cost=self._edge_cost_array(cost),
            heuristic_scale=cost.heuristic_scale, stop=qc.stop, state_valid=self._valid, motion_valid=self._motion_ok,
            motions_valid=None if self._motions is None else self._motions.valid,
            max_rounds=rounds,
        )

    # ------------------------------------------------------------------ costs
    def _objective(self, pdef: ob.ProblemDefinition) -> Any:
        if not pdef.hasOptimizationObjective():
            return None
        obj = pdef.getOptimizationObjective()
        return None if type(obj).__name__ == "PathLengthOptimizationObjective" else obj

    def _cost_model(self, obs: Observation, objective: Any, w_uncertainty: float, world: int) -> CostModel:
        return CostModel(
            self._weights, w_uncertainty=w_uncertainty, objective=objective, belief=self.belief,
            observation=obs, clearance=self._clearance, world=world, to_state=self._to_state,
        )

    def _edge_cost_array(self, cost: CostModel) -> np.ndarray | None:
        """The per-edge costs of ``cost`` (the last array is kept while its inputs are the same)."""
        assert self.roadmap is not None
        key = cost.key(self.roadmap)
        if self._edge_costs is None or self._edge_costs[0] != key:
            self._edge_costs = (key, cost.edge_costs(self.roadmap))
        return self._edge_costs[1]

    def _conn(self, q: np.ndarray, reverse: bool, qc: QueryContext, k: int | None = None) -> list[tuple[int, float]]:
        """Roadmap connections of ``q`` (to its ``k`` nearest vertices; ``None``: ``connect_k``)
        with their cost under the query's cost model."""
        assert self.roadmap is not None
        return qc.cost.connections(q, self._connections(q, reverse, qc.world, k), self.roadmap, reverse)

    def _clearance_fn(self) -> Callable[[np.ndarray, float | None], float] | None:
        if self.context is None:
            return None
        checker = self.context.exact_checker
        links = self.options.clearance_links

        def fn(q: np.ndarray, cap: float | None, lower: np.ndarray | None = None) -> float:
            return float(checker.clearance(q, links, cap, lower))

        return fn

    def _clearance_screen(self) -> _ClearanceScreen | None:
        """The compiled clearance bound of the exact checker (certificate.ClearanceBound): clears
        the samples at least the cap from every obstacle without a distance query."""
        if self.context is None:
            return None
        return _ClearanceScreen(self.context.exact_checker, self.options.clearance_links)

    def _clearance_cap(self) -> float:
        """Clearances are measured up to what the network can tell apart (cost.clearance_cap)."""
        return clearance_cap(self.belief.options.clearance_thresholds, None if self.context is None else self.context.scene)

    # ------------------------------------------------------------------ HMS helpers
    def _features(self, prim: Primitive) -> PathFeatures:
        world = self.world.version
        # computed on first use (when caching with a store); again when carried from a world of a smaller cap
        if not self._clearance_known(prim, world):
            clear = self._clearance.path(prim.waypoints, prim.vertex_ids, self.roadmap, world)
            if self.hms.primitives.get(prim.pid) is not prim:  # dropped meanwhile: nothing to keep
                return PathFeatures(prim.length, clear, prim.duration)
            self.hms.update(prim, min_clearance=clear)
        return PathFeatures(prim.length, prim.min_clearance, prim.duration)

    def _cache(self, path: np.ndarray, vids: np.ndarray, world: int) -> int | None:
        """Cache a new path (valid in ``world``) as a primitive, or count a use of the same one."""
        if not self.options.cache_paths:
            return None
        for prim, rev in self.hms.find_exact_all(path[0], path[-1], self.options.goal_tolerance):
            same = prim.waypoints[::-1] if rev else prim.waypoints
            if same.shape == path.shape and np.allclose(same, path, atol=1e-9):
                self.hms.use(prim, world_version=world)
                return prim.pid
        path, vids = self.hms.primitive_arrays(path, vids)  # refused before the store is written
        # the values of np.diff and np.linalg.norm(steps, axis=1), without their wrappers' checks
        steps = path[1:] - path[:-1]
        delta = np.abs(steps)
        w = self._weights
        metrics = {
            "length": float(np.sqrt(np.add.reduce(steps * steps, axis=1)).sum()),
            "energy": float((delta @ w.energy).sum()),
            "duration": float((delta / w.velocity).max(axis=1).sum()) if len(delta) else 0.0,
        }
        created = time.time()
        pid = None
        if self._store is not None:  # the id comes from the store: unique across processes
            pid = self._store.add_primitive(
                {"waypoints": path, "vertex_ids": vids, **metrics, "min_clearance": math.nan, "world_version": world,
                 "uses": 1, "successes": 0, "failures": 0, "created": created},
                self.dim, self.options.alpha,
            )
        prim = self.hms.add(path, vids, **metrics, min_clearance=math.nan, world_version=world, pid=pid, uses=1,
                            created=created)
        if self._store is not None and self.options.use_belief:
            # a stored motion carries its clearance feature: a new process reusing it from the
            # store answers without measuring it (and without loading the clearance kernels)
            self._features(prim)
        return prim.pid

    def _primitive_valid(self, prim: Primitive, world: int) -> bool:
        """True when ``prim`` is valid in ``world`` (re-checked if it was validated in another).
        Does not change the HMS: the caller drops a primitive that fails."""
        if prim.world_version == world:
            return True
        carried = self.map_repair.carry_primitive(prim, world)
        if carried is not None:
            self.hms.update(prim, **carried)
            return True
        wp = prim.waypoints
        parts = self.map_repair.stale_parts(prim, world)  # after a map update: only the parts near it
        points = range(len(wp)) if parts is None else np.flatnonzero(parts[0]).tolist()
        segments = np.arange(len(wp) - 1) if parts is None else np.flatnonzero(parts[1])
        ok = all(self._valid(wp[i]) for i in points)
        if ok and len(segments):
            if self._motions is not None:  # the segments in one batch
                w = np.asarray(wp, dtype=float)
                ok = bool(self._motions.valid(w[segments], w[segments + 1]).all())
            else:
                ok = all(self._motion_ok(wp[i], wp[i + 1]) for i in segments.tolist())
        if ok:
            self.hms.update(prim, world_version=world, min_clearance=math.nan)  # obstacles moved: measure again
        return ok

    def _drop(self, pid: int) -> None:
        if pid in self.hms.primitives:
            logger.info("%s: cached primitive %d collides in the changed world; dropped", self.getName(), pid)
            self.hms.remove(pid)
            if self._store is not None:
                self._store.dropped(pid)

    # ------------------------------------------------------------------ roadmap and its world
    def _grow(
        self, target: int, ptc: Callable[[], bool] | None, progress: Callable[[int, int], None] | None = None,
        executor: Executor | None = None,
    ) -> Roadmap:
        """Build the roadmap to ``target`` milestones (or until ``ptc``) and install it.

        The batched builder (:mod:`ahmp_ompl.roadmap.batch`) is the one construction path: a
        first build, a partial roadmap resumed (stopped, interrupted, from the store) and growth
        past ``max_samples`` all continue in bulk from the current roadmap, and no ``og.PRM`` is
        created (it is replayed from the roadmap when :attr:`prm` is asked for). Only where the
        batched builder does not apply (a plain OMPL problem, OMPL's sampler, no fixed seed, a
        robot or scene the certificate does not model) does OMPL's PRM grow the roadmap."""
        world = self.world.version
        if self.options.roadmap_mode == "lazy":
            return self._build_lazy(target, ptc, progress)
        current = self._builder.roadmap if self._builder is not None else None
        resume = current if current is not None and current.n_vertices else None
        batched = self._batched_builder(target, ptc, progress, executor, resume=resume)
        if batched is not None:
            self._builder = batched
            roadmap = batched.roadmap
            assert roadmap is not None
        else:
            if self._builder is None:
                self._builder = RoadmapBuilder(self._si, self.options.roadmap_options())
            elif executor is not None:
                logger.info("%s: no batched build for this roadmap; it grows in this process", self.getName())
            with self._batched():
                roadmap = self._builder.grow(ptc=ptc, progress=progress, target=target)
        self._install_roadmap(roadmap, self._builder, trusted_in=world, grown=True)
        return roadmap

    def _build_lazy(
        self, target: int, ptc: Callable[[], bool] | None, progress: Callable[[int, int], None] | None
    ) -> Roadmap:
        """Build the lazy roadmap (:mod:`ahmp_ompl.roadmap.lazy_builder`; milestones checked, edges not)
        and install it; a partial one (stopped by ``ptc``) is built again by the next call."""
        from ..roadmap.lazy_builder import build_lazy_roadmap  # noqa: PLC0415 - numba: not at import
        from ..space import PlanningContext  # noqa: PLC0415

        ctx = self.context
        if not isinstance(ctx, PlanningContext) or ctx.si is not self._si:
            raise OptionsError("AHMPOptions.roadmap_mode 'lazy' needs a planning context on this problem "
                               "(make_ahmp / load_problem); use 'eager' on a plain OMPL problem")
        world = self.world.version
        roadmap = build_lazy_roadmap(ctx, self.options.roadmap_options(), target=target, ptc=ptc, progress=progress)
        self._builder = None
        self._install_roadmap(roadmap, None, trusted_in=world, edges_checked=False)
        return roadmap

    def _grow_past(self, stop: Callable[[], bool], cap: int | None) -> int:
        """Grow the roadmap past ``max_samples`` by one round (start and goal not connected).
        Returns the milestones added (0 when it cannot grow: a roadmap adopted without its
        builder, OMPL's unseeded sampler, or the cap ``cap``)."""
        rm = self.roadmap
        if rm is None or self._builder is None or self._builder.options.sampler != "seeded":
            return 0
        target = rm.n_vertices + max(GROWTH_MIN_MILESTONES, int(GROWTH_FRACTION * rm.n_vertices))
        if cap is not None:
            target = min(target, cap)
        if target <= rm.n_vertices:
            return 0
        grown = self._grow(target, stop)
        logger.info("%s: start and goal not connected; roadmap grown to %d milestones", self.getName(), grown.n_vertices)
        if self._store is not None:  # primitives on the new vertices must find them in the store
            self._store.save_roadmap(grown, self._roadmap_meta())
        return grown.n_vertices - rm.n_vertices

    def _batched_builder(
        self, target: int, ptc: Callable[[], bool] | None, progress: Callable[[int, int], None] | None,
        executor: Executor | None = None, resume: Roadmap | None = None,
    ) -> RoadmapBuilder | None:
        """The roadmap built in bulk to ``target`` (:mod:`ahmp_ompl.roadmap.batch`: PRM's seeded
        roadmap, built with the compiled free-space certificate), continuing ``resume`` (its
        milestones and edges kept) when given, if the planning context allows it; ``None``
        otherwise (a plain OMPL problem, OMPL's sampler, no fixed seed, a robot or scene the
        certificate does not model, a ``resume`` that is not this seed's roadmap)."""
        from ..space import PlanningContext  # noqa: PLC0415

        opts = self.options.roadmap_options()
        ctx = self.context
        if not isinstance(ctx, PlanningContext) or ctx.si is not self._si or opts.sampler != "seeded" or opts.seed is None:
            if executor is not None:
                logger.warning("%s: no batched build for this problem; the roadmap grows in this process", self.getName())
            return None
        from ..roadmap.batch import build_roadmap_batched  # noqa: PLC0415 - numba: not at import

        checkpoint = self._checkpoint if self._store is not None else None
        try:
            return build_roadmap_batched(ctx, opts, target=target, ptc=ptc, progress=progress, executor=executor,
                                         resume=resume, checkpoint=checkpoint)
        except OptionsError as exc:
            if resume is None:
                raise
            logger.warning("%s: %s; it grows in this process instead", self.getName(), exc)
            return None

    def _checkpoint(self, roadmap: Roadmap, state: dict[str, Any]) -> None:
        """Save a partial roadmap of a build in progress (one store transaction): a build
        interrupted or killed later resumes from it."""
        assert self._store is not None
        self._store.save_roadmap(roadmap, self._meta_of(roadmap, state))

    def _batched(self) -> contextlib.AbstractContextManager[None]:
        return self.context.batched_motion_validation() if self.context is not None else contextlib.nullcontext()

    def _install_roadmap(
        self, roadmap: Roadmap, prm: og.PRM | RoadmapBuilder | None, *, trusted_in: int | None, grown: bool = False,
        edges_checked: bool = True,
    ) -> None:
        """Adopt ``roadmap``; its edges are trusted when every one was checked in the current
        world (``trusted_in``: the world it was checked in, ``None``: unknown). A ``grown``
        roadmap extends the current one, whose older edges must have been trusted too. A lazy
        roadmap (``edges_checked`` False) is never trusted: its milestones count as valid in
        ``trusted_in``, each edge is checked when a search first puts it on a path."""
        now = self.world.version
        prev = self._validity
        older_ok = not grown or self.roadmap is None or (prev is not None and prev.trusted and prev.world == now)
        trusted = trusted_in == now and older_ok and edges_checked
        self.roadmap = roadmap
        self._prm = prm
        self._lazy = not edges_checked
        self._validity = RoadmapValidity(roadmap.n_vertices, roadmap.indices.size, now, trusted=trusted)
        if not edges_checked and trusted_in == now:
            self._validity.vertex[:] = VALID  # the lazy build checked every milestone in this world
        self._edge_costs = None
        self.map_repair.clear()
        # The compiled search and the k-d tree are prepared in the background once the next query
        # has been answered (query()): an answer from memory does not compete with numba's import
        # for the GIL; a search that comes first prepares what it needs itself.
        self._unprepared = roadmap

    def _validity_for(self, world: int) -> RoadmapValidity:
        assert self._validity is not None
        if self._validity.world != world:
            carried = self.map_repair.carry_validity(self._validity, world, self.roadmap)
            self._validity = carried if carried is not None else self._validity.for_world(world)
        return self._validity

    def _connections(self, q: np.ndarray, reverse: bool, world: int, k: int | None = None) -> list[tuple[int, float]]:
        """Valid straight connections of ``q`` to its ``k`` (``None``: ``connect_k``) nearest
        roadmap vertices (cached per world and roadmap: real-vector motions are symmetric, so a
        goal's connections serve as the next leg's start connections)."""
        assert self.roadmap is not None
        rm = self.roadmap
        k = self.options.connect_k if k is None else k
        key = np.asarray(q, dtype=np.float64).tobytes() + k.to_bytes(4, "little")
        tag = (world, id(rm), rm.n_vertices)
        hit = self._connection_cache.get(key, tag)
        if hit is not None:
            return hit
        conns = self._connect(q, reverse, k)
        validity = self._validity_for(world)
        if not validity.trusted:
            for v, _ in conns:
                if validity.vertex[v] == UNKNOWN:
                    validity.vertex[v] = VALID if self._valid(rm.vertices[v]) else INVALID
            conns = [(v, c) for v, c in conns if validity.vertex[v] == VALID]
        self._connection_cache.put(key, tag, conns)
        return conns

    def _connect(self, q: np.ndarray, reverse: bool, k: int) -> list[tuple[int, float]]:
        """:func:`~ahmp_ompl.roadmap.connect` (the ``k`` nearest vertices joined to ``q`` by a
        valid straight motion, nearest first), its motions checked in one batch when the
        planning context's certified motion checks answer for this problem."""
        assert self.roadmap is not None
        rm = self.roadmap
        if self._motions is None or rm.n_vertices == 0:
            return connect(rm, self._si, q, k, reverse=reverse)
        qa = np.asarray(q, dtype=np.float64)
        if not self._valid(qa):
            return []
        ids, _ = rm.nearest(qa, k)
        verts = rm.vertices[ids]
        here = np.broadcast_to(qa, verts.shape)
        ok = self._motions.valid(verts, here) if reverse else self._motions.valid(here, verts)
        dist = np.sqrt(((verts - qa) ** 2).sum(axis=1))  # OMPL's real-vector distance, term by term
        out = [(int(v), float(d)) for v, d, good in zip(ids.tolist(), dist.tolist(), ok.tolist(), strict=True) if good]
        out.sort(key=lambda item: (item[1], item[0]))
        return out

    # ------------------------------------------------------------------ OMPL glue
    def _to_state(self, q: Sequence[float] | np.ndarray) -> ob.State:
        return array_to_state(self._space, q)

    def _to_array(self, state: ob.State) -> np.ndarray:
        return state_to_array(self._space, state)

    def _require_si_setup(self) -> None:
        """Set the space information up if nobody has (as OMPL's ``Planner::setup`` does): before
        ``si.setup()`` its motion validator and validity-checking resolution are not in place, and
        ``si.checkMotion`` would accept a motion through an obstacle without checking a state."""
        if not self._si.isSetup():
            logger.info("%s: the space information was not set up; calling si.setup() now", self.getName())
            self._si.setup()

    def _check_config(self, q: Sequence[float] | np.ndarray, what: str) -> np.ndarray:
        arr = np.asarray(q, dtype=float).reshape(-1)
        if arr.size != self.dim or not np.all(np.isfinite(arr)):
            raise ConfigurationError(f"{what} must be {self.dim} finite numbers, got {arr.tolist()}")
        return arr

    def _valid(self, q: np.ndarray) -> bool:
        """Within bounds and valid in the current world (answers kept per world)."""
        key = np.asarray(q, dtype=np.float64).tobytes()
        world = self.world.version
        hit = self._validity_cache.get(key, world)
        if hit is None:
            st = self._to_state(q)
            hit = bool(self._si.satisfiesBounds(st) and self._si.isValid(st))
            self._validity_cache.put(key, world, hit)
        return hit

    def _motion_ok(self, a: np.ndarray, b: np.ndarray) -> bool:
        """``si.checkMotion(a, b)``: through the planning context's batched certified checks
        when they answer for this problem (the same answer, fewer exact checks)."""
        if self._motions is not None:
            return self._motions.motion_valid(a, b)
        return bool(self._si.checkMotion(self._to_state(a), self._to_state(b)))

    def _checks(self) -> int:
        return int(self.context.checker.checks) if self.context is not None else 0

    # ------------------------------------------------------------------ persistence
    def fingerprint(self) -> Fingerprint:
        """The store fingerprint of this problem (robot hash, joints, bounds, check step)."""
        return problem_fingerprint(self._si, self.context)

    def _open_store(self) -> None:
        assert self.options.store is not None
        self._store = PlannerStore(self.options.store, self.fingerprint(), scene_fingerprint(self.context))
        loaded = self._store.load()
        world = self.world.version
        if loaded.roadmap is not None:
            meta = loaded.roadmap_meta
            if meta.get("max_samples") != self.options.max_samples or meta.get("seed") != self.options.seed:
                logger.info(
                    "store %s holds a roadmap of %s samples (seed %s); using it instead of building %d (seed %s)",
                    self.options.store, meta.get("max_samples"), meta.get("seed"), self.options.max_samples,
                    self.options.seed,
                )
            lazy = meta.get("roadmap_mode", "eager") == "lazy"
            self._builder = None if lazy else resume_builder(
                self._si, self.options.roadmap_options(), loaded.roadmap, meta, self._store.path)
            self._install_roadmap(loaded.roadmap, None, trusted_in=world if loaded.same_scene else None,
                                  edges_checked=not lazy)
        if loaded.hms is not None:
            self.hms = loaded.hms
        if loaded.belief is not None:
            self.belief = loaded.belief
        # motions saved for this scene are valid in the current world; others are re-checked
        self.hms.assume_world(world if loaded.same_scene else NEVER_VALIDATED)
        logger.info(
            "%s: store %s: roadmap %s, %d primitives, %d outcomes learned",
            self.getName(), self.options.store, "loaded" if self.roadmap is not None else "absent",
            len(self.hms), self.belief.num_outcomes,
        )

    def _roadmap_meta(self) -> dict[str, Any]:
        builder = self._builder
        return self._meta_of(self.roadmap, builder.resume_state() if builder is not None else None)

    def _meta_of(self, rm: Roadmap | None, resume: dict[str, Any] | None) -> dict[str, Any]:
        return {
            "max_samples": self.options.max_samples,
            "k_neighbors": self.options.k_neighbors,
            "seed": self.options.seed,
            "n_vertices": rm.n_vertices if rm is not None else 0,
            "n_edges": rm.n_edges if rm is not None else 0,
            "complete": bool(rm is not None and rm.complete),
            "roadmap_mode": "lazy" if self._lazy else "eager",
            "resume": resume,
        }

    def _flush(self, belief: bool = False) -> None:
        if self._store is not None and self.options.autosave:
            self._store.flush(self.hms, self.belief, save_belief=belief)
            self.belief = self._store.pull(self.hms, self.belief)


class _ClearanceScreen:
    """The exact checker's compiled clearance bound (``certificate.ClearanceBound``), created on
    first use or by :meth:`prepare` (numba is not imported with the planner): ``screen(qs, cap)``
    is the bound's ``bounds``."""

    def __init__(self, checker: Any, links: tuple[str, ...] | None) -> None:
        self._checker = checker
        self._links = links
        self._bound: Any = None

    def load(self) -> None:
        """Import the bound's module and compiled kernels (numba); any thread."""
        from ..collision import certificate  # noqa: F401, PLC0415 - numba: not at import

    def prepare(self) -> None:
        """Create the bound and build it for the current scene (its kernels loaded) now: in
        OMPL's untimed ``setup()``, not inside the first query that needs a clearance. Call it
        from the thread that uses the checker."""
        self._get().bounds(np.zeros((1, self._checker.robot.dof)), 1.0)

    def _get(self) -> Any:
        if self._bound is None:
            from ..collision.certificate import ClearanceBound  # noqa: PLC0415

            self._bound = ClearanceBound(self._checker, self._links)
        return self._bound

    def __call__(self, qs: np.ndarray, cap: float) -> tuple[np.ndarray, np.ndarray | None]:
        return self._get().bounds(qs, cap)  # type: ignore[no-any-return]


def _prepare_in_background(roadmap: Roadmap, motions: CertifiedMotions | None,
                           screen: _ClearanceScreen | None = None) -> None:
    """Load the compiled search (once per process), build ``roadmap``'s k-d tree and import the
    motion certificate's and the clearance bound's kernels in a daemon thread: opening a store
    and answering from memory does not wait for them (numba's import and the scipy one, ~0.5-1 s
    together); a search that comes first waits for what it needs, motion checks use the exact
    checker until then."""

    def run() -> None:
        try:
            search.warm()
            roadmap.prepare()
            if motions is not None:
                motions.load()
            if screen is not None:
                screen.load()
        except Exception:  # the first search builds them again and raises there
            logger.exception("preparing the roadmap for searches failed")

    threading.Thread(target=run, name="ahmp-prepare", daemon=True).start()


def _motion_checks(context: Any, si: ob.SpaceInformation) -> CertifiedMotions | None:
    """The context's batched motion checks when they answer for ``si`` (a planning context
    built on this problem's space information), else ``None`` (``si.checkMotion`` is used)."""
    motions = getattr(context, "motions", None)
    if isinstance(motions, CertifiedMotions) and getattr(context, "si", None) is si:
        return motions
    return None


def _clearance_states(thresholds: Sequence[float]) -> list[float]:
    """One clearance (m) in each of the network's clearance states (``bisect_right`` bins of
    ``thresholds``): just below the first threshold, then each threshold."""
    ts = sorted(float(t) for t in thresholds)
    return [ts[0] - 1.0, *ts] if ts else [math.inf]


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


__all__ = ["AHMP", "AHMPOptions", "PlannerContext", "QueryResult", "make_ahmp"]
