"""Self-collision matrix built the way MoveIt's Setup Assistant builds it.

A pair of robot links (links that carry collision geometry) is *disabled* — never checked against
each other — only for one of these reasons, in this order of precedence:

``adjacent``
    the two links are joined by a joint of the kinematic tree, or they are one rigid body
    (links welded by fixed joints ride on one pinocchio joint, so they can never move apart).
    In pinocchio terms: the geometries' parent joints are equal, or one is the parent of the other.
``always``
    the pair collides in *every one* of ``samples`` seeded random configurations drawn uniformly
    within the joint limits (held joints at their held values). Such a pair is a modelling artefact
    (overlapping shells of a joint housing); checking it would make every configuration invalid.
``srdf``
    an SRDF ``<disable_collisions>`` entry.
``user``
    a pair the caller lists explicitly (:attr:`CollisionOptions.disabled_pairs`).

Never disabled: a pair because it touches in one reference pose (the old "default contacts"
filter switched real arm-vs-hull pairs off when that pose was folded), and pairs that were never
seen colliding (MoveIt's optional "Never" is a speed-up that trades safety away; the checker's
broad phase already makes far-apart pairs cheap).

Computing the "always" pairs is cheap even for many samples: every candidate pair is dropped at its
first collision-free sample, and sampling stops once no candidate is left. Matrices are cached in
memory per URDF hash, planning/held joints, sample count, seed and SRDF content.
"""

from __future__ import annotations

import hashlib
import logging
from collections.abc import Iterable
from dataclasses import dataclass
from pathlib import Path
from typing import Literal

import numpy as np
import pinocchio as pin

from ..errors import OptionsError, UnknownNameError
from ..robot import RobotModel
from ..srdf import read_disabled_collisions

logger = logging.getLogger(__name__)

#: Default number of random configurations for the "always in collision" test. MoveIt's Setup
#: Assistant defaults to 10,000; the candidate elimination makes that cost a few milliseconds on
#: the UVMS (most pairs drop out in the first samples), so we keep MoveIt's figure.
DEFAULT_MATRIX_SAMPLES = 10_000

#: Reasons a pair can be disabled, and the SRDF ``reason`` attribute written for each (MoveIt's
#: vocabulary: Adjacent, Always, User; an entry read from an SRDF is written back as ``User``).
Reason = Literal["adjacent", "always", "srdf", "user"]
SRDF_REASONS: dict[str, str] = {"adjacent": "Adjacent", "always": "Always", "srdf": "User", "user": "User"}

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

    def to_srdf(self, robot_name: str) -> str:
        """An SRDF document holding one ``<disable_collisions>`` entry per disabled pair."""
        # deferred: xml.sax.saxutils imports urllib.request (http, ssl, email), which no query needs
        from xml.sax.saxutils import quoteattr  # noqa: PLC0415

        lines = [
            '<?xml version="1.0"?>',
            f"<!-- Self-collision matrix: adjacent links, pairs colliding in all of {self.drawn} random "
            f"configurations (seed {self.seed}), SRDF and user entries. Written by ahmp robot srdf. -->",
            f"<robot name={quoteattr(robot_name)}>",
        ]
        for p in self.disabled:
            lines.append(
                f"  <disable_collisions link1={quoteattr(p.link_a)} link2={quoteattr(p.link_b)} "
                f"reason={quoteattr(SRDF_REASONS[p.reason])}/>"
            )
        lines.append("</robot>")
        return "\n".join(lines) + "\n"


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


def _cache_key(robot: RobotModel, samples: int, seed: int, srdf: Path | None, user: frozenset[frozenset[str]]) -> tuple[object, ...]:
    srdf_hash = hashlib.sha256(Path(srdf).read_bytes()).hexdigest() if srdf is not None else None
    held = tuple(sorted(robot.fixed_values.items()))
    users = tuple(sorted(tuple(sorted(p)) for p in user))
    return (robot.urdf_hash, robot.joint_names, held, samples, seed, srdf_hash, users)


def compute_collision_matrix(
    robot: RobotModel,
    *,
    samples: int = DEFAULT_MATRIX_SAMPLES,
    seed: int = 0,
    srdf: Path | None = None,
    disabled_pairs: Iterable[tuple[str, str]] = (),
) -> CollisionMatrix:
    """The self-collision matrix of ``robot`` (see the module docstring for the four reasons).

    Args:
        robot: the robot (its planning joints are sampled within their limits, held joints stay
            at their held values).
        samples: random configurations for the "always in collision" test; 0 skips the test.
        seed: seed of those configurations.
        srdf: an SRDF whose ``<disable_collisions>`` entries are added (reason ``srdf``).
        disabled_pairs: user pairs (reason ``user``).

    Raises:
        OptionsError: ``samples`` is negative.
        UnknownNameError: an SRDF or user pair names a link the robot does not have.
        InputError: the SRDF cannot be read.
    """
    if samples < 0:
        raise OptionsError(f"collision-matrix samples must be >= 0, got {samples}")
    user = frozenset(frozenset(p) for p in disabled_pairs)
    key = _cache_key(robot, samples, seed, srdf, user)
    if key in _CACHE:
        return _CACHE[key]
    reasons: dict[tuple[str, str], Reason] = {}
    for pair in adjacent_link_pairs(robot):
        reasons[pair] = "adjacent"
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
    if srdf is not None:
        for a, b, _why in read_disabled_collisions(Path(srdf)):
            _check_links(robot, (a, b), f"SRDF {srdf}")
            reasons.setdefault(_ordered(a, b), "srdf")
    for p in user:
        names = sorted(p)
        _check_links(robot, names, "disabled pair")
        if len(names) == 2:
            reasons.setdefault(_ordered(names[0], names[1]), "user")
    order = {"adjacent": 0, "always": 1, "srdf": 2, "user": 3}
    disabled = tuple(
        DisabledPair(a, b, why) for (a, b), why in sorted(reasons.items(), key=lambda kv: (order[kv[1]], kv[0]))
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
