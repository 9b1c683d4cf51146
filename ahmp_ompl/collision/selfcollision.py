"""Self-collision matrix built the way MoveIt's Setup Assistant builds it.

A pair of robot links (links that carry collision geometry) is *disabled* — never checked against
each other — only for one of these reasons, in this order of precedence:

``adjacent``
    the two links are joined by a joint of the kinematic tree, or they are one rigid body
    (links welded by fixed joints ride on one pinocchio joint, so they can never move apart).
    In pinocchio terms: the geometries' parent joints are equal, or one is the parent of the other.
``rigid``
    the two links cannot move relative to each other while the planning joints move: every joint
    between them is held (a Panda's two fingers when only its arm is planned). Their distance is
    the same in every configuration, so checking them cannot tell one state from another.
    (The independent verifier, ``self_pairs="all_non_adjacent"``, still checks them exactly.)
``always``
    the pair collides in *every one* of ``samples`` seeded random configurations drawn uniformly
    within the joint limits (held joints at their held values). Such a pair is a modelling artefact
    (overlapping shells of a joint housing); checking it would make every configuration invalid.
``default``
    only when asked (``ahmp robot srdf --disable-default``, MoveIt Setup Assistant's "Default"):
    the pair is in collision, or closer than the planner's self margin (5 mm), in the default pose
    (every joint at 0, or at the middle of its limits where 0 is outside them, as MoveIt sets it;
    or a named group state). Such a pair is never
    checked again in any pose: use it only for contacts that are modelling artefacts.
``srdf``
    an SRDF ``<disable_collisions>`` entry.
``user``
    a pair the caller lists explicitly (:attr:`CollisionOptions.disabled_pairs`).

Never disabled unless asked: a pair because it touches in one reference pose (the old "default
contacts" filter switched real arm-vs-hull pairs off when that pose was folded), and never: pairs that were never
seen colliding (MoveIt's optional "Never" is a speed-up that trades safety away; the checker's
broad phase already makes far-apart pairs cheap).

Computing the "always" pairs is cheap even for many samples: every candidate pair is dropped at its
first collision-free sample, and sampling stops once no candidate is left. Matrices are cached in
memory per URDF hash, planning/held joints, sample count, seed and SRDF content.
"""

from __future__ import annotations

import hashlib
import logging
import weakref
from collections.abc import Iterable
from dataclasses import dataclass
from pathlib import Path
from typing import Literal

import numpy as np
import pinocchio as pin

from ..errors import OptionsError, UnknownNameError
from ..robot import RobotModel
from ..srdf import merge_disabled_collisions, read_disabled_collisions

logger = logging.getLogger(__name__)

#: Default number of random configurations for the "always in collision" test. MoveIt's Setup
#: Assistant defaults to 10,000; the candidate elimination makes that cost a few milliseconds on
#: the UVMS (most pairs drop out in the first samples), so we keep MoveIt's figure.
DEFAULT_MATRIX_SAMPLES = 10_000

#: Reasons a pair can be disabled, and the SRDF ``reason`` attribute written for each (MoveIt's
#: vocabulary: Adjacent, Always, User; an entry read from an SRDF is written back as ``User``).
Reason = Literal["adjacent", "rigid", "always", "default", "srdf", "user"]
SRDF_REASONS: dict[str, str] = {
    "adjacent": "Adjacent", "rigid": "Rigid", "always": "Always", "default": "Default", "srdf": "User", "user": "User",
}
#: Precedence of the reasons (a pair is listed under the first that applies).
REASON_ORDER: dict[str, int] = {"adjacent": 0, "rigid": 1, "always": 2, "default": 3, "srdf": 4, "user": 5}

_BODIES: weakref.WeakKeyDictionary[RobotModel, tuple[int, ...]] = weakref.WeakKeyDictionary()

#: Margin (m) of the "default" test: pairs closer than this in the default pose are disabled, so
#: that pose passes the planner's self margin (``collision.DEFAULT_SELF_PADDING``, 5 mm) as well as
#: MoveIt's contact test.
DEFAULT_POSE_MARGIN = 0.005

_CACHE: dict[tuple[object, ...], CollisionMatrix] = {}


@dataclass(frozen=True)
class DisabledPair:
    """One disabled link pair and why it is disabled (see the module docstring)."""

    link_a: str
    link_b: str
    reason: Reason


@dataclass(frozen=True)
class CollisionMatrix:
    """The disabled self-collision pairs of a robot.

    Attributes:
        disabled: each disabled pair once (``link_a`` < ``link_b``), sorted by reason then names.
        samples: random configurations used for the "always" test (0 when it was not run).
        seed: seed of those samples.
        drawn: configurations actually drawn (fewer than ``samples`` when every candidate pair
            was seen free before the last one: the test stops there).
    """

    disabled: tuple[DisabledPair, ...]
    samples: int
    seed: int
    drawn: int = 0

    def pairs(self) -> frozenset[frozenset[str]]:
        """The disabled pairs as unordered link-name sets."""
        return frozenset(frozenset((p.link_a, p.link_b)) for p in self.disabled)

    def by_reason(self, reason: Reason) -> tuple[tuple[str, str], ...]:
        """The ``(link_a, link_b)`` pairs disabled for ``reason``."""
        return tuple((p.link_a, p.link_b) for p in self.disabled if p.reason == reason)

    def srdf_entries(self, *, inputs: bool = False) -> tuple[tuple[str, str, str], ...]:
        """``(link1, link2, SRDF reason)`` of every pair this matrix computed (adjacent, always,
        default): the ``<disable_collisions>`` block ``ahmp robot srdf`` writes; with ``inputs``
        also the SRDF and user pairs (as ``User``). Rigid pairs depend on which joints are held:
        they are never written."""
        written = ("adjacent", "always", "default", "srdf", "user") if inputs else ("adjacent", "always", "default")
        return tuple((p.link_a, p.link_b, SRDF_REASONS[p.reason]) for p in self.disabled if p.reason in written)

    def to_srdf(self, robot_name: str) -> str:
        """A new SRDF document holding the computed ``<disable_collisions>`` block
        (:func:`ahmp_ompl.srdf.merge_disabled_collisions` merges it into an existing one)."""
        return merge_disabled_collisions(None, self.srdf_entries(inputs=True), robot_name, self.summary()).text

    def summary(self) -> str:
        """One line saying how the computed pairs were found (the written block's comment)."""
        return (f"adjacent links, pairs colliding in all of {self.drawn} random configurations drawn "
                f"(seed {self.seed})" + (", pairs in collision in the default pose (Default)"
                                         if self.by_reason("default") else ""))


def geometry_links(robot: RobotModel) -> tuple[str, ...]:
    """Links that carry collision geometry, in geometry order (each once)."""
    out: list[str] = []
    for g in robot.collision_model.geometryObjects:
        name = str(robot.model.frames[g.parentFrame].name)
        if name not in out:
            out.append(name)
    return tuple(out)


def _link_joint(robot: RobotModel) -> dict[str, int]:
    """Pinocchio joint (rigid body) of every geometry-carrying link."""
    return {
        str(robot.model.frames[g.parentFrame].name): int(g.parentJoint)
        for g in robot.collision_model.geometryObjects
    }


def joints_adjacent(robot: RobotModel, ja: int, jb: int) -> bool:
    """True when pinocchio joints ``ja`` and ``jb`` are one body or parent and child."""
    parents = robot.model.parents
    return ja == jb or parents[ja] == jb or parents[jb] == ja


def rigid_bodies(robot: RobotModel) -> tuple[int, ...]:
    """For every pinocchio joint, the nearest joint at or above it that moves when the planning
    joints move (a planning joint or a mimic of one; 0 for the root): joints with one value are
    one rigid body, because every joint between them is fixed or held."""
    if robot in _BODIES:
        return _BODIES[robot]
    model = robot.model
    moving = {int(model.getJointId(n)) for n in robot.joint_names}
    for j in robot.joints.values():
        if j.mimic is not None and j.mimic[0] in robot.joint_names and model.existJointName(j.name):
            moving.add(int(model.getJointId(j.name)))
    body = [0] * model.njoints
    for jid in range(1, model.njoints):  # pinocchio numbers parents before children
        body[jid] = jid if jid in moving else body[model.parents[jid]]
    _BODIES[robot] = tuple(body)
    return _BODIES[robot]


def rigid_link_pairs(robot: RobotModel) -> tuple[tuple[str, str], ...]:
    """Pairs of geometry-carrying links that are not adjacent but cannot move relative to each
    other (joined only through held joints, see :func:`rigid_bodies`)."""
    body = rigid_bodies(robot)
    parents = robot.model.parents
    joint_of = _link_joint(robot)
    links = geometry_links(robot)

    def up(b: int) -> int:
        return body[parents[b]] if b > 0 else -1

    out = []
    for i, a in enumerate(links):
        for b in links[i + 1 :]:
            ja, jb = joint_of[a], joint_of[b]
            if joints_adjacent(robot, ja, jb):
                continue
            ba, bb = body[ja], body[jb]
            if ba == bb or up(ba) == bb or up(bb) == ba:
                out.append(_ordered(a, b))
    return tuple(out)


def default_pose(robot: RobotModel) -> np.ndarray:
    """MoveIt's default values of the planning joints: 0 where 0 is within the limits, else the
    middle of the limits (``JointModel::getVariableDefaultPositions``)."""
    mid = 0.5 * (robot.lower + robot.upper)
    zero_ok = (robot.lower <= 0.0) & (robot.upper >= 0.0)
    return np.where(zero_ok | robot.continuous, 0.0, mid)


def adjacent_link_pairs(robot: RobotModel) -> tuple[tuple[str, str], ...]:
    """Pairs of geometry-carrying links that are joined by a joint or are one rigid body."""
    joint_of = _link_joint(robot)
    links = geometry_links(robot)
    out = []
    for i, a in enumerate(links):
        for b in links[i + 1 :]:
            if joints_adjacent(robot, joint_of[a], joint_of[b]):
                out.append(_ordered(a, b))
    return tuple(out)


def _ordered(a: str, b: str) -> tuple[str, str]:
    return (a, b) if a <= b else (b, a)


def _check_links(robot: RobotModel, names: Iterable[str], where: str) -> None:
    for link in names:
        if link not in robot.link_names:
            raise UnknownNameError(f"link ({where})", link, robot.link_names)


def _always_colliding(
    robot: RobotModel, candidates: list[tuple[str, str]], samples: int, seed: int
) -> tuple[tuple[tuple[str, str], ...], int]:
    """The candidate link pairs that collide (exact geometry) in every one of ``samples``
    uniform random configurations (a pair leaves the candidate set at its first free sample),
    and the configurations drawn (fewer once no candidate is left)."""
    gm = robot.collision_model
    link_of = [str(robot.model.frames[g.parentFrame].name) for g in gm.geometryObjects]
    alive = set(candidates)
    rng = np.random.default_rng(seed)
    lower, upper = robot.lower, robot.upper
    built: set[tuple[str, str]] | None = None
    geom_pairs: list[tuple[int, int]] = []
    data_k: pin.GeometryData | None = None
    model_k: pin.GeometryModel | None = None
    drawn = 0
    for _ in range(samples):
        if not alive:
            break
        drawn += 1
        if built != alive:  # rebuild the pair list only when candidates dropped out
            geom_pairs = [
                (i, j)
                for i in range(len(link_of))
                for j in range(i + 1, len(link_of))
                if _ordered(link_of[i], link_of[j]) in alive
            ]
            model_k = gm.copy()
            for i, j in geom_pairs:
                model_k.addCollisionPair(pin.CollisionPair(i, j))
            data_k = model_k.createData()
            built = set(alive)
        assert model_k is not None and data_k is not None
        q = robot.full_configuration(rng.uniform(lower, upper))
        pin.computeCollisions(robot.model, robot.data, model_k, data_k, q, False)
        hit = {
            _ordered(link_of[i], link_of[j])
            for k, (i, j) in enumerate(geom_pairs)
            if data_k.collisionResults[k].isCollision()
        }
        alive &= hit
    return tuple(sorted(alive)), drawn


def _colliding_at(robot: RobotModel, candidates: list[tuple[str, str]], q: np.ndarray,
                  margin: float) -> tuple[tuple[str, str], ...]:
    """The candidate link pairs closer than ``margin`` (m; 0: in contact) at planning
    configuration ``q``."""
    gm = robot.collision_model
    link_of = [str(robot.model.frames[g.parentFrame].name) for g in gm.geometryObjects]
    wanted = set(candidates)
    geom_pairs = [(i, j) for i in range(len(link_of)) for j in range(i + 1, len(link_of))
                  if _ordered(link_of[i], link_of[j]) in wanted]
    model_k = gm.copy()
    for i, j in geom_pairs:
        model_k.addCollisionPair(pin.CollisionPair(i, j))
    data_k = model_k.createData()
    for k in range(len(geom_pairs)):
        data_k.collisionRequests[k].security_margin = margin
    pin.computeCollisions(robot.model, robot.data, model_k, data_k, robot.full_configuration(q), False)
    return tuple(sorted({_ordered(link_of[i], link_of[j]) for k, (i, j) in enumerate(geom_pairs)
                         if data_k.collisionResults[k].isCollision()}))


def _cache_key(robot: RobotModel, samples: int, seed: int, srdf: Path | None, user: frozenset[frozenset[str]],
               default: np.ndarray | None = None) -> tuple[object, ...]:
    srdf_hash = hashlib.sha256(Path(srdf).read_bytes()).hexdigest() if srdf is not None else None
    held = tuple(sorted(robot.fixed_values.items()))
    users = tuple(sorted(tuple(sorted(p)) for p in user))
    pose = None if default is None else tuple(float(x) for x in default)
    return (robot.urdf_hash, robot.joint_names, held, samples, seed, srdf_hash, users, pose)


def compute_collision_matrix(
    robot: RobotModel,
    *,
    samples: int = DEFAULT_MATRIX_SAMPLES,
    seed: int = 0,
    srdf: Path | None = None,
    disabled_pairs: Iterable[tuple[str, str]] = (),
    default_pose: np.ndarray | None = None,
) -> CollisionMatrix:
    """The self-collision matrix of ``robot`` (see the module docstring for the reasons).

    Args:
        robot: the robot (its planning joints are sampled within their limits, held joints stay
            at their held values).
        samples: random configurations for the "always in collision" test; 0 skips the test.
        seed: seed of those configurations.
        srdf: an SRDF whose ``<disable_collisions>`` entries are added (reason ``srdf``).
        disabled_pairs: user pairs (reason ``user``).
        default_pose: a planning configuration: pairs in collision there are disabled (reason
            ``default``, MoveIt's "Default"; see the module docstring for why this is unsafe);
            ``None`` (default) disables none.

    Raises:
        OptionsError: ``samples`` is negative.
        UnknownNameError: an SRDF or user pair names a link the robot does not have.
        InputError: the SRDF cannot be read.
    """
    if samples < 0:
        raise OptionsError(f"collision-matrix samples must be >= 0, got {samples}")
    user = frozenset(frozenset(p) for p in disabled_pairs)
    key = _cache_key(robot, samples, seed, srdf, user, default_pose)
    if key in _CACHE:
        return _CACHE[key]
    reasons: dict[tuple[str, str], Reason] = {}
    for pair in adjacent_link_pairs(robot):
        reasons[pair] = "adjacent"
    for pair in rigid_link_pairs(robot):
        reasons.setdefault(pair, "rigid")
    links = geometry_links(robot)
    candidates = [
        (a, b) for i, a in enumerate(links) for b in links[i + 1 :] if _ordered(a, b) not in reasons
    ]
    candidates = [_ordered(a, b) for a, b in candidates]
    drawn = 0
    if samples > 0:
        always, drawn = _always_colliding(robot, candidates, samples, seed)
        for pair in always:
            reasons[pair] = "always"
    if default_pose is not None:
        left = [p for p in candidates if p not in reasons]
        q_default = robot.validate_configuration(default_pose, "default pose")
        for pair in _colliding_at(robot, left, q_default, DEFAULT_POSE_MARGIN):
            reasons[pair] = "default"
    if srdf is not None:
        for a, b, _why in read_disabled_collisions(Path(srdf)):
            _check_links(robot, (a, b), f"SRDF {srdf}")
            reasons.setdefault(_ordered(a, b), "srdf")
    for p in user:
        names = sorted(p)
        _check_links(robot, names, "disabled pair")
        if len(names) == 2:
            reasons.setdefault(_ordered(names[0], names[1]), "user")
    disabled = tuple(
        DisabledPair(a, b, why) for (a, b), why in sorted(reasons.items(), key=lambda kv: (REASON_ORDER[kv[1]], kv[0]))
    )
    matrix = CollisionMatrix(disabled, samples, seed, drawn)
    _CACHE[key] = matrix
    return matrix


def robot_matrix_without_srdf(
    robot: RobotModel, *, samples: int = DEFAULT_MATRIX_SAMPLES, disabled_pairs: Iterable[tuple[str, str]] = ()
) -> CollisionMatrix:
    """The matrix of a robot loaded without an SRDF (seed 0), with one info line the first time it
    is computed in the process (how many pairs, and how to ship them)."""
    key = _cache_key(robot, samples, 0, None, frozenset(frozenset(p) for p in disabled_pairs))
    fresh = key not in _CACHE
    matrix = compute_collision_matrix(robot, samples=samples, seed=0, disabled_pairs=disabled_pairs)
    if fresh:
        counts = {r: len(matrix.by_reason(r)) for r in ("adjacent", "always", "user")}
        logger.info(
            "%s has no SRDF: self-collision matrix computed from %d samples, %d pairs disabled "
            "(%d adjacent, %d always in collision, %d user); 'ahmp robot srdf' writes it for shipping",
            robot.urdf_path.name, matrix.samples, len(matrix.disabled),
            counts["adjacent"], counts["always"], counts["user"],
        )
    return matrix
