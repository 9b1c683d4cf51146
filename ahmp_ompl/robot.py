"""Robot model from any URDF: planning joints, limits, forward kinematics and Jacobians.

The URDF is parsed twice, on purpose: the standard library's XML parser reads and validates the
joint table (types, limits, velocity limits, mimic relations) exactly as written, and pinocchio
builds the kinematic model used for forward kinematics, Jacobians and collision geometry. (The
joint table was read with `yourdfpy` before; its import pulls trimesh and scipy.spatial, about
0.5-1 s of every start-up, for a table the XML gives directly. The tests check that both readers
agree on the shipped URDFs.)

Planning joints are all movable 1-DOF joints (revolute, continuous, prismatic) that are not mimic
joints, in URDF tree order, unless the caller names a subset; every other joint is held at a fixed
value. Continuous joints wrap (their planning coordinate is an angle in [-pi, pi)); mimic joints
follow their master (``q = multiplier * q_master + offset``).
"""

from __future__ import annotations

import hashlib
import logging
import math
import os
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import pinocchio as pin

from .errors import ConfigurationError, RobotModelError, UnknownNameError

logger = logging.getLogger(__name__)

#: Joint types that can be planned (1 DOF each).
PLANNABLE_TYPES = ("revolute", "continuous", "prismatic")

#: Stand-in bound (m) for prismatic joints that have no limit in the URDF.
UNLIMITED_PRISMATIC_BOUND = 1.0


@dataclass(frozen=True)
class JointInfo:
    """One URDF joint as written in the file.

    Attributes:
        name: joint name.
        type: URDF type (revolute, continuous, prismatic, fixed, floating, planar).
        parent: parent link name.
        child: child link name.
        lower: lower position limit (rad or m); -pi for continuous joints.
        upper: upper position limit; +pi for continuous joints.
        velocity: velocity limit (rad/s or m/s), ``nan`` when the URDF gives none or zero.
        mimic: ``(master, multiplier, offset)`` for a mimic joint, else ``None``.
    """

    name: str
    type: str
    parent: str
    child: str
    lower: float
    upper: float
    velocity: float
    mimic: tuple[str, float, float] | None = None


def default_package_dirs(urdf_path: Path) -> list[str]:
    """Directories searched for ``package://NAME/...`` URIs.

    The URDF's own folder and its ancestors (a URDF usually sits in ``NAME/urdf/``, so the folder
    that contains ``NAME`` is two levels up), plus every entry of ``ROS_PACKAGE_PATH``.
    """
    dirs = [str(p) for p in [urdf_path.parent, *urdf_path.parent.parents][:5]]
    env = os.environ.get("ROS_PACKAGE_PATH", "")
    dirs += [d for d in env.split(os.pathsep) if d]
    return dirs


def _resolve_uri(uri: str, urdf_dir: Path, package_dirs: Sequence[str]) -> Path | None:
    """Resolve a mesh URI (``package://``, ``file://`` or relative) to an existing file."""
    if uri.startswith("package://"):
        rest = uri[len("package://") :]
        for base in package_dirs:
            cand = Path(base) / rest
            if cand.exists():
                return cand
            # also accept package dirs that point *into* the package itself
            parts = rest.split("/", 1)
            if len(parts) == 2:
                cand = Path(base) / parts[1]
                if Path(base).name == parts[0] and cand.exists():
                    return cand
        return None
    if uri.startswith("file://"):
        cand = Path(uri[len("file://") :])
        return cand if cand.exists() else None
    cand = Path(uri)
    if not cand.is_absolute():
        cand = urdf_dir / cand
    return cand if cand.exists() else None


class RobotModel:
    """A robot loaded from a URDF, reduced to a set of planning joints.

    Use :meth:`from_urdf`. Planning configurations are 1-D arrays of length :attr:`dof` in the
    order of :attr:`joint_names`; :meth:`full_configuration` expands one into pinocchio's ``q``.
    """

    def __init__(
        self,
        urdf_path: Path,
        joints: Sequence[JointInfo],
        planning_joints: Sequence[str],
        fixed_values: Mapping[str, float],
        model: pin.Model,
        collision_model: pin.GeometryModel,
    ) -> None:
        self.urdf_path = urdf_path
        self.urdf_hash = hashlib.sha256(urdf_path.read_bytes()).hexdigest()
        self.joints: dict[str, JointInfo] = {j.name: j for j in joints}
        self.joint_names: tuple[str, ...] = tuple(planning_joints)
        self.dof = len(self.joint_names)
        self.model = model
        self.data = model.createData()
        self.collision_model = collision_model
        info = [self.joints[n] for n in self.joint_names]
        self.lower = np.array([j.lower for j in info], dtype=float)
        self.upper = np.array([j.upper for j in info], dtype=float)
        self.velocity_limits = np.array([j.velocity for j in info], dtype=float)
        self.continuous = np.array([j.type == "continuous" for j in info], dtype=bool)
        self.fixed_values = dict(fixed_values)
        self.link_names: tuple[str, ...] = tuple(
            f.name for f in model.frames if f.type == pin.FrameType.BODY
        )
        self._q_template = pin.neutral(model)
        # index maps into pinocchio's q: (idx_q, nq) per pinocchio joint name
        self._pin_index: dict[str, tuple[int, int]] = {}
        for jid in range(1, model.njoints):
            self._pin_index[model.names[jid]] = (model.idx_qs[jid], model.nqs[jid])
        self._plan_slots = [self._pin_index[n] for n in self.joint_names]
        self._plan_v_idx = np.array(
            [model.idx_vs[model.getJointId(n)] for n in self.joint_names], dtype=int
        )
        # mimic followers: (follower slot, master planning index or fixed value, mult, offset)
        self._mimics: list[tuple[tuple[int, int], int | None, float, float, float]] = []
        for j in joints:
            if j.mimic is None or j.name not in self._pin_index:
                continue
            master, mult, off = j.mimic
            if master in self.joint_names:
                self._mimics.append(
                    (self._pin_index[j.name], self.joint_names.index(master), mult, off, 0.0)
                )
            else:
                base = self.fixed_values.get(master, 0.0)
                self._mimics.append((self._pin_index[j.name], None, mult, off, base))
        # fast path: every planning joint is a 1-q joint and no mimic follows a planned master
        self._simple = all(nq == 1 for _, nq in self._plan_slots) and not any(
            m[1] is not None for m in self._mimics
        )
        self._plan_q_idx = np.array([i for i, _ in self._plan_slots], dtype=int)
        # held joints written once into the template
        for name, value in self.fixed_values.items():
            if name in self._pin_index:
                self._write(self._q_template, self._pin_index[name], value)
        for slot, midx, mult, off, base in self._mimics:
            if midx is None:
                self._write(self._q_template, slot, mult * base + off)

    # ------------------------------------------------------------------ construction
    @classmethod
    def from_urdf(
        cls,
        urdf_path: str | os.PathLike[str],
        *,
        joints: Sequence[str] | None = None,
        fixed_values: Mapping[str, float] | None = None,
        package_dirs: Sequence[str] | None = None,
    ) -> RobotModel:
        """Load a robot from a URDF file.

        Args:
            urdf_path: the URDF file.
            joints: planning joint names (a subset of the movable joints), in the order wanted;
                ``None`` plans every movable, non-mimic joint in tree order.
            fixed_values: values (rad or m) at which non-planning movable joints are held;
                unspecified ones are held at 0 clipped into their limits.
            package_dirs: folders in which ``package://`` URIs are resolved; defaults to the
                URDF's folder and its ancestors plus ``ROS_PACKAGE_PATH``.

        Raises:
            RobotModelError: the file is missing, malformed, or references missing meshes.
            UnknownNameError: a named joint does not exist or is not movable.
        """
        path = Path(urdf_path).expanduser().resolve()
        if not path.is_file():
            raise RobotModelError(f"URDF file not found: {urdf_path}")
        pkg_dirs = list(package_dirs) + default_package_dirs(path) if package_dirs else (
            default_package_dirs(path)
        )
        table = _read_joint_table(path, pkg_dirs)
        movable = [j.name for j in table if j.type in PLANNABLE_TYPES and j.mimic is None]
        if joints is None:
            planning = movable
        else:
            planning = []
            for name in joints:
                if name not in movable:
                    raise UnknownNameError("planning joint", name, movable)
                if name in planning:
                    raise RobotModelError(f"planning joint {name!r} is listed twice")
                planning.append(name)
        if not planning:
            raise RobotModelError(f"{path.name} has no movable joints to plan")
        by_name = {j.name: j for j in table}
        held: dict[str, float] = {}
        for j in table:
            if j.type in PLANNABLE_TYPES and j.mimic is None and j.name not in planning:
                held[j.name] = float(np.clip(0.0, j.lower, j.upper))
        for name, value in (fixed_values or {}).items():
            if name not in by_name or by_name[name].type not in PLANNABLE_TYPES:
                raise UnknownNameError("joint", name, movable)
            if name in planning:
                raise RobotModelError(f"joint {name!r} is both planned and held fixed")
            held[name] = float(value)
        try:
            model = pin.buildModelFromUrdf(str(path))
            geom = pin.buildGeomFromUrdf(model, str(path), pin.GeometryType.COLLISION, package_dirs=pkg_dirs)
        except Exception as exc:  # pinocchio raises bare RuntimeError/ValueError
            raise RobotModelError(f"pinocchio cannot load {path.name}: {exc}") from exc
        for name in planning:
            if not model.existJointName(name):
                raise RobotModelError(f"joint {name!r} is not in pinocchio's model of {path.name}")
            jid = model.getJointId(name)
            if model.nvs[jid] != 1:
                raise RobotModelError(f"joint {name!r} has {model.nvs[jid]} DOF; only 1-DOF joints are planned")
        robot = cls(path, table, planning, held, model, geom)
        logger.info(
            "loaded %s: %d planning joints %s, %d collision geometries",
            path.name,
            robot.dof,
            list(robot.joint_names),
            len(geom.geometryObjects),
        )
        return robot

    # ------------------------------------------------------------------ configurations
    @staticmethod
    def _write(q: np.ndarray, slot: tuple[int, int], value: float) -> None:
        idx, nq = slot
        if nq == 1:
            q[idx] = value
        else:  # continuous joint in pinocchio: (cos, sin)
            q[idx] = math.cos(value)
            q[idx + 1] = math.sin(value)

    def full_configuration(self, q: Sequence[float] | np.ndarray) -> np.ndarray:
        """Pinocchio configuration vector for planning configuration ``q`` (no validation)."""
        full = self._q_template.copy()
        if self._simple:
            full[self._plan_q_idx] = q
            return full
        for k, slot in enumerate(self._plan_slots):
            self._write(full, slot, float(q[k]))
        for slot, midx, mult, off, _ in self._mimics:
            if midx is not None:
                self._write(full, slot, mult * float(q[midx]) + off)
        return full

    def wrap(self, q: np.ndarray) -> np.ndarray:
        """Wrap the continuous coordinates of ``q`` into [-pi, pi)."""
        out = np.array(q, dtype=float)
        if self.continuous.any():
            c = self.continuous
            out[c] = (out[c] + np.pi) % (2 * np.pi) - np.pi
        return out

    def within_limits(self, q: np.ndarray, tol: float = 1e-9) -> bool:
        """True when every non-continuous coordinate lies within its limits."""
        q = np.asarray(q, dtype=float)
        nc = ~self.continuous
        return bool(np.all(q[nc] >= self.lower[nc] - tol) and np.all(q[nc] <= self.upper[nc] + tol))

    def validate_configuration(self, q: Sequence[float] | np.ndarray, what: str = "configuration") -> np.ndarray:
        """Check size, finiteness and limits; return ``q`` as a float array.

        Raises:
            ConfigurationError: naming the first offending joint and its limits.
        """
        arr = np.asarray(q, dtype=float).reshape(-1)
        if arr.size != self.dof:
            raise ConfigurationError(
                f"{what} has {arr.size} values but the robot plans {self.dof} joints "
                f"({', '.join(self.joint_names)})"
            )
        for k, name in enumerate(self.joint_names):
            v = arr[k]
            if not math.isfinite(v):
                raise ConfigurationError(f"{what}: joint {name!r} value {v} is not finite")
            if not self.continuous[k] and not (self.lower[k] - 1e-9 <= v <= self.upper[k] + 1e-9):
                raise ConfigurationError(
                    f"{what}: joint {name!r} = {v:g} is outside its limits "
                    f"[{self.lower[k]:g}, {self.upper[k]:g}]"
                )
        return self.wrap(arr)

    def home(self) -> np.ndarray:
        """Zero configuration clipped into the limits (the default start for unknown robots)."""
        return np.clip(np.zeros(self.dof), self.lower, self.upper)

    # ------------------------------------------------------------------ kinematics
    def frame_id(self, link: str) -> int:
        """Pinocchio frame id of a link; raises :class:`UnknownNameError` listing the links."""
        if link not in self.link_names:
            raise UnknownNameError("link", link, self.link_names)
        return int(self.model.getFrameId(link, pin.FrameType.BODY))

    def links_moved_by(self, joint: str) -> tuple[str, ...]:
        """Links in the subtree below ``joint`` (its child link and everything attached further
        out), in tree order; e.g. the arm links below the UVMS's first arm joint."""
        if joint not in self.joints:
            raise UnknownNameError("joint", joint, self.joints)
        by_parent: dict[str, list[str]] = {}
        for j in self.joints.values():
            by_parent.setdefault(j.parent, []).append(j.child)
        out: list[str] = []
        stack = [self.joints[joint].child]
        while stack:
            link = stack.pop()
            out.append(link)
            stack.extend(reversed(by_parent.get(link, [])))
        return tuple(out)

    def default_ee_link(self) -> str:
        """The end-effector link used when none is named: ``tcp`` if present, else the last link."""
        for cand in ("tcp", "tool0", "ee_link", "end_effector"):
            if cand in self.link_names:
                return cand
        return self.link_names[-1]

    def link_pose(self, q: np.ndarray, link: str) -> np.ndarray:
        """4x4 homogeneous pose of ``link`` in the robot root frame at planning configuration ``q``."""
        fid = self.frame_id(link)
        pin.framesForwardKinematics(self.model, self.data, self.full_configuration(q))
        return np.array(self.data.oMf[fid].homogeneous)

    def link_position(self, q: np.ndarray, link: str) -> np.ndarray:
        """Position (m) of ``link``'s origin in the robot root frame."""
        return self.link_pose(q, link)[:3, 3].copy()

    def position_jacobian(self, q: np.ndarray, link: str) -> np.ndarray:
        """3 x dof Jacobian of ``link``'s origin position (root-frame axes) w.r.t. planning joints.

        Mimic followers are folded into their master's column (chain rule with the multiplier).
        """
        return self.frame_jacobian(q, link)[:3]

    def frame_jacobian(self, q: np.ndarray, link: str) -> np.ndarray:
        """6 x dof Jacobian of ``link``'s frame w.r.t. planning joints: rows 0-2 the origin's linear
        velocity, rows 3-5 the angular velocity, both in root-frame axes (pinocchio's
        LOCAL_WORLD_ALIGNED). Mimic followers are folded into their master's column."""
        fid = self.frame_id(link)
        full = self.full_configuration(q)
        pin.computeJointJacobians(self.model, self.data, full)
        pin.updateFramePlacements(self.model, self.data)
        jac = pin.getFrameJacobian(self.model, self.data, fid, pin.ReferenceFrame.LOCAL_WORLD_ALIGNED)
        out = np.array(jac[:, self._plan_v_idx])
        for (idx_q, _nq), midx, mult, _off, _ in self._mimics:
            if midx is None:
                continue
            jid = self._joint_id_from_q(idx_q)
            out[:, midx] += mult * jac[:, self.model.idx_vs[jid]]
        return out

    def frame_pose_and_jacobian(self, q: np.ndarray, link: str) -> tuple[np.ndarray, np.ndarray]:
        """``(link_pose(q, link), frame_jacobian(q, link))`` from one kinematics pass (IK loops)."""
        fid = self.frame_id(link)
        pin.computeJointJacobians(self.model, self.data, self.full_configuration(q))
        pin.updateFramePlacement(self.model, self.data, fid)
        pose = np.array(self.data.oMf[fid].homogeneous)
        jac = pin.getFrameJacobian(self.model, self.data, fid, pin.ReferenceFrame.LOCAL_WORLD_ALIGNED)
        out = np.array(jac[:, self._plan_v_idx])
        for (idx_q, _nq), midx, mult, _off, _ in self._mimics:
            if midx is not None:
                out[:, midx] += mult * jac[:, self.model.idx_vs[self._joint_id_from_q(idx_q)]]
        return pose, out

    def _joint_id_from_q(self, idx_q: int) -> int:
        for jid in range(1, self.model.njoints):
            if self.model.idx_qs[jid] == idx_q:
                return jid
        raise RobotModelError(f"no joint at q index {idx_q}")


@dataclass(frozen=True)
class _Limit:
    lower: float | None
    upper: float | None
    velocity: float | None


@dataclass(frozen=True)
class _Mimic:
    joint: str
    multiplier: float | None
    offset: float | None


@dataclass(frozen=True)
class _Joint:
    name: str
    type: str
    parent: str
    child: str
    limit: _Limit | None
    mimic: _Mimic | None


def _attr_float(elem: Any, key: str, where: str) -> float | None:
    raw = elem.get(key)
    if raw is None:
        return None
    try:
        return float(raw)
    except ValueError:
        raise RobotModelError(f"{where}: attribute {key}={raw!r} is not a number") from None


def _parse_urdf_xml(path: Path) -> tuple[list[str], list[str], list[_Joint]]:
    """Link names, collision mesh file names and joints of a URDF, as written."""
    import xml.etree.ElementTree as ET  # noqa: PLC0415 - stdlib, only at load

    try:
        root = ET.parse(path).getroot()
    except (ET.ParseError, UnicodeDecodeError) as exc:
        raise RobotModelError(f"cannot parse URDF {path}: {exc}") from None
    if root.tag != "robot":
        raise RobotModelError(f"cannot parse URDF {path}: the root element is <{root.tag}>, not <robot>")
    links: list[str] = []
    meshes: list[str] = []
    for link in root.findall("link"):
        name = link.get("name")
        if not name:
            raise RobotModelError(f"cannot parse URDF {path}: a <link> has no name")
        links.append(name)
        for mesh in link.findall("collision/geometry/mesh"):
            if mesh.get("filename"):
                meshes.append(str(mesh.get("filename")))
    joints: list[_Joint] = []
    for j in root.findall("joint"):
        name, jtype = j.get("name"), j.get("type")
        parent, child = j.find("parent"), j.find("child")
        if not name or not jtype or parent is None or child is None or not parent.get("link") or not child.get("link"):
            raise RobotModelError(f"cannot parse URDF {path}: joint {name!r} needs a name, a type, "
                                  "a parent link and a child link")
        where = f"URDF {path.name}, joint {name!r}"
        lim = j.find("limit")
        limit = None if lim is None else _Limit(
            _attr_float(lim, "lower", where), _attr_float(lim, "upper", where), _attr_float(lim, "velocity", where)
        )
        mim = j.find("mimic")
        mimic = None
        if mim is not None:
            if not mim.get("joint"):
                raise RobotModelError(f"{where}: <mimic> names no joint")
            mimic = _Mimic(str(mim.get("joint")), _attr_float(mim, "multiplier", where),
                           _attr_float(mim, "offset", where))
        joints.append(_Joint(name, jtype, str(parent.get("link")), str(child.get("link")), limit, mimic))
    return links, meshes, joints


def _read_joint_table(path: Path, package_dirs: Sequence[str]) -> list[JointInfo]:
    """Parse and validate the URDF; return its joints in tree order."""
    urdf_dir = path.parent
    links, meshes, joints = _parse_urdf_xml(path)
    if not links:
        raise RobotModelError(f"URDF {path} defines no links")
    missing = [m for m in meshes if _resolve_uri(m, urdf_dir, package_dirs) is None]
    if missing:
        raise RobotModelError(
            f"URDF {path.name} references mesh files that cannot be found: {sorted(set(missing))[:5]}; "
            "pass the folder that contains the package with --package-dir"
        )
    children = {j.child for j in joints}
    roots = [lk for lk in links if lk not in children]
    if len(roots) != 1:
        raise RobotModelError(f"URDF {path.name} must have exactly one root link, found {roots}")
    by_parent: dict[str, list[object]] = {}
    for j in joints:
        by_parent.setdefault(j.parent, []).append(j)
    # depth-first, URDF order among siblings: the order of pinocchio's parser
    ordered = _depth_first(roots[0], by_parent)
    table: list[JointInfo] = []
    for j in ordered:
        jtype = j.type
        lim = j.limit
        if jtype == "continuous":
            lo, hi = -math.pi, math.pi
        elif jtype in ("revolute", "prismatic"):
            if lim is None or lim.lower is None or lim.upper is None:
                if jtype == "revolute":
                    raise RobotModelError(f"revolute joint {j.name!r} in {path.name} has no position limits")
                lo, hi = -UNLIMITED_PRISMATIC_BOUND, UNLIMITED_PRISMATIC_BOUND
            else:
                lo, hi = float(lim.lower), float(lim.upper)
            if not lo < hi:
                raise RobotModelError(
                    f"joint {j.name!r} in {path.name} has lower limit {lo} >= upper limit {hi}"
                )
        else:
            lo, hi = 0.0, 0.0
        vel = float(lim.velocity) if lim is not None and lim.velocity else float("nan")
        mimic = None
        if j.mimic is not None:
            mimic = (
                str(j.mimic.joint),
                float(j.mimic.multiplier if j.mimic.multiplier is not None else 1.0),
                float(j.mimic.offset if j.mimic.offset is not None else 0.0),
            )
        table.append(JointInfo(j.name, jtype, j.parent, j.child, lo, hi, vel, mimic))
    return table


def _depth_first(root: str, by_parent: Mapping[str, list[object]]) -> list:  # type: ignore[type-arg]
    out: list = []  # type: ignore[type-arg]

    def visit(link: str) -> None:
        for j in by_parent.get(link, []):
            out.append(j)
            visit(j.child)  # type: ignore[attr-defined]

    visit(root)
    return out
