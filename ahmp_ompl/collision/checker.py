"""Collision checking of a robot against a scene and itself, with two backends, and certified
motion checks.

* ``coal`` (default): pinocchio's GeometryModel with the scene's obstacles added to the universe
  joint; one ``pin.computeCollisions(..., stop_at_first_collision=True)`` call per configuration
  (forward kinematics, placements and narrow phase in C++). The yes/no query goes through a
  pinocchio broad-phase manager (``NaiveCollisionManager``: an AABB overlap test per object pair,
  then the narrow phase only on overlapping active pairs), about 5x faster than running the narrow
  phase on every active pair; the pair filter is the same (the manager's callback skips object
  pairs that are not active collision pairs). Queries that need per-pair results
  (:meth:`CollisionChecker.colliding_pairs`, clearance) run on the plain pair list.
* ``fcl``: python-fcl's narrow phase on the same pairs behind a compiled box broad phase
  (:mod:`ahmp_ompl.collision.fcl_backend`: one forward-kinematics call, every pair's bounding boxes
  tested in one numba call, only candidate pairs' objects placed, first hit ends the check).
  Slower; kept as an independent second opinion (the trajectory verifier re-checks with the
  other backend).

Self-collision pairs follow :mod:`ahmp_ompl.collision.selfcollision` (MoveIt Setup Assistant's matrix):
adjacent links, pairs colliding in every sampled configuration (computed when no SRDF is given),
SRDF ``disable_collisions`` entries and user pairs are disabled; nothing else.
``CollisionOptions(self_pairs="all_non_adjacent")`` checks every non-adjacent pair (verifiers).

Margins (one owner: :class:`CollisionOptions`). ``padding`` keeps every accepted state at least
that far from the obstacles (primitive obstacles are inflated by it, box faces and cylinder
ends included, a superset of the true margin; mesh and octree obstacles get a coal security
margin or, with fcl, a distance test); ``self_padding`` keeps every checked self pair that far apart (coal's
``CollisionRequest.security_margin`` on the self pairs; fcl: a distance test). Both 0 checks the
exact geometry (:meth:`CollisionOptions.exact`).

Certified motion checks. A straight joint-space motion is checked at states ``s`` apart
(Euclidean joint step). Let L bound the speed of any point of the collision geometry per unit
joint speed. Per 1-DOF joint j with motion subspace (v_j, w_j) in its own frame, the speed of a
point p rigidly attached below j is ``|v_j + w_j x p| <= |v_j| + |w_j| d_j(p)``, where d_j(p) is
p's distance from j's axis. For a geometry g below j, over all configurations,

    d_j(g) <= perp_j(t_1) + sum_{i>=2} |t_i| + sum(prismatic travel) + |c_g| + rho_g

with t_1 the fixed offset of the next joint on the chain (its distance from j's axis never
changes), t_i the later joint offsets, the largest travel of prismatic joints on the chain,
c_g the centre of g's bounding sphere in its joint frame and rho_g its radius (for g on j
itself: ``perp_j(c_g) + rho_g``). So ``r_jg = |v_j| + |w_j| d_j(g)`` (prismatic: 1; mimic
followers count ``|multiplier|`` times for their master). The point speed is at most
``sum_k r_kg |dq_k| <= |dq| sqrt(sum_k r_kg^2)`` (Cauchy-Schwarz), so ``L_g = ||r_g||``. For a
self pair (g, h) the joints above both move them together; only the others change their
distance: ``L_gh = ||r_g^excl + r_h^excl||``. Any state between two checked states is within
``s/2`` of one of them along the motion, so every point is within ``L s / 2`` of where it was
in an accepted state, which had exact distance >= margin: ``L s / 2 <= margin`` certifies the
step. :attr:`CollisionChecker.certified_step` is ``min(2 padding / L_obs, 2 self_padding /
max L_gh)`` (times :data:`CERTIFIED_STEP_SAFETY`); obstacles are assumed anywhere, so it does not
change with the scene. With a zero margin there is no certified step (``None``).

Octree obstacles (``Obstacle.type == "octree"``, :mod:`ahmp_ompl.octomap`) are point clouds as
occupied cells, each a box of the map's resolution: ``coal.OcTree`` for coal, ``fcl.OcTree`` (the
same cells, from octomap's binary stream) for fcl. They keep the certified step: a state accepted
with the padding is at least ``padding`` from every cell box, exactly as from a primitive. They
are never inflated (callers that special-case primitives must defer to the exact check for them:
:func:`is_octree`).

All geometry is expressed in the robot's root frame: obstacles are moved there with the scene's
``robot_pose``. A checker asks the scene's :class:`~ahmp_ompl.world.World` and rebuilds its obstacles when it moved.
"""

from __future__ import annotations

import functools
import logging
import math
import warnings
from collections.abc import Sequence
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any, Literal, NamedTuple

import coal
import numpy as np
import pinocchio as pin

from ..errors import OptionsError, UnknownNameError
from ..robot import RobotModel
from ..scene import Obstacle, Scene
from ..world import WorldCached
from .fcl_backend import FclBroadphase, is_octree, needs_distance_margin, padded_dims
from .rule import MotionRule, certified_count
from .selfcollision import (
    DEFAULT_MATRIX_SAMPLES,
    CollisionMatrix,
    adjacent_link_pairs,
    compute_collision_matrix,
    joints_adjacent,
    robot_matrix_without_srdf,
)

logger = logging.getLogger(__name__)

BACKENDS = ("coal", "fcl")

#: Self-pair selections: the collision matrix (adjacent, always, SRDF and user pairs disabled) or
#: every non-adjacent pair (the verifier's choice).
SELF_PAIR_MODES = ("matrix", "all_non_adjacent")

#: Default obstacle margin (m): keeps the robot out of the real obstacles between checked states
#: at a certified step of about 8 mm of joint motion on the UVMS (see the module docstring).
DEFAULT_PADDING = 0.005

#: Default self margin (m). The UVMS's closest checked pair that can come together (base housing
#: vs shoulder housing) never gets closer than 7 mm, and its home and shipped goals keep >= 7.6 mm,
#: so 5 mm costs no useful configuration and certifies a 14 mm step for the self pairs.
DEFAULT_SELF_PADDING = 0.005

#: Factor (< 1) on the certified step: leaves room for floating-point rounding of OMPL's segment
#: count and of the narrow phase (the margins are tested to ~1e-9 m).
CERTIFIED_STEP_SAFETY = 0.999


@dataclass(frozen=True)
class CollisionOptions:
    """Options of a :class:`CollisionChecker`; the one owner of the safety margins.

    Attributes:
        backend: ``"coal"`` (pinocchio+coal, default) or ``"fcl"`` (python-fcl).
        self_collision: check non-adjacent robot link pairs against each other.
        disabled_pairs: extra link-name pairs never checked against each other.
        srdf: an SRDF file whose ``disable_collisions`` entries are honoured; without one, the
            collision matrix is computed (:mod:`ahmp_ompl.collision.selfcollision`).
        padding: obstacle margin (m): every accepted state is at least this far from every
            obstacle. 0 checks the exact geometry.
        self_padding: self margin (m): every accepted state keeps every checked self pair at
            least this far apart. 0 checks the exact geometry.
        self_pairs: ``"matrix"`` (default) or ``"all_non_adjacent"`` (every pair of links that
            are neither joined by a joint nor one body; ignores the SRDF, user pairs and the
            matrix's "always" pairs).
        matrix_samples: random configurations of the collision matrix's "always" test.
    """

    backend: Literal["coal", "fcl"] = "coal"
    self_collision: bool = True
    disabled_pairs: tuple[tuple[str, str], ...] = ()
    srdf: Path | None = None
    padding: float = DEFAULT_PADDING
    self_padding: float = DEFAULT_SELF_PADDING
    self_pairs: Literal["matrix", "all_non_adjacent"] = "matrix"
    matrix_samples: int = DEFAULT_MATRIX_SAMPLES

    def __post_init__(self) -> None:
        for name in ("padding", "self_padding"):
            value = getattr(self, name)
            if not (isinstance(value, (int, float)) and math.isfinite(value) and 0.0 <= value < 0.5):
                raise OptionsError(f"collision {name} must be in [0, 0.5) m, got {value}")
        if self.backend not in BACKENDS:
            raise OptionsError(f"collision backend {self.backend!r} is unknown; choose one of {', '.join(BACKENDS)}")
        if self.self_pairs not in SELF_PAIR_MODES:
            raise OptionsError(
                f"self_pairs {self.self_pairs!r} is unknown; choose one of {', '.join(SELF_PAIR_MODES)}"
            )
        if not (isinstance(self.matrix_samples, int) and self.matrix_samples >= 1):
            raise OptionsError(f"matrix_samples must be an integer >= 1, got {self.matrix_samples!r}")
        for pair in self.disabled_pairs:
            if len(pair) != 2:
                raise OptionsError(f"disabled pair {pair!r} must name exactly two links")
        if self.srdf is not None and not Path(self.srdf).is_file():
            raise OptionsError(f"SRDF file not found: {self.srdf}")

    @property
    def padded(self) -> bool:
        """True when either margin is positive."""
        return self.padding > 0.0 or self.self_padding > 0.0

    def exact(self) -> CollisionOptions:
        """The same options on the exact geometry (both margins 0)."""
        return replace(self, padding=0.0, self_padding=0.0)

    def verifier(self, backend: Literal["coal", "fcl"] | None = None) -> CollisionOptions:
        """Exact geometry with every non-adjacent self pair enabled (optionally another backend):
        the independent re-check of ``--verify`` and of the certified-motion benchmark."""
        return replace(self.exact(), self_pairs="all_non_adjacent", backend=backend or self.backend)


#: A pair is skipped by the capped clearance when its distance lower bound exceeds the smallest
#: distance found by this much (m): far above the narrow phase's error (~1e-6 m at most).
BOUND_SKIP_TOLERANCE = 1e-5


def _no_cached_guess(gd: pin.GeometryData) -> None:
    """Start every GJK of ``gd``'s requests from the default guess, not from the previous
    query's result (pinocchio enables that cache): a distance then depends on the configuration
    alone. With the cache it depends on the query order by up to ~1e-6 m, so skipping or adding
    a query elsewhere (e.g. by the certificate's clearance bound) would change later values."""
    with warnings.catch_warnings():  # coal deprecates the flag, but the flag is what it reads
        warnings.simplefilter("ignore", DeprecationWarning)
        for reqs in (gd.collisionRequests, gd.distanceRequests):
            for req in reqs:
                req.enable_cached_gjk_guess = False


def _coal_shape(ob: Obstacle, pad: float = 0.0) -> coal.CollisionGeometry:
    if is_octree(ob):
        assert ob.occupancy is not None
        return _coal_octree(ob.occupancy)
    ctor = {"box": coal.Box, "sphere": coal.Sphere, "cylinder": coal.Cylinder}.get(ob.type)
    if ctor is not None:
        return ctor(*padded_dims(ob, pad))
    loader = coal.MeshLoader()
    return loader.load(str(ob.file), np.asarray(ob.scale, dtype=float))


class CoalModels(NamedTuple):
    """The pinocchio/coal objects behind :meth:`CollisionChecker.in_collision` for the current
    scene, for profiling each stage of a check (read them; changing them changes the checker)."""

    #: the broad-phase manager of the yes/no check (``pin.computeCollisions(model, data, it, q, True)``)
    broad_phase: Any
    #: the geometry model of every checked pair (scene pairs first, then self pairs)
    geometry_model: pin.GeometryModel
    #: its data (per-pair requests with the pairs' security margins)
    geometry_data: pin.GeometryData


@functools.lru_cache(maxsize=8)
def _coal_octree(occupancy: Any) -> coal.CollisionGeometry:
    """One ``coal.OcTree`` per map (maps are immutable; the planning and exact checkers share it)."""
    return occupancy.coal_octree()


class CollisionChecker:
    """Robot-vs-scene and self-collision checks and clearance queries.

    Args:
        robot: the robot model.
        scene: the obstacles (world frame); ``None`` means no obstacles.
        options: backend, pair filtering and margins; defaults to :class:`CollisionOptions()`.
        reference: a collision-free configuration at which fixed robot geometry is checked
            against the obstacles once (default :meth:`RobotModel.home`). It does not filter
            self pairs.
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
        self._bounds = MotionBounds(robot)
        self.certified_step = self._certified_step()
        #: the obstacle geometry, rebuilt when the scene's world moved
        self._geometry: WorldCached[None] = WorldCached(lambda: self.scene.world, self._build_scene)
        self._geometry.get()

    @property
    def backend(self) -> str:
        """Name of the backend in use."""
        return self.options.backend

    # ------------------------------------------------------------------ set-up
    def _link_of(self, gid: int) -> str:
        gm = self.robot.collision_model
        return str(self.robot.model.frames[gm.geometryObjects[gid].parentFrame].name)

    def _build_self_pairs(self) -> None:
        opts = self.options
        gm = self.robot.collision_model
        self.n_robot_geoms = len(gm.geometryObjects)
        for a, b in opts.disabled_pairs:
            for link in (a, b):
                if link not in self.robot.link_names:
                    raise UnknownNameError("link", link, self.robot.link_names)
        #: the disabled pairs and why (``None`` for ``self_pairs="all_non_adjacent"``)
        self.matrix: CollisionMatrix | None = None
        if opts.self_pairs == "all_non_adjacent":
            disabled = {frozenset(p) for p in adjacent_link_pairs(self.robot)}
        elif opts.srdf is not None:  # the SRDF is the robot's shipped matrix: no sampling
            self.matrix = compute_collision_matrix(
                self.robot, samples=0, srdf=Path(opts.srdf), disabled_pairs=opts.disabled_pairs
            )
            disabled = set(self.matrix.pairs())
        else:
            self.matrix = robot_matrix_without_srdf(
                self.robot, samples=opts.matrix_samples, disabled_pairs=opts.disabled_pairs
            )
            disabled = set(self.matrix.pairs())
        pairs: list[tuple[int, int]] = []
        if opts.self_collision:
            objs = gm.geometryObjects
            for i in range(len(objs)):
                for j in range(i + 1, len(objs)):
                    if joints_adjacent(self.robot, objs[i].parentJoint, objs[j].parentJoint):
                        continue
                    if frozenset((self._link_of(i), self._link_of(j))) in disabled:
                        continue
                    pairs.append((i, j))
        self.self_pairs = pairs

    def _certified_step(self) -> float | None:
        """The certified motion step (see the module docstring), ``None`` when a margin that is
        needed is zero; ``inf`` when nothing can move."""
        opts = self.options
        steps = [math.inf]
        l_obs = self._bounds.obstacle_bound()
        if l_obs > 0.0:
            steps.append(2.0 * opts.padding / l_obs)
        l_self = max((self._bounds.pair_bound(i, j) for i, j in self.self_pairs), default=0.0)
        if l_self > 0.0:
            steps.append(2.0 * opts.self_padding / l_self)
        step = min(steps)
        if step == 0.0:
            return None
        return step * CERTIFIED_STEP_SAFETY if math.isfinite(step) else step

    @property
    def obstacle_speed_bound(self) -> float:
        """L (m per unit joint motion): no geometry point moves faster relative to the world."""
        return self._bounds.obstacle_bound()

    @property
    def self_speed_bound(self) -> float:
        """The largest relative bound L_gh over the checked self pairs (m per unit joint motion)."""
        return max((self._bounds.pair_bound(i, j) for i, j in self.self_pairs), default=0.0)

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
            if is_octree(ob) and (ob.occupancy is None or not ob.occupancy.n_cells):
                continue  # an empty map: nothing to collide with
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
        self._margins = self._pair_margins()
        for gd in (self._gd, self._gd_bp):
            for k, margin in enumerate(self._margins):
                if margin > 0.0:
                    gd.collisionRequests[k].security_margin = margin
        self._bp = pin.BroadPhaseManager_NaiveCollisionManager(self.robot.model, self._gm, self._gd_bp)
        self._gm_dist = self._make_geom_model(obstacles, self.scene_pairs)
        self._gd_dist = self._gm_dist.createData()
        self._dist_subsets: dict[frozenset[str], tuple[list[tuple[int, int]], pin.GeometryModel, pin.GeometryData]] = {}
        self._cap_data: dict[frozenset[str] | None, tuple[pin.GeometryData, float]] = {}
        self._displaced: _DisplacedModel | None = None  # built on the first displaced check
        if self.options.backend == "fcl":
            self._fcl = FclBroadphase(self)
        logger.debug(
            "%s checker: %d scene pairs, %d self pairs, scene %r v%d",
            self.options.backend,
            len(self.scene_pairs),
            len(self.self_pairs),
            self.scene.name,
            self.scene.version,
        )

    @property
    def obstacles_root(self) -> list[tuple[Obstacle, np.ndarray]]:
        """The obstacles checked (empty maps left out) with their 4x4 poses in the robot's root
        frame, for the current scene version."""
        self.sync()
        return list(self._obstacles_root)

    def _pair_margins(self) -> list[float]:
        """Security margin (m) of every pair of :attr:`_gm`: the obstacle padding for mesh
        obstacles (primitive obstacles are inflated instead), the self padding for self pairs."""
        n = self.n_robot_geoms
        out = []
        for _i, j in self.scene_pairs:
            ob = self._obstacles_root[j - n][0]
            out.append(self.options.padding if needs_distance_margin(ob) else 0.0)
        out += [self.options.self_padding] * len(self.self_pairs)
        return out

    def sync(self) -> None:
        """Rebuild the obstacle geometry if the scene changed since the last check."""
        self._geometry.get()

    @property
    def coal_models(self) -> CoalModels:
        """The coal objects of the yes/no check for the current scene (:class:`CoalModels`)."""
        self.sync()
        return CoalModels(self._bp, self._gm, self._gd)

    # ------------------------------------------------------------------ queries
    def in_collision(self, q: np.ndarray) -> bool:
        """True when planning configuration ``q`` collides with the scene or itself."""
        self._geometry.get()
        self.checks += 1
        if self.options.backend == "fcl":
            return self._fcl.in_collision(q)
        return bool(
            pin.computeCollisions(self.robot.model, self.robot.data, self._bp, self.robot.full_configuration(q), True)
        )

    def in_collision_displaced(self, q: np.ndarray, base: np.ndarray) -> bool:
        """True when planning configuration ``q`` collides with the scene or itself while the
        robot's root frame is displaced by the rigid transform ``base`` (4x4, expressed in the
        undisplaced root frame): the whole robot, floating base included, moved by ``base``.

        This is how the disturbance simulator checks a vehicle that the current pushes off its
        planned pose in x, y, z and yaw although only heave and the arm are planned. The same
        pairs and margins as :meth:`in_collision`; self pairs do not see a rigid motion. Root-fixed
        robot geometry is not checked against the scene (as in every query: it never moves).
        coal: the obstacles are placed by ``base^-1`` in a separate geometry model (the planning
        model is untouched); fcl: the robot's objects are placed by ``base``.
        """
        self.sync()
        m = np.asarray(base, dtype=float)
        if m.shape != (4, 4) or not np.all(np.isfinite(m)):
            raise OptionsError(f"base must be a finite 4x4 homogeneous transform, got shape {m.shape}")
        self.checks += 1
        if self.options.backend == "fcl":
            return self._fcl.in_collision(q, m)
        if self._displaced is None:
            self._displaced = _DisplacedModel(self)
        return self._displaced.in_collision(q, m)

    def segment_free(self, q0: np.ndarray, q1: np.ndarray, n: int) -> bool:
        """True when the states ``q0 + (q1 - q0) k / n`` for k = 1..n are collision-free; ``n``
        is raised to :meth:`certified_count` when it is smaller.

        The check order is OMPL's DiscreteMotionValidator's (the end state first, then interval
        midpoints), so colliding motions fail early; ``q0`` itself is not checked (it is known
        valid). Configurations are built for the whole segment at once, which makes this about a
        quarter cheaper per state than one OMPL validity callback each.
        """
        self._geometry.get()
        qs = self.motion_rule().states(np.asarray(q0, dtype=float), np.asarray(q1, dtype=float), n)
        if self.options.backend == "fcl":
            return self._fcl_states_free(qs)
        if not self.robot._simple:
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

    def clearance(self, q: np.ndarray, links: Sequence[str] | None = None, cap: float | None = None,
                  lower: np.ndarray | None = None) -> float:
        """Minimum distance (m) between the robot (or only its ``links``) and any obstacle at
        ``q``; ``inf`` if there is no such pair. With ``cap``: ``min(clearance, cap)``, much
        cheaper where the robot is farther than ``cap`` from everything (one collision query
        with a security margin of ``cap`` decides which pairs need an exact distance at all;
        against a point-cloud octree an exact distance costs milliseconds).

        Zero or negative when in contact (coal reports penetration depth as a negative distance
        for primitive pairs).

        ``lower`` (with ``cap``, coal backend): lower bounds of the distance of each measured pair
        (in the order of the scene pairs of these links; the free-space certificate's
        :meth:`~ahmp_ompl.collision.certificate.ClearanceBound.bounds`). A pair whose bound exceeds the
        smallest distance found so far by :data:`BOUND_SKIP_TOLERANCE` cannot be the nearest and
        gets no exact distance, and there is no collision query (:meth:`_bounded_clearance`).
        """
        self.sync()
        pairs = self.scene_pairs
        gm, gd = self._gm_dist, self._gd_dist
        key: frozenset[str] | None = None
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
            value = self._fcl.clearance(q, {i for i, _ in pairs})
            return value if cap is None else min(value, float(cap))
        if cap is not None:
            return self._capped_clearance(q, gm, key, float(cap), lower)
        idx = pin.computeDistances(self.robot.model, self.robot.data, gm, gd, self.robot.full_configuration(q))
        return float(gd.distanceResults[idx].min_distance)

    def _capped_clearance(self, q: np.ndarray, gm: pin.GeometryModel, key: frozenset[str] | None, cap: float,
                          lower: np.ndarray | None = None) -> float:
        """``min(clearance, cap)`` on the coal distance model ``gm``: pairs closer than ``cap``
        (a collision query with that security margin) get an exact distance, the rest count as
        ``cap``. A function of ``q`` alone (no GJK guess carried between queries)."""
        entry = self._cap_data.get(key)
        if entry is None or entry[1] != cap:
            gd = entry[0] if entry is not None else gm.createData()
            for k in range(len(gm.collisionPairs)):
                gd.collisionRequests[k].security_margin = cap
            _no_cached_guess(gd)
            entry = (gd, cap)
            self._cap_data[key] = entry
        gd = entry[0]
        if lower is not None:
            return self._bounded_clearance(q, gm, gd, cap, lower)
        if not pin.computeCollisions(self.robot.model, self.robot.data, gm, gd, self.robot.full_configuration(q), False):
            return cap
        best = cap
        for k, res in enumerate(gd.collisionResults):
            if res.isCollision():  # placements are current (computeCollisions updated them)
                best = min(best, float(pin.computeDistance(gm, gd, k).min_distance))
        return best

    def _bounded_clearance(self, q: np.ndarray, gm: pin.GeometryModel, gd: pin.GeometryData, cap: float,
                           lower: np.ndarray) -> float:
        """``min(clearance, cap)`` from per-pair distance lower bounds: exact distances of the
        pairs in increasing order of their bounds, until the next bound exceeds the smallest
        distance found (or ``cap``) by :data:`BOUND_SKIP_TOLERANCE`; no collision query. The same
        distances as the collision-query path (same placements, no cached GJK guess), so the
        same value, except for a pair within the narrow phase's tolerance (~1e-6 m) of ``cap``,
        which the security-margin query may call either side of it."""
        if len(lower) != len(gm.collisionPairs):
            raise OptionsError(f"{len(lower)} pair distance bounds given for {len(gm.collisionPairs)} pairs")
        order = np.argsort(lower, kind="stable")
        if not len(order) or float(lower[order[0]]) >= cap + BOUND_SKIP_TOLERANCE:
            return cap
        pin.updateGeometryPlacements(self.robot.model, self.robot.data, gm, gd, self.robot.full_configuration(q))
        best = cap
        for k in order:
            if float(lower[k]) >= best + BOUND_SKIP_TOLERANCE:
                break  # this pair and every later one is farther than best
            best = min(best, float(pin.computeDistance(gm, gd, int(k)).min_distance))
        return best

    def motion_rule(self, resolution: float | None = None) -> MotionRule:
        """The :class:`~ahmp_ompl.collision.rule.MotionRule` of this checker: steps of at most
        ``resolution`` (joint-space; ``None``: the count is given per motion) and never longer
        than :attr:`certified_step`."""
        return MotionRule.of(math.inf if resolution is None else resolution, 1, self.certified_step)

    def certified_count(self, distance: float) -> int:
        """Number of equal steps a motion of joint-space length ``distance`` needs so that each
        is at most :attr:`certified_step` (1 when there is no certified step)."""
        return certified_count(distance, self.certified_step)

    def check_motion(self, q0: np.ndarray, q1: np.ndarray, resolution: float) -> bool:
        """True when the straight joint-space segment q0 → q1 is collision-free at ``q0`` and at
        the states of :meth:`motion_rule` (steps of at most ``resolution``, never coarser than
        :attr:`certified_step`)."""
        q0, q1 = np.asarray(q0, float), np.asarray(q1, float)
        qs = np.vstack([q0[None, :], self.motion_rule(resolution).states(q0, q1)])
        if self.options.backend == "fcl":
            self.sync()
            return self._fcl_states_free(qs)
        return all(not self.in_collision(q) for q in qs)

    def _fcl_states_free(self, qs: np.ndarray) -> bool:
        """fcl: all of ``qs`` collision-free, checked in order by chunks (counts the states
        checked)."""
        bad = self._fcl.first_colliding(qs)
        self.checks += len(qs) if bad is None else bad + 1
        return bad is None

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


class _DisplacedModel:
    """The coal side of :meth:`CollisionChecker.in_collision_displaced`: a copy of the checker's
    collision model (same pairs, same margins, its own broad phase) whose obstacles are moved by
    the inverse of the base displacement before each check. Displacing the robot by ``T`` is
    displacing the world by ``T^-1``; the obstacles are fewer than the robot's geometries."""

    def __init__(self, checker: CollisionChecker) -> None:
        self.c = checker
        self.gm = checker._make_geom_model(checker._obstacle_list, checker.scene_pairs + checker.self_pairs)
        self.gd = self.gm.createData()
        for k, margin in enumerate(checker._margins):
            if margin > 0.0:
                self.gd.collisionRequests[k].security_margin = margin
        n = checker.n_robot_geoms
        self.obstacles = [self.gm.geometryObjects[n + k] for k in range(len(checker._obstacle_list))]
        self.placements = [o.placement.copy() for o in self.obstacles]
        self.bp = pin.BroadPhaseManager_NaiveCollisionManager(checker.robot.model, self.gm, self.gd)

    def in_collision(self, q: np.ndarray, base: np.ndarray) -> bool:
        inv = pin.SE3(base[:3, :3], base[:3, 3]).inverse()
        for obj, placement in zip(self.obstacles, self.placements, strict=True):
            obj.placement = inv * placement
        robot = self.c.robot
        return bool(pin.computeCollisions(robot.model, robot.data, self.bp, robot.full_configuration(q), True))


class MotionBounds:
    """Kinematic bounds on how fast collision geometry moves per unit joint speed (the module
    docstring derives them).

    ``radius[g][j]`` bounds the speed (m/s per rad/s, or per m/s) of any point of robot geometry
    ``g`` due to pinocchio joint ``j`` alone, over all configurations; ``coef[j]`` maps joint j to
    its planning coordinate and multiplier (planning joints 1, mimic followers ``|multiplier|``;
    held joints have none).
    """

    def __init__(self, robot: RobotModel) -> None:
        model, gm = robot.model, robot.collision_model
        self.dof = robot.dof
        self._parents = [int(p) for p in model.parents]
        self.coef: dict[int, tuple[int, float]] = {}
        for k, name in enumerate(robot.joint_names):
            self.coef[int(model.getJointId(name))] = (k, 1.0)
        for (idx_q, _nq), midx, mult, _off, _ in robot._mimics:
            if midx is not None:
                self.coef[robot._joint_id_from_q(idx_q)] = (midx, abs(mult))
        motion = _joint_motions(model)
        travel = _prismatic_travel(robot, motion)
        self.radius: list[dict[int, float]] = []
        self._geom_joint = [int(g.parentJoint) for g in gm.geometryObjects]
        for g in gm.geometryObjects:
            geo = g.geometry
            geo.computeLocalAABB()
            centre = np.asarray(g.placement.act(np.asarray(geo.aabb_center, dtype=float)), dtype=float)
            rho = float(geo.aabb_radius)
            chain = self.ancestors(int(g.parentJoint))  # g's joint first, root last
            radii: dict[int, float] = {}
            for pos, j in enumerate(chain):
                if j == 0 or j not in self.coef:
                    continue
                v, w = motion[j]
                below = chain[:pos][::-1]  # joints after j, outward
                if below:
                    first = np.asarray(model.jointPlacements[below[0]].translation, dtype=float)
                    d = _perp(first, w) + sum(
                        float(np.linalg.norm(model.jointPlacements[b].translation)) for b in below[1:]
                    )
                    d += float(np.linalg.norm(centre)) + rho + sum(travel.get(b, 0.0) for b in below)
                else:
                    d = _perp(centre, w) + rho
                radii[j] = float(np.linalg.norm(v)) + float(np.linalg.norm(w)) * d
            self.radius.append(radii)

    def ancestors(self, j: int) -> list[int]:
        """Joint ``j`` and its ancestors up to the universe (0), innermost first."""
        out = [j]
        while j != 0:
            j = self._parents[j]
            out.append(j)
        return out

    def vector(self, g: int, exclude: frozenset[int] = frozenset()) -> np.ndarray:
        """Per planning coordinate bound r_g (length dof), without the joints in ``exclude``."""
        out = np.zeros(self.dof)
        for j, r in self.radius[g].items():
            if j not in exclude:
                k, mult = self.coef[j]
                out[k] += mult * r
        return out

    def geometry_bound(self, g: int) -> float:
        """L_g: speed bound of geometry ``g`` relative to the world per unit joint speed."""
        return float(np.linalg.norm(self.vector(g)))

    def obstacle_bound(self) -> float:
        """L_obs = max over robot geometries of L_g."""
        return max((self.geometry_bound(g) for g in range(len(self.radius))), default=0.0)

    def pair_bound(self, g: int, h: int) -> float:
        """L_gh: bound on the rate of change of the distance between geometries g and h."""
        gm_j = self._joint_of(g), self._joint_of(h)
        common = frozenset(self.ancestors(gm_j[0])) & frozenset(self.ancestors(gm_j[1]))
        return float(np.linalg.norm(self.vector(g, common) + self.vector(h, common)))

    def _joint_of(self, g: int) -> int:
        return self._geom_joint[g]


def _perp(p: np.ndarray, axis: np.ndarray) -> float:
    """Distance of point ``p`` from the line through the origin along ``axis`` (|p| if axis is 0)."""
    n = float(np.linalg.norm(axis))
    if n == 0.0:
        return float(np.linalg.norm(p))
    a = axis / n
    return float(np.linalg.norm(p - np.dot(p, a) * a))


def _joint_motions(model: pin.Model) -> dict[int, tuple[np.ndarray, np.ndarray]]:
    """(linear, angular) motion subspace of every 1-DOF joint in its own frame (the LOCAL joint
    Jacobian column of its velocity; constant for revolute, prismatic and continuous joints)."""
    data = model.createData()
    q = pin.neutral(model)
    pin.computeJointJacobians(model, data, q)
    out = {}
    for j in range(1, model.njoints):
        if model.nvs[j] != 1:
            continue
        jac = np.asarray(pin.getJointJacobian(model, data, j, pin.ReferenceFrame.LOCAL), dtype=float)
        col = jac.reshape(6, model.nv)[:, model.idx_vs[j]]  # a 1-DOF model's Jacobian comes back 1-D
        out[j] = (col[:3], col[3:])
    return out


def _prismatic_travel(robot: RobotModel, motion: dict[int, tuple[np.ndarray, np.ndarray]]) -> dict[int, float]:
    """Largest displacement (m) of every prismatic joint from its zero, over its limits."""
    model = robot.model
    out: dict[int, float] = {}
    for j, (v, w) in motion.items():
        if float(np.linalg.norm(v)) > 0.0 and float(np.linalg.norm(w)) == 0.0:
            lo = float(model.lowerPositionLimit[model.idx_qs[j]])
            hi = float(model.upperPositionLimit[model.idx_qs[j]])
            bound = max(abs(lo), abs(hi))
            out[j] = bound if math.isfinite(bound) else 1e3
    return out
