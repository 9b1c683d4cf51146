"""The benchmark's problem: the shipped UVMS in the tank, one roadmap shared by every planner, and
the AHMP options and planner factories the benchmark uses.

:class:`SharedRoadmap` is built once: PRM's seeded roadmap, by the batched builder (OMPL's own
PRM growth where that does not apply). AHMP, our A* with the HMS off (the ablation, which also
gives the *roadmap optimum*) and OMPL's PRM all answer from it — OMPL's PRM from an ``og.PRM``
holding exactly that graph, replayed into it when the first OMPL query asks for it (its ``solve``
adds every start and goal as a permanent milestone and keeps growing the roadmap in a background
thread until the query is solved: that is OMPL's behaviour and it is reported, not hidden).
"""

from __future__ import annotations

import gc
import logging
import time
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np
import yaml
from ompl import base as ob
from ompl import geometric as og

from ..ahmp.persistence import problem_fingerprint
from ..belief import BayesianNetwork
from ..errors import InputError, OptionsError, PlanningError
from ..planner import AHMP, AHMPOptions
from ..resources import data_dir, default_scene
from ..roadmap import Roadmap, RoadmapBuilder, RoadmapOptions, build_roadmap, connect
from ..space import PlanningContext, SpaceOptions, load_problem
from ..srdf import read_group_links
from ..store import ExperienceStore

logger = logging.getLogger(__name__)

__all__ = [
    "AHMP_BENCH_OPTIONS",
    "BENCH_ROBOTS",
    "REACH_CONNECT_K",
    "TANK_GOALS_FILE",
    "WHOLEBODY_GOALS_FILE",
    "Problem",
    "SharedRoadmap",
    "ablation_options",
    "bn_clearance_links",
    "build_problem",
    "load_tank_goals",
    "load_uvms_problem",
    "make_ablation",
    "make_ahmp",
]

#: Goal file shipped next to the tank scene (home + 10 goals, joint order of ``uvms.urdf``).
TANK_GOALS_FILE = "tank_goals.yaml"
#: The whole-body UVMS's goal file (home + 10 goals out of the arm's reach from home, joint order
#: of ``uvms_wholebody.urdf``).
WHOLEBODY_GOALS_FILE = "tank_wholebody_goals.yaml"
#: The robots a benchmark can run on: name -> (URDF file in the data folder, goals file).
BENCH_ROBOTS = {"uvms": ("uvms.urdf", TANK_GOALS_FILE), "wholebody": ("uvms_wholebody.urdf", WHOLEBODY_GOALS_FILE)}
#: Roadmap vertices tried when checking that a configuration joins the roadmap (as the planners do:
#: ``RoadmapOptions.connect_k``, the owner of that default).
REACH_CONNECT_K = RoadmapOptions.connect_k

#: The AHMP options of every benchmark, stated once. The values that differ from
#: :class:`AHMPOptions`' defaults: ``connect_k = 5`` (default 10) — connecting starts and goals to
#: the 5 nearest roadmap vertices instead of 10 halves the validity checks, which dominate a
#: query's time, at no cost in path length on W1-W3 (measured on the UVMS tank at 30k milestones,
#: docs/benchmarks.md); ``shorten = False`` and ``w_energy = 0`` — the paper's planners return
#: roadmap paths under joint-space length (PRM + A*), and og.PRM, which the benchmarks time and
#: compare AHMP against (Table I: AHMP replicates PRM's paths), does not shorten. The ablation
#: (:func:`ablation_options`) derives from these options, so AHMP and its ablation return
#: unshortened roadmap paths alike; what shortening costs per query is in docs/benchmarks.md. :func:`make_ahmp` binds the roadmap-describing fields (``max_samples``,
#: ``seed``, ``k_neighbors``) to the shared roadmap and keeps everything in memory (``store=None``).
AHMP_BENCH_OPTIONS = AHMPOptions(connect_k=5, shorten=False, w_energy=0.0)


def load_tank_goals(path: str | Path | None = None, robot: str = "uvms") -> tuple[np.ndarray, np.ndarray]:
    """Home configuration (d,) and the goal configurations (n, d) of the tank scene.

    ``path`` defaults to the shipped goals of ``robot`` (:data:`BENCH_ROBOTS`:
    ``urdf/scenes/tank_goals.yaml`` for the UVMS, ``tank_wholebody_goals.yaml`` for the whole body).
    """
    file = Path(path) if path is not None else data_dir() / "scenes" / _bench_robot(robot)[1]
    with open(file, encoding="utf-8") as fh:
        data = yaml.safe_load(fh)
    try:
        home = np.asarray(data["home"], dtype=float)
        goals = np.asarray(data["goals"], dtype=float)
    except (KeyError, TypeError, ValueError) as exc:
        raise InputError(f"{file}: needs 'home' (a configuration) and 'goals' (a list): {exc}") from None
    if goals.ndim != 2 or goals.shape[1] != home.size:
        raise InputError(f"{file}: goals must be a list of {home.size}-vectors, got shape {goals.shape}")
    return home, goals


def _bench_robot(robot: str) -> tuple[str, str]:
    try:
        return BENCH_ROBOTS[robot]
    except KeyError:
        raise InputError(f"unknown bench robot {robot!r}; robots: {', '.join(BENCH_ROBOTS)}") from None


def load_uvms_problem(resolution: float = SpaceOptions.motion_resolution, robot: str = "uvms",
                      scene: str | Path | None = None) -> PlanningContext:
    """The shipped UVMS (BlueROV2 Heavy + Alpha 5; ``robot="wholebody"``: with the vehicle's x, y,
    heave and yaw) in the tank scene (or ``scene``), set up exactly as ``ahmp plan`` sets it up
    (:func:`~ahmp_ompl.space.load_problem`: the SRDF's collision matrix and home).

    Args:
        resolution: joint-space motion-check step (rad / m), see :class:`SpaceOptions`.
        robot: a name of :data:`BENCH_ROBOTS`.
        scene: a scene file instead of the tank.
    """
    urdf = None if robot == "uvms" else data_dir() / _bench_robot(robot)[0]
    return load_problem(urdf, scene if scene is not None else default_scene(), resolution=resolution).context


class SharedRoadmap:
    """A roadmap built once and shared by every planner of an experiment.

    Args:
        roadmap: the :class:`Roadmap` (fixed: AHMP and the ablation search these arrays).
        prm: the ``og.PRM`` holding it, or the :class:`RoadmapBuilder` that gives one on first use
            of :attr:`prm` (a batched build's: replayed then).
        build_time_s: wall time of the build (or load) of the roadmap.
        options: the roadmap options (``max_samples``, ``seed``...).

    Attributes:
        prm_time_s: wall time spent giving OMPL's PRM the roadmap (replay; 0 until :attr:`prm`
            is first read, and for a PRM that grew the roadmap itself).
    """

    def __init__(self, roadmap: Roadmap, prm: og.PRM | RoadmapBuilder, build_time_s: float,
                 options: RoadmapOptions) -> None:
        self.roadmap = roadmap
        self._prm = prm
        self.build_time_s = float(build_time_s)
        self.prm_time_s = 0.0
        self.options = options
        self._setup: og.SimpleSetup | None = None
        self._setup_si: ob.SpaceInformation | None = None

    @property
    def prm(self) -> og.PRM:
        """OMPL's PRM holding the roadmap; OMPL's queries run on it and grow it further. Replayed
        from the roadmap on first read when the roadmap was built in bulk (~2 s at 30k on the UVMS,
        in :attr:`prm_time_s`, outside any timed query)."""
        if isinstance(self._prm, RoadmapBuilder):
            t0 = time.perf_counter()
            self._prm = self._prm.prm
            self.prm_time_s = time.perf_counter() - t0
            logger.info("shared roadmap given to OMPL's PRM in %.2f s", self.prm_time_s)
        return self._prm

    @property
    def prm_source(self) -> og.PRM | RoadmapBuilder:
        """What :attr:`prm` comes from, without replaying it (for :meth:`AHMP.use_roadmap`)."""
        return self._prm

    @classmethod
    def build(cls, ctx: PlanningContext, options: RoadmapOptions) -> SharedRoadmap:
        """Grow the roadmap on ``ctx.si`` (seeded, deterministic) and time it."""
        from ..roadmap.batch import build_roadmap_batched  # noqa: PLC0415 - numba: not at import

        t0 = time.perf_counter()
        builder = build_roadmap_batched(ctx, options) if options.sampler == "seeded" and options.seed is not None else None
        prm: og.PRM | RoadmapBuilder
        if builder is not None and builder.roadmap is not None:  # the same roadmap, in bulk
            roadmap, prm = builder.roadmap, builder  # OMPL's PRM replayed when first asked for
        else:
            with ctx.batched_motion_validation():
                roadmap, prm = build_roadmap(ctx.si, options)
        elapsed = time.perf_counter() - t0
        logger.info("shared roadmap: %d vertices, %d edges, %d components in %.2f s",
                    roadmap.n_vertices, roadmap.n_edges, roadmap.n_components, elapsed)
        return cls(roadmap, prm, elapsed, options)

    @classmethod
    def from_store(cls, ctx: PlanningContext, path: str | Path, options: RoadmapOptions) -> SharedRoadmap:
        """The roadmap saved in the experience store ``path`` (``ahmp roadmap build --store``),
        given to a fresh ``og.PRM`` by replay (:meth:`RoadmapBuilder.resume`: the stored milestones
        and edges are handed to PRM without validity or collision checks), so that OMPL's PRM
        answers from exactly the graph AHMP searches. ``build_time_s`` is the load + replay time.

        Raises:
            InputError: the store holds no roadmap, or one grown with other ``seed`` /
                ``k_neighbors`` / ``max_samples`` than ``options``, or without its resume state.
        """
        t0 = time.perf_counter()
        store = ExperienceStore(path, problem_fingerprint(ctx.si, ctx), create=False)
        try:
            stored = store.load_roadmap()
        finally:
            store.close()
        if stored is None:
            raise InputError(f"{path} holds no roadmap; build one with `ahmp roadmap build --store {path}`")
        arrays, meta = stored
        resume = meta.get("resume")
        if resume is None or int(meta.get("max_samples", -1)) != options.max_samples:
            raise InputError(f"{path}: the roadmap was grown with max_samples {meta.get('max_samples')} "
                             f"(resume state {'present' if resume else 'missing'}); asked for "
                             f"{options.max_samples}")
        stored_rm = Roadmap.from_arrays(arrays)
        try:
            builder = RoadmapBuilder.resume(ctx.si, options, stored_rm, resume)
        except OptionsError as exc:
            raise InputError(f"{path}: {exc}") from None
        roadmap = builder.grow(target=stored_rm.n_vertices)
        if roadmap.n_edges != stored_rm.n_edges or not np.array_equal(roadmap.vertices, stored_rm.vertices):
            raise InputError(f"{path}: replaying the stored roadmap gave {roadmap.n_vertices} vertices / "
                             f"{roadmap.n_edges} edges, the store holds {stored_rm.n_vertices} / "
                             f"{stored_rm.n_edges}")
        elapsed = time.perf_counter() - t0
        logger.info("shared roadmap from %s: %d vertices, %d edges in %.2f s (load + replay)",
                    path, roadmap.n_vertices, roadmap.n_edges, elapsed)
        return cls(roadmap, builder.prm, elapsed, options)

    @property
    def milestones(self) -> int:
        """Current milestone count of the OMPL PRM (grows with its queries)."""
        return int(self.prm.milestoneCount())

    def simple_setup(self, ctx: PlanningContext) -> og.SimpleSetup:
        """The ``og.SimpleSetup`` with this PRM as its planner (created once per context)."""
        if self._setup is None or self._setup_si is not ctx.si:
            ss = og.SimpleSetup(ctx.si)
            ss.setPlanner(self.prm)
            self._setup, self._setup_si = ss, ctx.si
        return self._setup

    def component_of(self, ctx: PlanningContext, q: np.ndarray, *, reverse: bool = False,
                     k: int = REACH_CONNECT_K) -> int | None:
        """Component label of the roadmap part ``q`` joins (straight valid motions to some of its
        ``k`` nearest vertices, towards ``q`` with ``reverse``), ``None`` if it joins none."""
        conns = connect(self.roadmap, ctx.si, np.asarray(q, dtype=float), k, reverse=reverse)
        return int(self.roadmap.component[conns[0][0]]) if conns else None

    def home_component(self, ctx: PlanningContext, home: np.ndarray, k: int = REACH_CONNECT_K) -> int:
        """Component label of the roadmap part ``home`` connects to (PlanningError if none)."""
        comp = self.component_of(ctx, home, k=k)
        if comp is None:
            raise PlanningError(f"home {np.round(home, 3).tolist()} does not connect to the roadmap")
        return comp


@dataclass(frozen=True)
class Problem:
    """What every protocol task starts from: the planning context, the shared roadmap, the
    home configuration (d,) and the tank goals (n, d)."""

    ctx: PlanningContext
    shared: SharedRoadmap
    home: np.ndarray
    tank: np.ndarray


def build_problem(options: RoadmapOptions, scene: str | Path | None = None, robot: str = "uvms") -> Problem:
    """The UVMS problem (default: in the tank; ``scene``: another scene file, with the tank goals
    as ``tank`` all the same) with a freshly grown shared roadmap. The roadmap's search lists live
    for the whole task: they are frozen out of Python's cyclic garbage collector, whose full
    passes over them would otherwise land in random timed queries. ``robot``: a name of
    :data:`BENCH_ROBOTS` (its goals are ``tank``)."""
    ctx = load_uvms_problem(robot=robot, scene=scene)
    home, tank = load_tank_goals(robot=robot)
    shared = SharedRoadmap.build(ctx, options)
    gc.collect()
    gc.freeze()
    return Problem(ctx, shared, home, tank)


def make_ahmp(ctx: PlanningContext, shared: SharedRoadmap, options: AHMPOptions | None = None,
              belief: BayesianNetwork | None = None) -> AHMP:
    """A fresh AHMP planner (empty HMS; ``belief``, default the prior network) on the shared
    roadmap, with ``options`` (default :data:`AHMP_BENCH_OPTIONS`) bound to that roadmap (see there)."""
    opts = options if options is not None else AHMP_BENCH_OPTIONS
    opts = replace(opts, max_samples=shared.options.max_samples, seed=shared.options.seed,
                   k_neighbors=shared.options.k_neighbors, store=None)
    planner = AHMP(ctx.si, opts, context=ctx, belief=belief)
    planner.use_roadmap(shared.roadmap, shared.prm_source)
    return planner


def ablation_options(options: AHMPOptions | None = None) -> AHMPOptions:
    """The ablation of ``options``: HMS off, nothing cached, plain path length (the roadmap
    optimum: A* with start and goal connected exactly as AHMP connects them); shortened or not
    as ``options`` say (``AHMPOptions.shorten``), as AHMP's own paths are."""
    opts = options if options is not None else AHMP_BENCH_OPTIONS
    return replace(opts, use_hms=False, cache_paths=False, w_distance=1.0, w_uncertainty=0.0,
                   w_energy=0.0, w_time=0.0)


def make_ablation(ctx: PlanningContext, shared: SharedRoadmap, options: AHMPOptions | None = None) -> AHMP:
    """Our A* with the HMS off on the shared roadmap (see :func:`ablation_options`)."""
    return make_ahmp(ctx, shared, ablation_options(options))


def bn_clearance_links(ctx: PlanningContext) -> tuple[str, ...] | None:
    """The links whose clearance the Bayesian network sees: the ``clearance`` group of the SRDF
    next to the robot's URDF (the shipped UVMS lists its arm links there), else every link."""
    srdf = ctx.robot.urdf_path.with_suffix(".srdf")
    return read_group_links(srdf, "clearance", ctx.robot) if srdf.is_file() else None
