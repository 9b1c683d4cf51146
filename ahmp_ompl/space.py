"""OMPL set-up for a robot in a scene: state space, validity checking, planning with OMPL planners.

:class:`PlanningContext` ties a :class:`RobotModel`, a :class:`Scene` and a
:class:`CollisionChecker` to one ``ob.SpaceInformation`` (a ``RealVectorStateSpace`` bounded by the
planning joints' limits; continuous joints get [-pi, pi]). Motion checks run at a fixed joint-space
step (:attr:`PlanningContext.motion_step`: the smaller of ``motion_resolution`` and the planning
checker's certified step, converted to OMPL's fraction of the space's maximum extent), used by
OMPL's DiscreteMotionValidator and by :class:`BatchMotionValidator` alike.

Every path returned by :meth:`PlanningContext.plan` is re-checked densely (at a quarter of the
motion resolution, with the same checker) before it is returned; a path that fails that check is
reported as ``invalid_path`` and never returned as a solution.
"""

from __future__ import annotations

import contextlib
import logging
import math
import time
from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from ompl import base as ob
from ompl import geometric as og
from ompl import util as ou

from .collision import CollisionChecker, CollisionOptions
from .errors import ConfigurationError, OptionsError, UnknownNameError
from .robot import RobotModel
from .scene import Scene

logger = logging.getLogger(__name__)

#: OMPL planners selectable by name (the AHMP planner registers itself as "ahmp" in the CLI).
OMPL_PLANNERS: dict[str, Callable[[ob.SpaceInformation], ob.Planner]] = {
    "rrt": og.RRT,
    "rrtconnect": og.RRTConnect,
    "prm": og.PRM,
    "prmstar": og.PRMstar,
}

#: Factor between the planning motion resolution and the dense re-check of returned paths: a
#: quarter, i.e. 0.005 rad for the default 0.02. At half (0.01) about 5 % of the simplified tank
#: paths passed the re-check yet penetrated the block by 0.01-0.13 mm at 0.005 (both backends).
DENSE_RECHECK_FACTOR = 0.25

#: Re-plans (each at half the previous motion resolution) after a path fails the dense re-check.
MAX_REPLANS = 3

_STATUS_NAMES = {
    ob.PlannerStatus.EXACT_SOLUTION: "exact_solution",
    ob.PlannerStatus.APPROXIMATE_SOLUTION: "approximate_solution",
    ob.PlannerStatus.TIMEOUT: "timeout",
    ob.PlannerStatus.INVALID_START: "invalid_start",
    ob.PlannerStatus.INVALID_GOAL: "invalid_goal",
    ob.PlannerStatus.UNRECOGNIZED_GOAL_TYPE: "unrecognized_goal_type",
    ob.PlannerStatus.CRASH: "crash",
    ob.PlannerStatus.ABORT: "abort",
    ob.PlannerStatus.INFEASIBLE: "infeasible",
    ob.PlannerStatus.UNKNOWN: "unknown",
}


def status_name(status: ob.PlannerStatus) -> str:
    """Snake-case name of an OMPL planner status (``exact_solution``, ``timeout``, ...)."""
    return _STATUS_NAMES.get(status.getStatus(), str(status).lower().replace(" ", "_"))


_seeded: list[int] = []


def seed_ompl(seed: int) -> bool:
    """Seed OMPL's global RNG. OMPL accepts this only before its first random draw in the
    process; returns False (and logs) when it was too late for the seed to take effect."""
    if _seeded:
        if _seeded[0] != seed:
            logger.warning("OMPL's RNG was already seeded with %d in this process; %d ignored", _seeded[0], seed)
        return _seeded[0] == seed
    ou.RNG.setSeed(int(seed) + 1)  # OMPL refuses 0; seeds are shifted by one
    _seeded.append(int(seed))
    return True


@dataclass(frozen=True)
class SpaceOptions:
    """Options of the planning space.

    Attributes:
        motion_resolution: largest joint-space step (rad, or m for prismatic joints, Euclidean
            over the planning joints) between validity checks along a motion. The step used is
            the smaller of this and the planning checker's certified step (see
            :mod:`ahmp_ompl.collision`; about 0.0085 on the UVMS with the default 5 mm margins),
            so motions that pass cannot collide between checked states. The safety margins
            themselves belong to :class:`CollisionOptions` (``padding``, ``self_padding``).
    """

    motion_resolution: float = 0.02

    def __post_init__(self) -> None:
        if not (math.isfinite(self.motion_resolution) and self.motion_resolution > 0):
            raise OptionsError(f"motion_resolution must be a positive number (rad), got {self.motion_resolution}")


@dataclass
class PlanResult:
    """Outcome of one planning query."""

    status: str
    planner: str
    joint_names: list[str]
    path: np.ndarray | None
    planning_time_s: float
    extra: dict[str, Any] = field(default_factory=dict)

    @property
    def solved(self) -> bool:
        """True for an exact solution with a path."""
        return self.status == "exact_solution" and self.path is not None

    @property
    def path_length(self) -> float | None:
        """Joint-space Euclidean length of the path, ``None`` when there is none."""
        if self.path is None:
            return None
        return path_length(self.path)

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready dictionary (the ``ahmp plan --json`` contract)."""
        out: dict[str, Any] = {
            "status": self.status,
            "planner": self.planner,
            "joint_names": list(self.joint_names),
            "path": None if self.path is None else self.path.tolist(),
            "planning_time_s": self.planning_time_s,
            "path_length": self.path_length,
        }
        out.update(self.extra)
        return out


def path_length(path: np.ndarray) -> float:
    """Sum of Euclidean joint-space distances between consecutive waypoints."""
    p = np.asarray(path, dtype=float)
    return float(np.linalg.norm(np.diff(p, axis=0), axis=1).sum()) if len(p) > 1 else 0.0


class BatchMotionValidator(ob.MotionValidator):
    """A motion validator that checks one straight motion per Python call.

    It checks the same states as OMPL's DiscreteMotionValidator (``validSegmentCount``
    interpolation steps, end state included, start state excluded) through
    :meth:`CollisionChecker.segment_free`, saving the per-state crossing into Python. Only the
    two-state ``checkMotion`` is implemented (the overload reporting the last valid state is not
    overridable from Python), so it is installed only around roadmap construction.
    """

    def __init__(self, ctx: PlanningContext) -> None:
        super().__init__(ctx.si)
        self._ctx = ctx
        self._space = ctx.space
        self._dof = ctx.dof

    def checkMotion(self, s1: ob.State, s2: ob.State, *rest: Any) -> bool:  # noqa: N802 - OMPL's name
        dof = self._dof
        a = np.fromiter((s1[i] for i in range(dof)), dtype=float, count=dof)
        b = np.fromiter((s2[i] for i in range(dof)), dtype=float, count=dof)
        n = int(self._space.validSegmentCount(s1, s2))
        return self._ctx.checker.segment_free(a, b, max(1, n))


class PlanningContext:
    """A robot, a scene, a collision checker and the OMPL ``SpaceInformation`` that uses them.

    Args:
        robot: the robot (its planning joints define the space).
        scene: obstacles; ``None`` for none.
        collision: collision-checker options (backend, pair filters).
        options: space options (motion resolution).
        reference: a collision-free rest configuration (see :class:`CollisionChecker`).
    """

    def __init__(
        self,
        robot: RobotModel,
        scene: Scene | None = None,
        *,
        collision: CollisionOptions | None = None,
        options: SpaceOptions | None = None,
        reference: np.ndarray | None = None,
    ) -> None:
        self.robot = robot
        self.scene = scene if scene is not None else Scene(name="empty")
        self.options = options or SpaceOptions()
        coll = collision or CollisionOptions()
        #: the planning checker (obstacle and self margins of ``coll``)
        self.checker = CollisionChecker(robot, self.scene, coll, reference=reference)
        #: the same checks on the exact geometry: dense re-checks, clearance, error messages
        self.exact_checker = (
            CollisionChecker(robot, self.scene, coll.exact(), reference=reference) if coll.padded else self.checker
        )
        #: the joint-space step between checked states of every motion check (rad or m)
        self.motion_step = self._motion_step()
        self.dof = robot.dof
        self.space = ob.RealVectorStateSpace(self.dof)
        bounds = ob.RealVectorBounds(self.dof)
        for i in range(self.dof):
            bounds.setLow(i, float(robot.lower[i]))
            bounds.setHigh(i, float(robot.upper[i]))
        self.space.setBounds(bounds)
        self.si = ob.SpaceInformation(self.space)
        self._buf = np.zeros(self.dof)
        checker = self.checker
        dof = self.dof
        buf = self._buf

        def valid(state: ob.State) -> bool:
            for i in range(dof):
                buf[i] = state[i]
            return not checker.in_collision(buf)

        self._valid_fn = valid  # keep a reference: OMPL holds only the C++ side
        self.si.setStateValidityChecker(valid)
        self._set_resolution(self.motion_step)
        self.si.setup()

    # ------------------------------------------------------------------ states
    def state(self, q: Sequence[float] | np.ndarray) -> ob.State:
        """A new OMPL state holding planning configuration ``q``."""
        s = self.space.allocState()
        for i in range(self.dof):
            s[i] = float(q[i])
        return s

    def array(self, state: ob.State) -> np.ndarray:
        """Planning configuration of an OMPL state."""
        return np.array([state[i] for i in range(self.dof)], dtype=float)

    def path_array(self, path: og.PathGeometric) -> np.ndarray:
        """(N, dof) array of a geometric path's states."""
        return np.array([self.array(path.getState(i)) for i in range(path.getStateCount())])

    def validate(self, q: Sequence[float] | np.ndarray, what: str) -> np.ndarray:
        """Check size, finiteness, limits and collisions of a start or goal configuration.

        Raises:
            ConfigurationError: naming the joint out of limits or the colliding pairs.
        """
        arr = self.robot.validate_configuration(q, what)
        if self.checker.in_collision(arr):
            if self.exact_checker is not self.checker and not self.exact_checker.in_collision(arr):
                pairs = self.checker.colliding_pairs(arr)
                shown = ", ".join(f"{a}–{b}" for a, b in pairs[:4]) or "an obstacle"
                raise ConfigurationError(
                    f"{what} configuration is within the safety margins (obstacles "
                    f"{self.checker.options.padding:g} m, self {self.checker.options.self_padding:g} m) "
                    f"({shown}); lower the padding to plan closer"
                )
            pairs = self.exact_checker.colliding_pairs(arr)
            shown = ", ".join(f"{a}–{b}" for a, b in pairs[:4]) or "a collision pair"
            raise ConfigurationError(f"{what} configuration is in collision ({shown})")
        return arr

    def named_configuration(self, values: dict[str, float]) -> np.ndarray:
        """Planning configuration from a ``{joint: value}`` mapping covering every planning joint."""
        missing = [n for n in self.robot.joint_names if n not in values]
        for n in values:
            if n not in self.robot.joint_names:
                raise UnknownNameError("planning joint", n, self.robot.joint_names)
        if missing:
            raise ConfigurationError(f"no value for planning joint(s) {', '.join(missing)}")
        return np.array([values[n] for n in self.robot.joint_names], dtype=float)

    # ------------------------------------------------------------------ batched motion checks
    @contextlib.contextmanager
    def batched_motion_validation(self) -> Iterator[None]:
        """Install :class:`BatchMotionValidator` on :attr:`si` for the duration of the block
        (roadmap construction), then restore the previous motion validator.

        Same states checked as OMPL's DiscreteMotionValidator, in the same order, so a roadmap
        grown inside the block is identical to one grown outside it; only faster.
        """
        previous = self.si.getMotionValidator()
        validator = BatchMotionValidator(self)
        self.si.setMotionValidator(validator)
        try:
            yield
        finally:
            self.si.setMotionValidator(previous)

    # ------------------------------------------------------------------ checks
    def _motion_step(self) -> float:
        """min(motion_resolution, certified step), logged once per context."""
        user = self.options.motion_resolution
        cert = self.checker.certified_step
        if cert is None:
            logger.warning(
                "a collision margin is 0: motions are checked every %.4g without a certificate "
                "(states between checks may collide)", user,
            )
            return user
        step = min(user, cert)
        logger.info(
            "motion step %.4g (certified %.4g: obstacle margin %.3g m / L %.3g, self margin %.3g m / L %.3g; "
            "motion_resolution %.4g)",
            step, cert, self.checker.options.padding, self.checker.obstacle_speed_bound,
            self.checker.options.self_padding, self.checker.self_speed_bound, user,
        )
        return step

    def _set_resolution(self, step: float) -> None:
        """Set OMPL's validity-checking resolution to ``step`` (joint-space), never coarser than
        the certified step."""
        step = min(step, self.motion_step)
        extent = self.space.getMaximumExtent()
        self.si.setStateValidityCheckingResolution(min(1.0, step / extent))

    def path_is_valid(self, path: np.ndarray, resolution: float | None = None) -> bool:
        """Dense re-check of a path against the exact geometry (default step: a quarter of the
        motion resolution)."""
        res = resolution or self.options.motion_resolution * DENSE_RECHECK_FACTOR
        arr = np.asarray(path, dtype=float)
        if not all(self.robot.within_limits(q) for q in arr):
            return False
        return self.exact_checker.first_invalid_segment(arr, res) is None

    # ------------------------------------------------------------------ planning
    def make_planner(self, name: str) -> ob.Planner:
        """An OMPL planner by name (see :data:`OMPL_PLANNERS`)."""
        key = name.lower()
        if key not in OMPL_PLANNERS:
            raise UnknownNameError("planner", name, OMPL_PLANNERS)
        return OMPL_PLANNERS[key](self.si)

    def plan(
        self,
        start: np.ndarray,
        goal: np.ndarray,
        *,
        planner: str | ob.Planner = "rrtconnect",
        time_limit: float = 5.0,
        simplify: bool = True,
    ) -> PlanResult:
        """Plan from ``start`` to ``goal`` with an OMPL planner (or any ``ob.Planner``).

        Start and goal are validated first (:class:`ConfigurationError` on bad input). The
        returned path is simplified (OMPL's shortcutting) when ``simplify`` and re-checked densely;
        if only the simplified path fails that check, the planner's unsimplified path is returned.
        """
        if not (math.isfinite(time_limit) and time_limit > 0):
            raise OptionsError(f"time limit must be a positive number of seconds, got {time_limit}")
        q0 = self.validate(start, "start")
        q1 = self.validate(goal, "goal")
        pl = self.make_planner(planner) if isinstance(planner, str) else planner
        ss = og.SimpleSetup(self.si)
        ss.setPlanner(pl)
        ss.setStartAndGoalStates(self.state(q0), self.state(q1))
        t0 = time.perf_counter()
        resolution = self.options.motion_resolution
        path = None
        name = "timeout"
        try:
            for attempt in range(MAX_REPLANS + 1):
                remaining = time_limit - (time.perf_counter() - t0)
                if remaining <= 0:
                    break
                status = ss.solve(remaining)
                name = status_name(status)
                path = None
                if name not in ("exact_solution", "approximate_solution") or not ss.haveSolutionPath():
                    break
                raw = None
                if simplify and name == "exact_solution":
                    raw = self.path_array(ss.getSolutionPath())
                    left = time_limit - (time.perf_counter() - t0)
                    ss.simplifySolution(min(1.0, max(0.05, left)))
                path = self.path_array(ss.getSolutionPath())
                if self.path_is_valid(path):
                    break
                # shortcutting pulls the path tight against obstacles, so a graze the planning
                # resolution missed is most often in the simplified path: fall back to the raw one
                if raw is not None and self.path_is_valid(raw):
                    logger.info(
                        "%s simplified path fails the dense re-check; returning the unsimplified path",
                        pl.getName(),
                    )
                    path = raw
                    break
                # a thin obstacle slipped between two motion-check samples: halve the step, re-plan
                logger.warning(
                    "%s path fails the dense re-check at resolution %.4f; re-planning at %.4f (attempt %d)",
                    pl.getName(), resolution, resolution / 2, attempt + 1,
                )
                name, path = "invalid_path", None
                resolution /= 2
                self._set_resolution(resolution)
                pl.clear()
                ss.getProblemDefinition().clearSolutionPaths()
        finally:
            self._set_resolution(self.options.motion_resolution)
        elapsed = time.perf_counter() - t0
        logger.info("%s: %s in %.3f s", pl.getName(), name, elapsed)
        return PlanResult(name, pl.getName(), list(self.robot.joint_names), path, elapsed)
