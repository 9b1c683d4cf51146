"""Options of the AHMP planner: one frozen, validated dataclass; every default stated once."""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

from ..errors import OptionsError
from ..roadmap import Roadmap, RoadmapOptions
from ..shortening import DEFAULT_SHORTCUTS

#: Growth cap (x max_samples) for a query given no termination condition: without a deadline a
#: start and goal in different components of the free space would otherwise grow it forever.
UNBOUNDED_QUERY_GROWTH = 4
#: How the roadmap's edges are validated: ``eager`` (every candidate motion checked at build, as
#: OMPL's PRM does) or ``lazy`` (LazyPRM: milestones checked at build, each edge when a search
#: first puts it on a path, the verdict kept for the world it was given in).
ROADMAP_MODES = ("eager", "lazy")
#: ``w_energy`` on a planning context with vehicle joints (its SRDF group ``vehicle``, as
#: ``urdf/uvms_wholebody.urdf`` has) when the options leave it unset. With the energy weights of
#: :mod:`ahmp_ompl.dofcost` (a vehicle metre ~42, an arm radian 1-1.7) a metre of vehicle travel
#: then costs about 5 times a radian of arm motion (1 + 0.1 x 42 against 1 + 0.1 x 1): moving the
#: vehicle draws four thrusters' power (~400 W against ~10 W for an arm joint), and a moving
#: vehicle tracks a moving set-point against the current instead of holding one (a larger
#: position error, which carries into the tool's), so the search and the shortening move the arm
#: where they can instead of the vehicle. Documented in docs/guide.md.
VEHICLE_W_ENERGY = 0.1
#: ``AHMPOptions.connect_fallback_k``: roadmap vertices a search's start and goal are joined to
#: when the ``connect_k`` nearest give no valid connection or no path (OMPL PRM's default k of
#: 10): a narrow first try is fast where it works, and the wider one rescues the legs where one
#: connection leads into a pocket (measured: docs/benchmarks.md, "Scaling").
CONNECT_FALLBACK_K = 10
#: ``AHMPOptions.connect_k``: AHMP joins a search's start and goal to their single nearest
#: roadmap vertex first (``CONNECT_FALLBACK_K`` when that gives no path). Measured on the UVMS
#: tank (``scripts/bench_scaling.py --tune 1,3,5``: W2 legs, 100 % success at every value):
#: AHMP was fastest at 1 in 5 of 7 tuning runs (30,000 eager, 100,000 lazy and eager), 9-33 %
#: ahead of 3 and 5 at 100,000 lazy; where 3 won, by 3-11 %. Its ablation with the same
#: fallback was fastest at 1 in 5 of 6. The price: paths 0-5 % longer at the median where a
#: search runs (docs/benchmarks.md, "Scaling"). The roadmap's own default
#: (``RoadmapOptions.connect_k`` 10, OMPL PRM's k) stays what the other roadmap users take.
DEFAULT_CONNECT_K = 1

@dataclass(frozen=True)
class AHMPOptions:
    """Options of the AHMP planner (all validated).

    Attributes:
        max_samples: roadmap milestones: PRM's seeded roadmap, built by the batched builder
            (:mod:`ahmp_ompl.roadmap.batch`; paper: 1k / 5k / 10k / 30k).
        k_neighbors: PRM's k (neighbours each milestone tries to join).
        connect_k: nearest roadmap vertices tried first when connecting a search's start or
            goal (:data:`DEFAULT_CONNECT_K`, measured).
        connect_fallback_k: nearest roadmap vertices tried when the ``connect_k`` nearest give
            a search no valid connection or no path (the search is then run once more with
            these before the roadmap grows; on a lazy roadmap the first try gets
            ``LAZY_NARROW_ROUNDS`` re-validation rounds); ``None``, or a value ``<= connect_k``:
            no second try.
        tau: off-ramp / on-ramp radius (joint-space distance) around goal and start. 0.5 rad
            keeps highway detours short on the UVMS (at 0.75 and 1.5 the W2 benchmark's highway
            paths reached 1.6x and 2.1x the roadmap optimum; below 0.35 no highway was used).
        lam: lambda, weight of the uncertainty U_u in the off-ramp score exp(-lambda U_u).
        alpha: prior decay per unit path length in the highway prior update.
        success_floor: minimum P(success | E) for exact reuse of a cached primitive that was not
            planned under the query's evidence level and network state (one loaded from a
            store); a motion planned under them is reused as the search chose it, one planned
            under other evidence is planned afresh (see ``AHMP._reuse``).
        goal_tolerance: distance under which a primitive end counts as the query's start/goal.
        seed: seed of the roadmap sampler (same seed, same roadmap); recorded in results.
        store: experience store file (SQLite); ``None`` keeps everything in memory.
        use_hms: reuse cached paths (off: plain A* on the roadmap, the ablation).
        use_belief: let the Bayesian network gate reuse and weight the off-ramp choice.
        cache_paths: cache every new path as a primitive.
        w_distance, w_uncertainty, w_energy, w_time: weights of the composite cost of the
            searches (distance, BN uncertainty x length, energy proxy, execution time); the
            defaults make it path length, except on a context with vehicle joints, where
            ``w_energy`` unset (``None``) is :data:`VEHICLE_W_ENERGY` (elsewhere ``None`` is 0).
            An optimization objective set on the problem definition replaces them.
        caution_weight: when no cached primitive joining the query's ends has P(success | E)
            at or above ``success_floor``, the replacement search weighs uncertainty by at least this much, so
            it looks for a safer motion instead of finding the same one again.
        energy_weights: per-joint weights of the energy proxy sum_j c_j |dq_j| (default 1 each;
            on a robot with vehicle joints, i.e. a context whose ``vehicle_joints`` are set from the
            SRDF group ``vehicle``, the power-proxy weights of :mod:`ahmp_ompl.dofcost`: a metre of
            vehicle travel costs ~40 radians of arm motion on the whole-body UVMS).
        velocity_limits: per-joint speeds for the execution-time estimate (default: the robot's
            URDF limits with a context, else 1 each): the time weights 1 / v_j (the vehicle's
            0.3-0.5 m/s against the arm's 0.52-0.87 rad/s on the whole-body UVMS).
        clearance_links: links whose distance to the obstacles is the clearance feature of the
            Bayesian network (default: every link). On the UVMS the arm's links
            (``robot.links_moved_by("axis_e")``): the hull's fixed horizontal gap to an obstacle
            cannot close under the disturbances the planner models (heave and arm joints).
        autosave: write the store after each change.
        roadmap: a prebuilt roadmap of this problem (grown once and shared, or read with
            :meth:`~ahmp_ompl.roadmap.Roadmap.from_arrays`), adopted at construction and again
            after every ``clear()``: ``clear()`` forgets the HMS, the network and the query, not
            this roadmap, so ``ompl.tools.Benchmark`` (which clears the planner before each run)
            times queries on it instead of regrowing one per run. Its edges are taken as valid in
            the world the planner starts in (as :meth:`AHMP.use_roadmap`); it is searched as it is
            (not grown to ``max_samples``). Not together with ``store`` (a store brings its own).
        roadmap_mode: ``"eager"`` (default: every roadmap edge checked when it is built) or
            ``"lazy"`` (:mod:`ahmp_ompl.roadmap.lazy_builder`: milestones checked, edges when a search
            first uses them; builds about ten times faster; the roadmap does not grow past
            ``max_samples``). A store's roadmap is searched in the mode it was built in.
        shorten: shorten every new path before it is returned and cached
            (:func:`ahmp_ompl.shortening.shorten`: the straight motion, the vehicle's straight
            line, dropped waypoints and random shortcuts, each new motion checked as the
            planner checks its own, each kept only when it lowers the query's cost), so the
            path returned is the path the motion memory holds (an outcome recorded against its
            primitive is the outcome of that path). Off: roadmap paths as A* found them. Only
            with a planning context whose motion checks are certified (a plain OMPL validity
            checker's discrete checks can clip an obstacle's corner, where shortcuts run).
        shortcuts: random shortcuts tried per shortened path (>= 0).
        max_milestones: cap on the roadmap's size when it grows past ``max_samples`` because a
            query's start and goal are not connected (``None``: no cap; growth then stops only
            at the query's termination condition, as OMPL's PRM does). A query without a
            termination condition grows at most to ``UNBOUNDED_QUERY_GROWTH`` x max_samples.
    """

    max_samples: int = RoadmapOptions.max_samples
    k_neighbors: int = RoadmapOptions.k_neighbors
    connect_k: int = DEFAULT_CONNECT_K
    connect_fallback_k: int | None = CONNECT_FALLBACK_K
    tau: float = 0.5
    lam: float = 2.0
    alpha: float = 0.05
    success_floor: float = 0.5
    goal_tolerance: float = 1e-6
    seed: int | None = RoadmapOptions.seed
    store: str | Path | None = None
    use_hms: bool = True
    use_belief: bool = True
    cache_paths: bool = True
    w_distance: float = 1.0
    w_uncertainty: float = 0.0
    w_energy: float | None = None
    w_time: float = 0.0
    caution_weight: float = 2.0
    energy_weights: tuple[float, ...] | None = None
    velocity_limits: tuple[float, ...] | None = None
    clearance_links: tuple[str, ...] | None = None
    autosave: bool = True
    max_milestones: int | None = None
    roadmap: Roadmap | None = None
    roadmap_mode: str = "eager"
    shorten: bool = True
    shortcuts: int = DEFAULT_SHORTCUTS

    def __post_init__(self) -> None:
        for name, lo in (("max_samples", 1), ("k_neighbors", 1), ("connect_k", 1)):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, int) or v < lo:
                raise OptionsError(f"AHMPOptions.{name} must be an int >= {lo}, got {v!r}")
        fb = self.connect_fallback_k
        if fb is not None and (isinstance(fb, bool) or not isinstance(fb, int) or fb < 1):
            raise OptionsError(f"AHMPOptions.connect_fallback_k must be None or an int >= 1, got {fb!r}")
        if isinstance(self.shortcuts, bool) or not isinstance(self.shortcuts, int) or self.shortcuts < 0:
            raise OptionsError(f"AHMPOptions.shortcuts must be an int >= 0, got {self.shortcuts!r}")
        if not isinstance(self.shorten, bool):
            raise OptionsError(f"AHMPOptions.shorten must be true or false, got {self.shorten!r}")
        for name in ("tau", "lam", "alpha", "goal_tolerance", "w_distance", "w_uncertainty", "w_energy", "w_time",
                     "caution_weight"):
            v = getattr(self, name)
            if v is None and name == "w_energy":
                continue  # unset: resolved by the planner (VEHICLE_W_ENERGY with vehicle joints)
            if not (isinstance(v, int | float) and math.isfinite(v) and v >= 0):
                raise OptionsError(f"AHMPOptions.{name} must be a finite number >= 0, got {v!r}")
        if self.tau <= 0:
            raise OptionsError(f"AHMPOptions.tau must be > 0, got {self.tau}")
        if not 0.0 <= self.success_floor <= 1.0:
            raise OptionsError(f"AHMPOptions.success_floor must lie in [0, 1], got {self.success_floor}")
        if self.w_distance + self.w_uncertainty + (self.w_energy or 0.0) + self.w_time <= 0:
            raise OptionsError("AHMPOptions: at least one cost weight must be > 0")
        if self.seed is not None and (isinstance(self.seed, bool) or not isinstance(self.seed, int) or self.seed < 0):
            raise OptionsError(f"AHMPOptions.seed must be None or an int >= 0, got {self.seed!r}")
        if self.max_milestones is not None and (
            isinstance(self.max_milestones, bool) or not isinstance(self.max_milestones, int)
            or self.max_milestones < self.max_samples
        ):
            raise OptionsError(
                f"AHMPOptions.max_milestones must be None or an int >= max_samples ({self.max_samples}), "
                f"got {self.max_milestones!r}"
            )
        if self.roadmap_mode not in ROADMAP_MODES:
            raise OptionsError(f"AHMPOptions.roadmap_mode must be one of {', '.join(ROADMAP_MODES)}, "
                               f"got {self.roadmap_mode!r}")
        if self.roadmap is not None and not isinstance(self.roadmap, Roadmap):
            raise OptionsError(f"AHMPOptions.roadmap must be None or a Roadmap, got {type(self.roadmap).__name__}")
        if self.roadmap is not None and self.store is not None:
            raise OptionsError("AHMPOptions: give either roadmap (prebuilt, in memory) or store (which holds "
                               "its own roadmap), not both")
        for name in ("energy_weights", "velocity_limits"):
            v = getattr(self, name)
            if v is not None and not all(math.isfinite(x) and x > 0 for x in v):
                raise OptionsError(f"AHMPOptions.{name} must be positive numbers, got {v!r}")

    def roadmap_options(self) -> RoadmapOptions:
        """The roadmap part of these options."""
        return RoadmapOptions(
            max_samples=self.max_samples, k_neighbors=self.k_neighbors, seed=self.seed, connect_k=self.connect_k
        )


__all__ = ["CONNECT_FALLBACK_K", "DEFAULT_CONNECT_K", "ROADMAP_MODES", "UNBOUNDED_QUERY_GROWTH", "VEHICLE_W_ENERGY", "AHMPOptions"]
