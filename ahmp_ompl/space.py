"""The planning set-up of a robot in a scene: files in, an OMPL ``SpaceInformation`` out.

:func:`load_problem` is the one place that turns a URDF, a scene file and an SRDF into a
:class:`Problem` (the CLI and the README example both use it; planning with OMPL's planners is
:mod:`ahmp_ompl.ompl_planners`, with AHMP :mod:`ahmp_ompl.planner`).

:class:`PlanningContext` ties a :class:`RobotModel`, a :class:`Scene` and a
:class:`CollisionChecker` to one ``ob.SpaceInformation`` (a ``RealVectorStateSpace`` bounded by the
planning joints' limits; continuous joints get [-pi, pi]). Motion checks run at a fixed joint-space
step (:attr:`PlanningContext.motion_step`: the smaller of ``motion_resolution`` and the planning
checker's certified step, converted to OMPL's fraction of the space's maximum extent), used by
OMPL's DiscreteMotionValidator and by :class:`BatchMotionValidator` alike;
:meth:`PlanningContext.path_is_valid` re-checks returned paths densely on the exact geometry.
"""

from __future__ import annotations

import contextlib
import dataclasses
import logging
import math
import os
import xml.etree.ElementTree as ET
from collections.abc import Iterator, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Literal

import numpy as np
from ompl import base as ob
from ompl import geometric as og
from ompl import util as ou

from .collision import CollisionChecker, CollisionOptions
from .collision.motions import CertifiedMotions
from .collision.rule import DEFAULT_MOTION_RESOLUTION, MotionRule, motion_lengths
from .errors import (
    ConfigurationError,
    InputError,
    OptionsError,
    RobotModelError,
    SceneError,
    UnknownNameError,
)
from .resources import default_robot, default_scene, wholebody_robot
from .robot import PLANNABLE_TYPES, RobotModel
from .scene import Scene
from .srdf import (
    HOME_STATE_NAMES,
    choose_home,
    default_arm_group,
    find_srdf,
    group_names,
    read_group_joints,
    read_group_links,
    read_group_state_values,
    read_group_states,
)

logger = logging.getLogger(__name__)

#: Factor between the planning motion resolution and the dense re-check of returned paths: a
#: quarter, i.e. 0.005 rad for the default 0.02. At half (0.01) about 5 % of the simplified tank
#: paths passed the re-check yet penetrated the block by 0.01-0.13 mm at 0.005 (both backends).
DENSE_RECHECK_FACTOR = 0.25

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

    motion_resolution: float = DEFAULT_MOTION_RESOLUTION

    def __post_init__(self) -> None:
        if not (math.isfinite(self.motion_resolution) and self.motion_resolution > 0):
            raise OptionsError(f"motion_resolution must be a positive number (rad), got {self.motion_resolution}")


def path_length(path: np.ndarray) -> float:
    """Sum of Euclidean joint-space distances between consecutive waypoints."""
    p = np.asarray(path, dtype=float)
    return float(np.linalg.norm(np.diff(p, axis=0), axis=1).sum()) if len(p) > 1 else 0.0


def _length(a: np.ndarray, b: np.ndarray) -> float:
    """Joint-space length of ``a -> b`` (OMPL's distance: the rule's)."""
    return float(motion_lengths(a[None, :], b[None, :])[0])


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
        return self._ctx.checker.segment_free(a, b, self._ctx.motion_rule.count(_length(a, b)))


class PlanningContext:
    """A robot, a scene, a collision checker and the OMPL ``SpaceInformation`` that uses them.

    Args:
        robot: the robot (its planning joints define the space).
        scene: obstacles; ``None`` for none.
        collision: collision-checker options (backend, pair filters).
        options: space options (motion resolution).
        reference: a collision-free rest configuration (see :class:`CollisionChecker`).
        vehicle_joints: the planning joints that move a vehicle (the SRDF group ``vehicle``):
            whole-body IK keeps them near their reference and the default per-DOF cost weights
            charge them the vehicle's power (:mod:`ahmp_ompl.dofcost`). Empty for a fixed-base arm.
    """

    def __init__(
        self,
        robot: RobotModel,
        scene: Scene | None = None,
        *,
        collision: CollisionOptions | None = None,
        options: SpaceOptions | None = None,
        reference: np.ndarray | None = None,
        vehicle_joints: Sequence[str] = (),
    ) -> None:
        self.robot = robot
        unknown = [j for j in vehicle_joints if j not in robot.joint_names]
        if unknown:
            raise UnknownNameError("planning joint", unknown[0], robot.joint_names)
        #: planning joints that move the vehicle (see ``vehicle_joints`` above)
        self.vehicle_joints: tuple[str, ...] = tuple(vehicle_joints)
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
        #: batched certified motion checks for queries (the answers of ``si.checkMotion``)
        self.motions = CertifiedMotions(self.checker, self.space)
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
    @property
    def motion_rule(self) -> MotionRule:
        """The :class:`~ahmp_ompl.collision.rule.MotionRule` of this context now: the space's
        segment count (its current resolution) raised to the planning checker's certified count;
        the states ``si.checkMotion`` checks."""
        return MotionRule.for_space(self.space, self.checker.certified_step)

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

    def set_motion_resolution(self, step: float | None) -> None:
        """Check motions at joint-space step ``step`` (rad); ``None`` restores
        ``options.motion_resolution`` (a re-plan after a graze halves the step for a while)."""
        self._set_resolution(self.options.motion_resolution if step is None else step)

    def path_is_valid(self, path: np.ndarray, resolution: float | None = None) -> bool:
        """Dense re-check of a path against the exact geometry (default step: a quarter of the
        motion resolution)."""
        res = resolution or self.options.motion_resolution * DENSE_RECHECK_FACTOR
        arr = np.asarray(path, dtype=float)
        if not all(self.robot.within_limits(q) for q in arr):
            return False
        return self.exact_checker.first_invalid_segment(arr, res) is None


# ---------------------------------------------------------------------------- files -> set-up
#: Bytes read from an input file to tell a text file (URDF, SRDF, YAML) from a binary one.
TEXT_PROBE_BYTES = 1 << 20


@dataclass(frozen=True)
class Problem:
    """A planning set-up built from files by :func:`load_problem`.

    Attributes:
        context: the robot, scene, collision checker and OMPL space.
        home: the SRDF group state chosen as the default start (:func:`~ahmp_ompl.srdf.choose_home`:
            ``home``, ``ready``, ``default``, else the one setting the most planning joints), else
            the robot's rest configuration (zero clipped into the limits).
        clearance_links: links of the SRDF group ``clearance`` (the Bayesian network's clearance
            feature), ``None`` without one.
        srdf: the SRDF used (disabled collision pairs, group states), ``None`` without one.
        home_name: the name of the group state ``home`` is, ``None`` for the rest configuration.
        named_states: every SRDF group state by name (planning configurations, not yet validated).
        group: the SRDF planning group the joints came from, ``None`` when not given.
        hand_joints: the hand's joints when ``group`` was chosen by default (the SRDF's arm group
            of a robot with a hand, :func:`~ahmp_ompl.srdf.default_arm_group`): they are held.
    """

    context: PlanningContext
    home: np.ndarray
    clearance_links: tuple[str, ...] | None
    srdf: Path | None
    home_name: str | None = None
    named_states: Mapping[str, np.ndarray] = dataclasses.field(default_factory=dict)
    group: str | None = None
    hand_joints: tuple[str, ...] = ()


def check_text_file(path: str | os.PathLike[str], what: str, error: type[InputError] = InputError) -> Path:
    """``path`` as a readable UTF-8 text file, else ``error`` naming the file and what is wrong."""
    p = Path(path).expanduser()
    if not p.exists():
        raise error(f"{what} file not found: {path}")
    if not p.is_file():
        kind = "a folder" if p.is_dir() else "not a regular file"
        raise error(f"{what} file {path} is {kind}")
    try:
        with p.open("rb") as fh:
            head = fh.read(TEXT_PROBE_BYTES)
    except OSError as exc:
        raise error(f"cannot read {what} file {path}: {exc.strerror or exc}") from exc
    try:
        head.decode("utf-8")
    except UnicodeDecodeError as exc:
        if len(head) < TEXT_PROBE_BYTES or exc.start < len(head) - 4:  # not a character cut by the probe
            raise error(f"{what} file {path} is not a text file (not UTF-8 at byte {exc.start})") from None
    if b"\0" in head:
        raise error(f"{what} file {path} is not a text file (it contains NUL bytes)")
    return p


def load_problem(
    urdf: str | os.PathLike[str] | None = None,
    scene: str | os.PathLike[str] | Scene | None = None,
    srdf: str | os.PathLike[str] | None = None,
    *,
    joints: Sequence[str] | None = None,
    group: str | None = None,
    hold: Mapping[str, float] | None = None,
    package_dirs: Sequence[str] | None = None,
    backend: Literal["coal", "fcl"] = "coal",
    resolution: float = SpaceOptions.motion_resolution,
    padding: float | None = None,
) -> Problem:
    """Robot + scene + SRDF files into a :class:`Problem` (the set-up ``ahmp plan`` uses).

    Args:
        urdf: the robot; ``None``: the shipped BlueROV2 Heavy + Alpha 5 UVMS.
        scene: a scene YAML file or a :class:`Scene`; ``None``: the shipped test tank with the
            default robot and the shipped whole-body UVMS, an empty scene with any other.
        srdf: disabled collision pairs, the group states and the ``clearance`` group; ``None``:
            the SRDF :func:`~ahmp_ompl.srdf.find_srdf` finds (next to the URDF, ``../srdf/``...).
        joints: planning joints (default: the SRDF's arm group on a robot with a hand, else every
            movable joint).
        group: an SRDF planning group whose joints are planned (``<group>`` of joints and
            subgroups, e.g. ``arm``, ``vehicle``, ``uvms`` of the whole-body UVMS); not with ``joints``.
            Neither given: on a robot with a hand (a Panda's finger, a Z1's gripper) the SRDF's
            arm group (:func:`~ahmp_ompl.srdf.default_arm_group`), so the hand moves only when asked.
        hold: values at which non-planning joints are held; joints it does not name are held at
            the SRDF default start state's values (``home``, ``ready``, ``default``) (else 0 clipped into their limits).
        package_dirs: folders in which ``package://`` URIs are resolved.
        backend: collision backend, ``"coal"`` or ``"fcl"``.
        resolution: joint-space step between validity checks along motions, rad.
        padding: safety margin on the obstacles, m; ``None``: the default of :class:`CollisionOptions`.

    Raises:
        RobotModelError, SceneError, InputError: a file is missing, not a text file or malformed
            (the message names the file).
    """
    robot_path = check_text_file(urdf, "URDF", RobotModelError) if urdf is not None else default_robot()
    srdf_path = check_text_file(srdf, "SRDF") if srdf is not None else find_srdf(robot_path)
    has_srdf = srdf_path is not None and srdf_path.is_file()
    if group is not None:
        if joints is not None:
            raise InputError("give either planning joints or a planning group, not both")
        found = read_group_joints(srdf_path, group) if srdf_path is not None and has_srdf else None
        if not found:
            if srdf_path is not None and has_srdf:
                known = tuple(g for g in group_names(srdf_path) if read_group_joints(srdf_path, g))
                where = f"SRDF {srdf_path.name}"
            else:
                known, where = (), f"no SRDF found for {robot_path.name} (give one)"
            raise UnknownNameError(f"planning group (with joints) in {where}", group, known)
        joints = found
    hand: tuple[str, ...] = ()
    if group is None and joints is None and has_srdf:
        assert srdf_path is not None
        arm = default_arm_group(srdf_path, robot_path)
        if arm is not None:
            group, joints, hand = arm.name, arm.joints, arm.hand_joints
            logger.info("planning group %r of %s by default: the hand joint(s) %s are held",
                        group, srdf_path.name, ", ".join(hand))
    robot = RobotModel.from_urdf(
        robot_path, joints=joints, fixed_values=_held_values(robot_path, srdf_path if has_srdf else None, joints, hold),
        package_dirs=package_dirs,
    )
    if isinstance(scene, Scene):
        world = scene
    elif scene is not None:
        world = Scene.from_yaml(check_text_file(scene, "scene", SceneError))
    else:
        shipped_uvms = urdf is None or robot_path.resolve() == wholebody_robot().resolve()
        world = Scene.from_yaml(default_scene()) if shipped_uvms else Scene(name="empty")
    home = clearance = home_name = None
    states: dict[str, np.ndarray] = {}
    vehicle: tuple[str, ...] = ()
    if has_srdf:
        assert srdf_path is not None
        found_states = read_group_states(srdf_path, robot)
        states = {name: q for name, (q, _) in found_states.items()}
        home_name = choose_home(found_states)
        home = states[home_name] if home_name is not None else None
        clearance = read_group_links(srdf_path, "clearance", robot)
        vehicle = tuple(j for j in (read_group_joints(srdf_path, "vehicle") or ()) if j in robot.joint_names)
        logger.info("SRDF %s: group states %s; default start %r", srdf_path, list(states), home_name)
    reference = home if home is not None else robot.home()
    collision = CollisionOptions(backend=backend, srdf=srdf_path if has_srdf else None)
    if padding is not None:
        collision = dataclasses.replace(collision, padding=padding)
    ctx = PlanningContext(
        robot,
        world,
        collision=collision,
        options=SpaceOptions(motion_resolution=resolution),
        reference=reference,
        vehicle_joints=vehicle,
    )
    return Problem(
        context=ctx,
        home=np.asarray(reference, dtype=float),
        clearance_links=tuple(clearance) if clearance else None,
        srdf=srdf_path if has_srdf else None,
        home_name=home_name,
        named_states=states,
        group=group,
        hand_joints=hand,
    )


def _movable_joints(robot_path: Path) -> set[str]:
    """Names of the URDF's plannable (1-DOF, non-mimic) joints, read without building a model."""
    try:
        root = ET.parse(robot_path).getroot()
    except (ET.ParseError, OSError):
        return set()  # RobotModel.from_urdf has already named what is wrong with the file
    return {
        str(j.get("name")) for j in root.iter("joint")
        if j.get("type") in PLANNABLE_TYPES and j.find("mimic") is None and j.get("name")
    }


def _held_values(
    robot_path: Path, srdf_path: Path | None, joints: Sequence[str] | None, hold: Mapping[str, float] | None
) -> dict[str, float] | None:
    """Values of the non-planning joints: ``hold``, then the SRDF ``home`` state for the joints it
    does not name (so planning the arm of the whole-body UVMS holds the vehicle where ``home``
    hovers). ``None`` when nothing is held (every movable joint planned, no ``hold``)."""
    if joints is None or srdf_path is None:
        return dict(hold) if hold else None
    movable = _movable_joints(robot_path)
    # the first named default start (home, ready, default) that sets any joint holds the others
    values = next(
        (v for v in (read_group_state_values(srdf_path, n) for n in HOME_STATE_NAMES) if v), {}
    )
    out = {name: value for name, value in values.items() if name not in joints and name in movable}
    out.update(hold or {})
    return out
