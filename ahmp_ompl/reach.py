"""A guaranteed bound of where a link can go: the reach check that refuses an out-of-reach
position goal before any inverse kinematics runs.

Walking the kinematic chain from the root to the link, the set of positions the link's origin
can take is kept inside a box (in the root frame) grown by a ball of radius ``r``. While every
joint met so far is prismatic (a vehicle's x, y or heave), orientations are known and each
prismatic joint stretches the box along its axis over its limits. From the first revolute joint
on, orientations are unknown, so every later offset adds its length to ``r`` and every later
prismatic joint its largest travel. Every joint moves within its limits (held joints too, so the
bound holds whatever they are held at). The true workspace lies inside the bound, so a target
farther than ``r`` from the box is unreachable for certain, and saying so costs microseconds,
where damped least squares from many seeds takes seconds to give up.

Joints whose travel has no bound (a floating base, a planar joint, unlimited prismatic
limits) or kinds this walk does not know give no bound (``None``): the IK then decides alone.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from .errors import UnreachableGoalError
from .robot import RobotModel

__all__ = ["REACH_TOLERANCE", "ReachBound", "check_reach", "reach_bound"]

#: Slack (m) added to the bound before a target is called out of reach: well above float
#: round-off of the chain's sums, below any goal tolerance a user would notice.
REACH_TOLERANCE = 1e-6

#: pinocchio joint kinds that only rotate (their axis or axes do not matter to the bound).
_ROTATING = ("RX", "RY", "RZ", "RevoluteUnaligned", "RUBX", "RUBY", "RUBZ", "RevoluteUnboundedUnaligned",
             "Spherical", "SphericalZYX")
#: pinocchio prismatic kinds and their axis in the joint frame (``None``: the model's ``axis``).
_PRISMATIC = {"PX": (1.0, 0.0, 0.0), "PY": (0.0, 1.0, 0.0), "PZ": (0.0, 0.0, 1.0), "PrismaticUnaligned": None}


@dataclass(frozen=True)
class ReachBound:
    """Positions a link's origin can take lie within ``radius`` of the box ``[lower, upper]``
    (root frame, m)."""

    link: str
    lower: np.ndarray
    upper: np.ndarray
    radius: float

    def distance_outside(self, point: np.ndarray) -> float:
        """How far (m) ``point`` lies beyond the bound (<= 0: inside it)."""
        p = np.asarray(point, dtype=float).reshape(3)
        gap = np.maximum(np.maximum(self.lower - p, p - self.upper), 0.0)
        return float(np.linalg.norm(gap)) - self.radius

    def describe(self) -> str:
        """The bound in words, for messages."""
        box = ", ".join(f"{a} {lo:.3f}..{hi:.3f}" for a, lo, hi in zip("xyz", self.lower, self.upper, strict=True))
        return f"within {self.radius:.3f} m of the box {box} m"


def _kind(joint: pin.JointModel) -> str:
    return str(joint.shortname()).removeprefix("JointModel")


def reach_bound(robot: RobotModel, link: str) -> ReachBound | None:
    """The :class:`ReachBound` of ``link`` (module docstring), ``None`` when a joint on its chain
    has unbounded travel or a kind the walk does not know.

    Raises:
        UnknownNameError: ``link`` is not a link of the robot (the message lists them).
    """
    model = robot.model
    frame = model.frames[robot.frame_id(link)]
    chain: list[int] = []
    jid = int(frame.parentJoint)
    while jid > 0:
        chain.append(jid)
        jid = int(model.parents[jid])
    chain.reverse()
    rot = np.eye(3)
    lo, hi = np.zeros(3), np.zeros(3)
    radius = 0.0
    known = True  # orientation of the current frame known (only prismatic joints so far)
    lower_q, upper_q = model.lowerPositionLimit, model.upperPositionLimit

    def offset(placement: pin.SE3) -> None:
        nonlocal rot, lo, hi, radius
        t = np.asarray(placement.translation, dtype=float)
        if known:
            lo, hi = lo + rot @ t, hi + rot @ t
            rot = rot @ np.asarray(placement.rotation, dtype=float)
        else:
            radius += float(np.linalg.norm(t))

    for jid in chain:
        offset(model.jointPlacements[jid])
        joint = model.joints[jid]
        kind = _kind(joint)
        if kind in _ROTATING:
            known = False
            continue
        if kind not in _PRISMATIC:
            return None
        a, b = float(lower_q[joint.idx_q]), float(upper_q[joint.idx_q])
        if not (math.isfinite(a) and math.isfinite(b)):
            return None
        axis_local = _PRISMATIC[kind]
        axis = np.asarray(joint.axis if axis_local is None else axis_local, dtype=float)
        axis = axis / np.linalg.norm(axis)
        if known:
            ends = np.stack([rot @ axis * a, rot @ axis * b])
            lo, hi = lo + ends.min(axis=0), hi + ends.max(axis=0)
        else:
            radius += max(abs(a), abs(b))
    offset(frame.placement)
    return ReachBound(link, lo, hi, radius)


def check_reach(robot: RobotModel, link: str, target: np.ndarray, what: str) -> None:
    """Refuse a position ``target`` (root frame) that ``link`` cannot reach for certain.

    Raises:
        UnreachableGoalError: ``target`` lies beyond :func:`reach_bound`; the message names
            ``what``, the distance and the bound, and says that no IK was run.
    """
    bound = reach_bound(robot, link)
    if bound is None:
        return
    p = np.asarray(target, dtype=float).reshape(3)
    beyond = bound.distance_outside(p)
    if beyond > REACH_TOLERANCE:
        shown = ", ".join(f"{v:g}" for v in p)
        raise UnreachableGoalError(
            f"{what}: position ({shown}) m (robot root frame) is unreachable, out of reach of link {link!r}: "
            f"{beyond:.3f} m beyond everywhere it can go ({bound.describe()}, from the joint limits); "
            "no IK was run"
        )
