"""A MuJoCo UVMS: the planned trajectory executed by a free-floating BlueROV2 Heavy in a current.

This is the physical simulator (``ahmp simulate --engine mujoco``), written independently of the
planner's network: nothing here reads :mod:`ahmp_ompl.belief`. The model is generated with
``mujoco.MjSpec`` from our URDF (primitive collision shapes, ``urdf/``) and a scene YAML:

* **Vehicle.** The links before the first link with mass (on ``urdf/uvms.urdf``: ``world`` and the
  ``heave`` joint) are the *vehicle DOFs* the planner plans; in MuJoCo the first massive link gets
  a free joint instead, and the planned values become the set pose of the station-keeping
  controller. Mass and inertia come from the URDF (13.0 kg, [BLUE]/[UVMS-sim]).
* **Buoyancy** is applied per body each control step at its centre of buoyancy (MuJoCo's
  ellipsoid fluid model adds none): the whole UVMS floats :data:`NET_BUOYANCY_FRACTION` above its
  weight, with the vehicle's centre of buoyancy :data:`VEHICLE_COB` above its centre of mass (a
  righting moment).
* **Fluid.** MuJoCo's ellipsoid model on every robot geom (``fluidshape="ellipsoid"``): drag,
  lift and added mass act on hull and arm, relative to the medium velocity ``opt.wind``.
* **Current.** ``opt.wind`` = a steady part (speed, heading in the world x-y plane) plus
  Ornstein-Uhlenbeck turbulence per horizontal axis (:data:`TURBULENCE_INTENSITY`,
  :data:`TURBULENCE_TIME_S`), ramped up during the warm-up.
* **Thrusters.** 8 T200s in the Heavy layout ([BLUE] ``bluerov2_heavy``): 4 vectored horizontal at
  yaw ±45°/±135°, 4 vertical; thrust limits :data:`T200_MAX_FORWARD_N` / :data:`T200_MAX_REVERSE_N`
  and a first-order spin-up lag; the wrench is allocated by the pseudo-inverse of the 6x8
  allocation matrix and scaled down uniformly when a thruster would saturate.
* **Station keeping.** A 6-DOF PID in the body frame on a *noisy pose estimate*: each estimated
  axis carries an OU error whose size grows as visibility falls (visual / DVL-aided navigation in
  turbid water); depth and attitude come from pressure sensor and IMU, which do not see.
* **Arm.** Every arm joint is a position servo (MuJoCo ``position`` actuator, torque-limited to
  the URDF effort) tracking the Ruckig trajectory at the control rate; the reaction of the arm's
  motion on the vehicle is physics.

An execution: a warm-up of :data:`WARMUP_S` holding station at the start pose while the current
builds up (the last :data:`SKERR_WINDOW_S` of it give the station-keeping error *reading*), the
trajectory, then :data:`SETTLE_S` holding the goal. It **fails** on any contact between a robot
geom and a scene geom (the pair is named), or when the tool ends farther than the goal tolerance
from where the plan puts it (the planned configuration with the vehicle at its set pose).

Sources (tags of ``shared/reference/uvms-facts.md``): [BLUE], [UVMS-sim], [IGN], [RDML-reach].
Blue Robotics' T200 and BlueROV2 Heavy figures quoted from memory are marked *unverified*.
Randomness: one numpy generator per execution (``seed``).
"""

from __future__ import annotations

import logging
import math
import xml.etree.ElementTree as ET
from collections import OrderedDict
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from ..errors import InputError, OptionsError, RobotModelError
from ..scene import Scene, rpy_to_matrix

logger = logging.getLogger(__name__)

__all__ = [
    "INSTALL_HINT",
    "Current",
    "MujocoOptions",
    "MujocoOutcome",
    "MujocoUVMS",
    "mujoco_available",
    "parse_current",
]

#: What to run when the ``mujoco`` package is missing.
INSTALL_HINT = "pip install 'ahmp_ompl[sim]'"

# --- water (fresh water at ~20 C) ---------------------------------------------------------------
#: Water density, kg/m^3 (fresh water; sea water is ~1025).
WATER_DENSITY = 1000.0
#: Dynamic viscosity of water at 20 C, Pa s.
WATER_VISCOSITY = 0.0009
#: Gravity, m/s^2.
GRAVITY = 9.81

# --- buoyancy -----------------------------------------------------------------------------------
#: Buoyancy in excess of weight, as a fraction of the weight: the Fossen-model parameters of
#: [UVMS-sim] give B = 114.8 N against W = 112.815 N (1.76 %): a trimmed ROV floats slightly, so
#: that a dead vehicle comes up.
NET_BUOYANCY_FRACTION = 114.8 / 112.815 - 1.0
#: Height of the vehicle's centre of buoyancy in its frame, m: z +0.06 ([IGN] CoB), above the CoM
#: (z +0.011): a righting moment of about 6.8 N m/rad.
VEHICLE_COB_Z = 0.06
#: The arm configuration the vehicle is trimmed for: an operator trims a UVMS with foam so that it
#: hangs level with the arm at its usual pose; here the vehicle's centre of buoyancy is moved in
#: x and y so that the whole UVMS has no buoyancy moment about its centre of mass with the arm at
#: the middle of its joint ranges. Other arm poses tilt it (the arm's 8.5 N net weight).
TRIM_AT_MID_RANGE = True
#: Displaced volume per arm link, litres ([RDML-reach] ``alpha_5_parameters.yaml``, DH links 0-4
#: mapped onto the URDF links); the vehicle's volume is what makes the total float as above.
ARM_LINK_VOLUME_L = {"m3_inline_link": 0.157, "m2_1_1_link": 0.032, "m2_joint_link": 0.218,
                     "m2_1_2_link": 0.032, "m1_link": 0.134}

# --- thrusters (BlueROV2 Heavy, [BLUE] bluerov2_heavy) -------------------------------------------
#: T200 maximum forward / reverse thrust at 16 V, N (Blue Robotics: 5.25 / 4.1 kgf; unverified).
T200_MAX_FORWARD_N = 5.25 * GRAVITY
T200_MAX_REVERSE_N = 4.1 * GRAVITY
#: Thruster spin-up time constant, s (an ESC + propeller responds within ~0.1 s; an assumption).
THRUSTER_TIME_CONSTANT_S = 0.1
#: Thruster positions in the vehicle frame (m) and directions: horizontal 1-4 at (+-0.14, +-0.092, 0)
#: with yaw +-45 / +-135 deg; vertical 5-8 at (+-0.118, +-0.215, 0.064) ([BLUE]).
THRUSTERS: tuple[tuple[tuple[float, float, float], tuple[float, float, float]], ...] = tuple(
    [((sx * 0.14, sy * 0.092, 0.0), (math.cos(yaw), math.sin(yaw), 0.0))
     for sx, sy, yaw in ((1, -1, math.pi / 4), (1, 1, -math.pi / 4), (-1, -1, -3 * math.pi / 4),
                         (-1, 1, 3 * math.pi / 4))]
    + [((sx * 0.118, sy * 0.215, 0.064), (0.0, 0.0, 1.0)) for sx, sy in ((1, -1), (1, 1), (-1, -1), (-1, 1))]
)

# --- station keeping ----------------------------------------------------------------------------
#: Closed-loop natural frequency of the position loop per axis (x, y, z, roll, pitch, yaw), rad/s:
#: a position-hold loop of ~2 rad/s horizontally (with 0.6 m/s of current it holds 0.2 m RMS, the
#: 0.1-0.3 m a BlueROV2 Heavy shows), softer in depth, stiffer in roll and pitch (8 thrusters).
PID_BANDWIDTH = (2.0, 2.0, 1.5, 4.0, 4.0, 2.0)
#: Damping ratio of the loop.
PID_DAMPING = 0.9
#: Integral gain as a fraction of ``Kp * bandwidth`` (slow integral: removes the steady drag).
PID_INTEGRAL_FRACTION = 0.4
#: Added-mass factor used to size the gains (the effective mass is (1 + this) x the dry mass): a
#: box-like ROV's added mass is of the order of half its mass (Fossen).
ADDED_MASS_FACTOR = 0.5
#: Std of the pose estimate error per axis in clear water (x, y, z m; roll, pitch, yaw rad):
#: DVL / visual odometry ~2 cm horizontally, pressure depth ~5 mm, IMU attitude ~0.3 deg, heading
#: ~0.6 deg.
ESTIMATE_SIGMA = (0.02, 0.02, 0.005, 0.005, 0.005, 0.01)
#: Relative growth of the estimate error at zero visibility per axis (x, y, z, roll, pitch, yaw):
#: visual navigation loses its features in turbid water (x 4 at v = 0); depth and attitude do not see.
ESTIMATE_VISIBILITY_GAIN = (3.0, 3.0, 0.0, 0.0, 0.0, 1.0)
#: Correlation time of the estimate error, s (a filtered navigation solution drifts slowly).
ESTIMATE_TIME_S = 1.0
#: Std of the measured body velocity (DVL / gyro), m/s and rad/s.
VELOCITY_SIGMA = (0.01, 0.01, 0.01, 0.005, 0.005, 0.005)

# --- arm servos (Reach Alpha 5) ------------------------------------------------------------------
#: Position-servo stiffness, N m/rad: the 9 N m URDF effort is reached at 0.3 rad of error.
ARM_KP = 30.0
#: Servo velocity damping, N m s/rad (a tracking lag of about 0.017 rad at 0.5 rad/s).
ARM_KV = 1.0
#: Reflected rotor inertia of each geared joint, kg m^2 (an assumption: high-ratio gearmotors).
ARM_ARMATURE = 0.005

# --- execution ----------------------------------------------------------------------------------
#: Physics time step, s: a 10 s trajectory in a 0.3-0.8 m/s current gives the same station-keeping
#: error, offset and tool error to 1 mm at 0.002, 0.004 and 0.005 s (semi-implicit Euler), so the
#: cheapest is used; contacts keep MuJoCo's default 0.02 s time constant (>= 2 steps).
TIMESTEP_S = 0.005
#: Control rate of the station-keeping loop and the arm commands, Hz (ArduSub / Alpha 5: 50 Hz).
CONTROL_RATE_HZ = 50.0
#: Station keeping before the motion, s (the current ramps up over its first half).
WARMUP_S = 6.0
#: Window at the end of the warm-up whose RMS horizontal estimated error is the station-keeping
#: error reading, s.
SKERR_WINDOW_S = 2.0
#: Holding the goal after the trajectory before the tool is measured, s.
SETTLE_S = 2.0
#: Goal tolerance on the tool, m (the same as :data:`ahmp_ompl.sim.GOAL_TOLERANCE_M`).
GOAL_TOLERANCE_M = 0.25
#: Turbulence intensity: std of each horizontal current component as a fraction of the mean speed
#: (tidal channels: ~10 %), plus a floor in still water, m/s.
TURBULENCE_INTENSITY = 0.10
TURBULENCE_FLOOR_MPS = 0.01
#: Correlation time of the turbulence, s.
TURBULENCE_TIME_S = 2.0

#: Contact bits: scene geoms collide with robot geoms only (robot self-contacts are not failures
#: here: the planner guarantees those with its own checker).
_SCENE_CONTYPE, _ROBOT_CONAFFINITY = 1, 1


def _integrator(mj: Any) -> Any:
    """The integrator: semi-implicit Euler (``implicitfast`` also differentiates the fluid forces
    and costs 3-4x as much per step for the same trajectories at this time step)."""
    return mj.mjtIntegrator.mjINT_EULER


def mujoco_available() -> bool:
    """True when the ``mujoco`` package imports."""
    try:
        import mujoco  # noqa: F401
    except ImportError:
        return False
    return True


def _mujoco() -> Any:
    try:
        import mujoco
    except ImportError:
        raise InputError(f"the MuJoCo engine needs the mujoco package: {INSTALL_HINT}") from None
    return mujoco


@dataclass(frozen=True)
class Current:
    """The water current: ``speed`` (m/s, >= 0) towards ``heading_deg`` (world frame, degrees from
    +x towards +y), with OU turbulence of std ``turbulence_intensity * speed`` (plus a floor)."""

    speed: float = 0.0
    heading_deg: float = 0.0
    turbulence_intensity: float = TURBULENCE_INTENSITY

    def __post_init__(self) -> None:
        for name in ("speed", "heading_deg", "turbulence_intensity"):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, int | float) or not math.isfinite(v):
                raise OptionsError(f"Current.{name} must be a finite number, got {v!r}")
        if self.speed < 0 or self.turbulence_intensity < 0:
            raise OptionsError("Current.speed and turbulence_intensity must be >= 0")

    @property
    def velocity(self) -> np.ndarray:
        """Steady part (3,), m/s."""
        h = math.radians(self.heading_deg)
        return np.array([self.speed * math.cos(h), self.speed * math.sin(h), 0.0])


def parse_current(text: str) -> Current:
    """``SPEED[,HEADING_DEG]`` (m/s, degrees) as a :class:`Current`."""
    parts = [p.strip() for p in str(text).split(",")]
    if not 1 <= len(parts) <= 2:
        raise InputError(f"--current takes SPEED[,HEADING_DEG], got {text!r}")
    try:
        vals = [float(p) for p in parts]
    except ValueError:
        raise InputError(f"--current takes SPEED[,HEADING_DEG] (numbers), got {text!r}") from None
    if not all(math.isfinite(v) for v in vals) or vals[0] < 0:
        raise InputError(f"--current speed must be a finite number >= 0 m/s, got {text!r}")
    return Current(vals[0], vals[1] if len(vals) > 1 else 0.0)


@dataclass(frozen=True)
class MujocoOptions:
    """Execution settings (defaults: the module's named constants).

    ``stop_at_contact``: end the execution at the first robot-scene contact. ``station_keeping``:
    False leaves the thrusters off (the vehicle drifts with buoyancy and the current)."""

    timestep: float = TIMESTEP_S
    control_rate_hz: float = CONTROL_RATE_HZ
    warmup_s: float = WARMUP_S
    settle_s: float = SETTLE_S
    goal_tolerance: float = GOAL_TOLERANCE_M
    stop_at_contact: bool = True
    station_keeping: bool = True

    def __post_init__(self) -> None:
        for name in ("timestep", "control_rate_hz", "goal_tolerance"):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, int | float) or not (math.isfinite(v) and v > 0):
                raise OptionsError(f"MujocoOptions.{name} must be a finite number > 0, got {v!r}")
        for name in ("warmup_s", "settle_s"):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, int | float) or not (math.isfinite(v) and v >= 0):
                raise OptionsError(f"MujocoOptions.{name} must be a finite number >= 0, got {v!r}")
        steps = 1.0 / (self.control_rate_hz * self.timestep)
        if abs(steps - round(steps)) > 1e-6 or round(steps) < 1:
            raise OptionsError(f"MujocoOptions: 1/control_rate_hz must be a multiple of the timestep "
                               f"({self.timestep} s), got {self.control_rate_hz} Hz")

    @property
    def substeps(self) -> int:
        """Physics steps per control step."""
        return int(round(1.0 / (self.control_rate_hz * self.timestep)))


@dataclass(frozen=True)
class MujocoOutcome:
    """One execution in MuJoCo.

    Attributes:
        success: no robot-scene contact and ``tcp_error_m <= goal tolerance``.
        contact: a robot geom touched a scene geom (the execution stopped there).
        contact_pairs: ``"robot_geom|scene_geom"`` of the contacts, sorted.
        first_contact_time: time of the first contact from the start of the trajectory, s (negative
            during the warm-up), or None.
        tcp_error_m: distance of the tool from its planned goal position at the end, m.
        max_vehicle_offset_m: largest distance of the vehicle from its set position during the
            trajectory and the settling, m.
        station_keeping_error_m: RMS horizontal error of the controller's estimate from the set
            point over the end of the warm-up, m (what the controller reads).
        saturation_fraction: fraction of control steps where a thruster saturated.
        duration_s: the trajectory's duration, s.
        final_vehicle_offset: vehicle position minus its set position at the end (world x, y, z), m.
    """

    success: bool
    contact: bool
    contact_pairs: tuple[str, ...]
    first_contact_time: float | None
    tcp_error_m: float
    max_vehicle_offset_m: float
    station_keeping_error_m: float
    saturation_fraction: float
    duration_s: float
    final_vehicle_offset: tuple[float, float, float] = (0.0, 0.0, 0.0)

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready dict."""
        return {"success": self.success, "contact": self.contact, "contact_pairs": list(self.contact_pairs),
                "first_contact_time_s": self.first_contact_time, "tcp_error_m": self.tcp_error_m,
                "max_vehicle_offset_m": self.max_vehicle_offset_m,
                "station_keeping_error_m": self.station_keeping_error_m,
                "saturation_fraction": self.saturation_fraction, "duration_s": self.duration_s,
                "final_vehicle_offset_m": list(self.final_vehicle_offset)}


# --- warm-up reuse ------------------------------------------------------------------------------
@dataclass
class _WarmState:
    """Everything an execution carries out of its warm-up: the MuJoCo state (a copy of the
    ``MjData``) and the controller's, the noise processes', and what the warm-up measured."""

    data: Any
    turb: np.ndarray
    est: np.ndarray
    integ: np.ndarray
    sk_sq: list[float]
    saturated: int
    contacts: set[str]
    first_contact: float | None


#: Warm-ups kept by :meth:`MujocoUVMS.execute` (least recently used dropped first): the
#: executions k = 0..K-1 of one leg, shared by every planner's path of the leg.
WARMUP_CACHE_SIZE = 64


# --- URDF ---------------------------------------------------------------------------------------
@dataclass
class _Link:
    name: str
    mass: float = 0.0
    com: np.ndarray = field(default_factory=lambda: np.zeros(3))
    inertia_rot: np.ndarray = field(default_factory=lambda: np.eye(3))
    inertia: np.ndarray = field(default_factory=lambda: np.zeros(3))
    geoms: list[tuple[str, str, list[float], np.ndarray]] = field(default_factory=list)  # name, type, size, T


@dataclass
class _Joint:
    name: str
    type: str
    parent: str
    child: str
    origin: np.ndarray
    axis: np.ndarray
    lower: float
    upper: float
    effort: float


def _floats(text: str | None, n: int, default: float = 0.0) -> np.ndarray:
    if text is None:
        return np.full(n, default)
    vals = [float(v) for v in text.split()]
    if len(vals) != n:
        raise RobotModelError(f"URDF: expected {n} numbers, got {text!r}")
    return np.array(vals)


def _origin(el: ET.Element | None) -> np.ndarray:
    t = np.eye(4)
    if el is not None:
        t[:3, :3] = rpy_to_matrix(_floats(el.get("rpy"), 3).tolist())
        t[:3, 3] = _floats(el.get("xyz"), 3)
    return t


def _parse_urdf(path: Path) -> tuple[dict[str, _Link], list[_Joint], str]:
    try:
        root = ET.parse(path).getroot()
    except (OSError, ET.ParseError) as exc:
        raise RobotModelError(f"cannot read URDF {path}: {exc}") from None
    links: dict[str, _Link] = {}
    for el in root.findall("link"):
        link = _Link(el.get("name", ""))
        inert = el.find("inertial")
        if inert is not None:
            m = inert.find("mass")
            link.mass = float(m.get("value", "0")) if m is not None else 0.0
            o = _origin(inert.find("origin"))
            i = inert.find("inertia")
            full = np.zeros((3, 3))
            if i is not None:
                g = {k: float(i.get(k, "0")) for k in ("ixx", "ixy", "ixz", "iyy", "iyz", "izz")}
                full = np.array([[g["ixx"], g["ixy"], g["ixz"]], [g["ixy"], g["iyy"], g["iyz"]],
                                 [g["ixz"], g["iyz"], g["izz"]]])
            w, v = np.linalg.eigh(full)
            if np.linalg.det(v) < 0:
                v[:, 0] *= -1
            link.com, link.inertia_rot, link.inertia = o[:3, 3], o[:3, :3] @ v, w
        for k, col in enumerate(el.findall("collision")):
            geo = col.find("geometry")
            shape = None if geo is None else next(iter(geo), None)
            if shape is None:
                continue
            name = f"{link.name}/{col.get('name') or k}"
            t = _origin(col.find("origin"))
            if shape.tag == "box":
                link.geoms.append((name, "box", list(_floats(shape.get("size"), 3) / 2), t))
            elif shape.tag == "cylinder":
                link.geoms.append((name, "cylinder", [float(shape.get("radius", "0")),
                                                      float(shape.get("length", "0")) / 2], t))
            elif shape.tag == "sphere":
                link.geoms.append((name, "sphere", [float(shape.get("radius", "0"))], t))
            else:
                raise RobotModelError(f"URDF {path}: link {link.name!r} has a {shape.tag} collision; the MuJoCo "
                                      "engine takes primitive shapes (box, cylinder, sphere)")
        links[link.name] = link
    joints = []
    for el in root.findall("joint"):
        par, chi = el.find("parent"), el.find("child")
        if par is None or chi is None:
            raise RobotModelError(f"URDF {path}: joint {el.get('name')!r} needs parent and child")
        lim = el.find("limit")
        ax = el.find("axis")
        joints.append(_Joint(
            el.get("name", ""), el.get("type", "fixed"), par.get("link", ""), chi.get("link", ""),
            _origin(el.find("origin")), _floats(None if ax is None else ax.get("xyz"), 3, 0.0) if ax is not None
            else np.array([1.0, 0.0, 0.0]),
            float(lim.get("lower", "0")) if lim is not None else 0.0,
            float(lim.get("upper", "0")) if lim is not None else 0.0,
            float(lim.get("effort", "0")) if lim is not None else 0.0))
    children = {j.child for j in joints}
    roots = [n for n in links if n not in children]
    if len(roots) != 1:
        raise RobotModelError(f"URDF {path}: needs exactly one root link, found {roots}")
    return links, joints, roots[0]


def _quat(rot: np.ndarray) -> np.ndarray:
    """Unit quaternion (w, x, y, z) of a rotation matrix."""
    mj = _mujoco()
    q = np.zeros(4)
    mj.mju_mat2Quat(q, np.ascontiguousarray(rot, dtype=float).ravel())
    return q


def _joint_transform(j: _Joint, q: float) -> np.ndarray:
    t = j.origin.copy()
    if j.type == "prismatic":
        t[:3, 3] += j.origin[:3, :3] @ (j.axis * q)
    elif j.type in ("revolute", "continuous"):
        a = j.axis / np.linalg.norm(j.axis)
        k = np.array([[0, -a[2], a[1]], [a[2], 0, -a[0]], [-a[1], a[0], 0]])
        r = np.eye(3) + math.sin(q) * k + (1 - math.cos(q)) * k @ k
        t[:3, :3] = j.origin[:3, :3] @ r
    return t


# --- the model ----------------------------------------------------------------------------------
class MujocoUVMS:
    """The UVMS of ``urdf`` in ``scene`` as a MuJoCo model, and its executions.

    Args:
        urdf: the robot description (primitive collision shapes).
        scene: a :class:`~ahmp_ompl.scene.Scene`, a scene YAML path, or None (open water).
        options: execution settings.
    """

    def __init__(self, urdf: str | Path, scene: Scene | str | Path | None = None,
                 options: MujocoOptions | None = None) -> None:
        self._mj = _mujoco()
        self.options = options if options is not None else MujocoOptions()
        path = Path(urdf)
        if not path.is_file():
            raise InputError(f"URDF file not found: {path}")
        if scene is None:
            self.scene = Scene(name="open water")
        elif isinstance(scene, Scene):
            self.scene = scene
        else:
            self.scene = Scene.from_yaml(scene)
        self._links, self._joints, root = _parse_urdf(path)
        self._by_child = {j.child: j for j in self._joints}
        self._children: dict[str, list[_Joint]] = {}
        for j in self._joints:
            self._children.setdefault(j.parent, []).append(j)
        # vehicle DOFs: the chain from the root to the first link with mass
        self.vehicle_joints: list[_Joint] = []
        link = root
        while self._links[link].mass <= 0.0:
            kids = self._children.get(link, [])
            if len(kids) != 1:
                raise RobotModelError(f"URDF {path}: no single chain from the root {root!r} to a link with mass "
                                      "(the vehicle)")
            if kids[0].type != "fixed":
                self.vehicle_joints.append(kids[0])
            link = kids[0].child
        self.vehicle_link = link
        self.arm_joints = [j for j in self._joints if j.type in ("revolute", "continuous", "prismatic")
                           and j not in self.vehicle_joints]
        self.tool_link = "tcp" if "tcp" in self._links else self._joints[-1].child
        self._inner_geoms = _inner_geoms(self._links)
        self.model = self._build()
        self._data = self._mj.MjData(self.model)
        self._prepare()
        # warm-ups by their inputs (start, current, visibility, seed): see :meth:`execute`
        self._warm: OrderedDict[tuple[Any, ...], _WarmState] = OrderedDict()
        self._last_plan: tuple[Any, list[np.ndarray], np.ndarray, np.ndarray] | None = None
        self.warmup_hits = 0

    # -- building --
    def _root_to_vehicle(self, values: dict[str, float]) -> np.ndarray:
        """Vehicle frame in the robot root frame at the vehicle DOFs' ``values``."""
        t = np.eye(4)
        link = self.vehicle_link
        chain = []
        while link in self._by_child:
            chain.append(self._by_child[link])
            link = self._by_child[link].parent
        for j in reversed(chain):
            t = t @ _joint_transform(j, values.get(j.name, 0.0))
        return t

    def _build(self) -> Any:
        mj = self._mj
        spec = mj.MjSpec()
        spec.modelname = "uvms"
        spec.compiler.inertiafromgeom = mj.mjtInertiaFromGeom.mjINERTIAFROMGEOM_FALSE
        spec.compiler.degree = False  # joint ranges in radians, as in the URDF
        opt = spec.option
        opt.timestep = self.options.timestep
        opt.density, opt.viscosity = WATER_DENSITY, WATER_VISCOSITY
        opt.gravity = [0.0, 0.0, -GRAVITY]
        opt.integrator = _integrator(mj)
        world = spec.worldbody
        for ob in self.scene:
            g = world.add_geom()
            g.name = ob.name
            t = ob.pose.matrix()
            g.pos, g.quat = t[:3, 3], _quat(t[:3, :3])
            if ob.type == "box" and ob.size is not None:
                g.type, g.size = mj.mjtGeom.mjGEOM_BOX, [s / 2 for s in ob.size]
            elif ob.type == "cylinder" and ob.radius is not None and ob.length is not None:
                g.type, g.size = mj.mjtGeom.mjGEOM_CYLINDER, [ob.radius, ob.length / 2, 0.0]
            elif ob.type == "sphere" and ob.radius is not None:
                g.type, g.size = mj.mjtGeom.mjGEOM_SPHERE, [ob.radius, 0.0, 0.0]
            else:
                raise InputError(f"scene obstacle {ob.name!r} is a {ob.type}; the MuJoCo engine takes box, "
                                 "cylinder and sphere obstacles")
            g.contype, g.conaffinity = _SCENE_CONTYPE, 0
            g.rgba = [0.6, 0.6, 0.5, 1.0]
        home = {j.name: 0.5 * (j.lower + j.upper) for j in self.vehicle_joints}
        t0 = self.scene.robot_pose.matrix() @ self._root_to_vehicle(home)
        body = world.add_body()
        body.name = self.vehicle_link
        body.pos, body.quat = t0[:3, 3], _quat(t0[:3, :3])
        body.add_freejoint().name = "vehicle_free"
        self._add_link(spec, body, self.vehicle_link)
        for k, (pos, direction) in enumerate(THRUSTERS):
            site = body.add_site()
            site.name = f"thruster_{k + 1}"
            site.pos = list(pos)
            z = np.array(direction)
            x = np.cross([0.0, 1.0, 0.0] if abs(z[1]) < 0.9 else [1.0, 0.0, 0.0], z)
            x /= np.linalg.norm(x)
            site.quat = _quat(np.column_stack([x, np.cross(z, x), z]))
            act = spec.add_actuator()
            act.name = f"thruster_{k + 1}"
            act.trntype = mj.mjtTrn.mjTRN_SITE
            act.target = site.name
            act.gear = [0.0, 0.0, 1.0, 0.0, 0.0, 0.0]
            act.ctrllimited = mj.mjtLimited.mjLIMITED_TRUE
            act.ctrlrange = [-T200_MAX_REVERSE_N, T200_MAX_FORWARD_N]
            act.dyntype = mj.mjtDyn.mjDYN_FILTEREXACT
            act.dynprm[0] = THRUSTER_TIME_CONSTANT_S
        for j in self.arm_joints:
            act = spec.add_actuator()
            act.name = f"servo_{j.name}"
            act.trntype = mj.mjtTrn.mjTRN_JOINT
            act.target = j.name
            act.set_to_position(kp=ARM_KP, kv=ARM_KV)
            if j.effort > 0:
                act.forcelimited = mj.mjtLimited.mjLIMITED_TRUE
                act.forcerange = [-j.effort, j.effort]
        return spec.compile()

    def _add_link(self, spec: Any, body: Any, name: str) -> None:
        mj = self._mj
        link = self._links[name]
        body.explicitinertial = True
        body.mass = max(link.mass, 0.0)
        body.ipos = link.com
        body.iquat = _quat(link.inertia_rot)
        body.inertia = np.maximum(link.inertia, 0.0)
        types = {"box": mj.mjtGeom.mjGEOM_BOX, "cylinder": mj.mjtGeom.mjGEOM_CYLINDER,
                 "sphere": mj.mjtGeom.mjGEOM_SPHERE}
        for gname, kind, size, t in link.geoms:
            g = body.add_geom()
            g.name, g.type = gname, types[kind]
            g.size = [*size, *([0.0] * (3 - len(size)))]
            g.pos, g.quat = t[:3, 3], _quat(t[:3, :3])
            g.contype, g.conaffinity = 0, _ROBOT_CONAFFINITY
            # the fluid model acts per geom: a geom inside another (the plate in the hull) would
            # count its drag twice
            g.fluid_ellipsoid = 0.0 if gname in self._inner_geoms else 1.0
            g.rgba = [0.2, 0.4, 0.8, 0.6] if name == self.vehicle_link else [0.15, 0.15, 0.15, 1.0]
        for j in self._children.get(name, []):
            child = body.add_body()
            child.name = j.child
            child.pos, child.quat = j.origin[:3, 3], _quat(j.origin[:3, :3])
            if j.type in ("revolute", "continuous", "prismatic"):
                jt = child.add_joint()
                jt.name = j.name
                jt.type = mj.mjtJoint.mjJNT_SLIDE if j.type == "prismatic" else mj.mjtJoint.mjJNT_HINGE
                jt.axis = j.axis / np.linalg.norm(j.axis)
                jt.armature = ARM_ARMATURE
                if j.type != "continuous" and j.upper > j.lower:
                    jt.limited = mj.mjtLimited.mjLIMITED_TRUE
                    jt.range = [j.lower, j.upper]
            elif j.type != "fixed":
                raise RobotModelError(f"URDF joint {j.name!r} has type {j.type!r}; the MuJoCo engine takes "
                                      "revolute, continuous, prismatic and fixed joints")
            self._add_link(spec, child, j.child)

    def _prepare(self) -> None:
        mj, m = self._mj, self.model
        self._vehicle_id = mj.mj_name2id(m, mj.mjtObj.mjOBJ_BODY, self.vehicle_link)
        self._tool_id = mj.mj_name2id(m, mj.mjtObj.mjOBJ_BODY, self.tool_link)
        self._arm_qpos = np.array([m.jnt_qposadr[mj.mj_name2id(m, mj.mjtObj.mjOBJ_JOINT, j.name)]
                                   for j in self.arm_joints], dtype=int)
        self._arm_dof = np.array([m.jnt_dofadr[mj.mj_name2id(m, mj.mjtObj.mjOBJ_JOINT, j.name)]
                                  for j in self.arm_joints], dtype=int)
        self._robot_geom = np.array([m.geom_bodyid[g] != 0 for g in range(m.ngeom)])
        # buoyancy per body: arm links by their volumes, the vehicle makes up the rest
        total_mass = float(m.body_mass[1:].sum())
        target = (1.0 + NET_BUOYANCY_FRACTION) * total_mass * GRAVITY
        self._buoy: list[tuple[int, float, np.ndarray]] = []  # body, force (N), CoB in the body frame
        arm_b = 0.0
        for name, litres in ARM_LINK_VOLUME_L.items():
            bid = mj.mj_name2id(m, mj.mjtObj.mjOBJ_BODY, name)
            if bid >= 0:
                f = WATER_DENSITY * litres * 1e-3 * GRAVITY
                arm_b += f
                self._buoy.append((bid, f, m.body_ipos[bid].copy()))  # link CoB ~ its CoM
        b_v = target - arm_b
        cob = np.array([0.0, 0.0, VEHICLE_COB_Z])
        if TRIM_AT_MID_RANGE:
            d = self._mj.MjData(m)
            d.qpos[3] = 1.0
            d.qpos[self._arm_qpos] = [0.5 * (j.lower + j.upper) for j in self.arm_joints]
            mj.mj_kinematics(m, d)
            com = (m.body_mass[:, None] * d.xipos).sum(0) / total_mass
            moment = sum(f * (d.xipos[bid, :2] - com[:2]) for bid, f, _ in self._buoy)
            cob[:2] = com[:2] - moment / b_v - d.xpos[self._vehicle_id, :2]
        self.vehicle_cob = cob
        self._buoy.append((self._vehicle_id, b_v, cob))
        self.total_mass = total_mass
        self.buoyancy_n = target
        # thruster allocation: wrench (body frame, about the vehicle origin) per unit thrust
        b = np.zeros((6, len(THRUSTERS)))
        for k, (pos, d) in enumerate(THRUSTERS):
            b[:3, k] = d
            b[3:, k] = np.cross(pos, d)
        self.allocation = b
        self._alloc_pinv = np.linalg.pinv(b)
        m_eff = (1.0 + ADDED_MASS_FACTOR) * total_mass
        mj.mj_forward(m, self._data)
        inertia = np.diag(self._composite_inertia())
        eff = np.array([m_eff] * 3 + list((1.0 + ADDED_MASS_FACTOR) * inertia))
        w = np.array(PID_BANDWIDTH)
        self.kp = eff * w * w
        self.kd = 2.0 * PID_DAMPING * eff * w
        self.ki = PID_INTEGRAL_FRACTION * self.kp * w
        self._thruster_act = np.arange(len(THRUSTERS))
        self._servo_act = np.arange(len(THRUSTERS), len(THRUSTERS) + len(self.arm_joints))

    def _composite_inertia(self) -> np.ndarray:
        """Rotational inertia of the whole UVMS about the vehicle origin in the vehicle frame (3x3)."""
        m, d = self.model, self._data
        r0 = d.xmat[self._vehicle_id].reshape(3, 3)
        p0 = d.xpos[self._vehicle_id]
        tot = np.zeros((3, 3))
        for b in range(1, m.nbody):
            rb = d.ximat[b].reshape(3, 3)
            ib = rb @ np.diag(m.body_inertia[b]) @ rb.T
            r = d.xipos[b] - p0
            tot += ib + m.body_mass[b] * (r @ r * np.eye(3) - np.outer(r, r))
        return r0.T @ tot @ r0

    # -- queries --
    @property
    def body_names(self) -> list[str]:
        """The model's bodies except the world."""
        mj = self._mj
        return [mj.mj_id2name(self.model, mj.mjtObj.mjOBJ_BODY, b) for b in range(1, self.model.nbody)]

    def set_pose(self, values: dict[str, float]) -> np.ndarray:
        """World pose (4x4) of the vehicle at the vehicle DOFs' ``values``."""
        return self.scene.robot_pose.matrix() @ self._root_to_vehicle(values)

    def tool_position(self, vehicle_pose: np.ndarray, arm_q: np.ndarray) -> np.ndarray:
        """World position of the tool with the vehicle at ``vehicle_pose`` (4x4) and the arm at ``arm_q``."""
        mj = self._mj
        d = mj.MjData(self.model)
        d.qpos[:3] = vehicle_pose[:3, 3]
        d.qpos[3:7] = _quat(vehicle_pose[:3, :3])
        d.qpos[self._arm_qpos] = arm_q
        mj.mj_kinematics(self.model, d)
        return d.xpos[self._tool_id].copy()

    def _split(self, joint_names: Sequence[str], positions: np.ndarray) -> tuple[list[dict[str, float]], np.ndarray]:
        names = list(joint_names)
        known = {j.name for j in self.vehicle_joints} | {j.name for j in self.arm_joints}
        bad = [n for n in names if n not in known]
        missing = [j.name for j in self.arm_joints if j.name not in names]
        if bad or missing:
            raise InputError(f"trajectory joints {names} do not match the robot: unknown {bad}, missing arm "
                             f"joints {missing}; the robot's joints: {sorted(known)}")
        veh = [{j.name: float(row[names.index(j.name)]) for j in self.vehicle_joints if j.name in names}
               for row in positions]
        arm = positions[:, [names.index(j.name) for j in self.arm_joints]]
        return veh, arm

    def geom_name(self, g: int) -> str:
        """Name of geom ``g`` (its body's name if unnamed)."""
        mj = self._mj
        name = mj.mj_id2name(self.model, mj.mjtObj.mjOBJ_GEOM, g)
        return name or f"{mj.mj_id2name(self.model, mj.mjtObj.mjOBJ_BODY, self.model.geom_bodyid[g])}/{g}"

    # -- execution --
    def execute(self, times: np.ndarray, positions: np.ndarray, joint_names: Sequence[str], *,
                current: Current | None = None, visibility: float = 1.0,
                seed: int | Sequence[int] | np.random.Generator = 0,
                trace: list[dict[str, Any]] | None = None) -> MujocoOutcome:
        """Execute ``positions`` (T, d) sampled at ``times`` (T,) s (a Ruckig trajectory; sampled
        at the control rate, held between samples), under ``current`` and ``visibility`` in [0, 1].
        ``trace``, when given, receives one dict per control step (time, vehicle position and set
        position, thrust, current).

        The warm-up depends only on the start, the current, the visibility, the seed and the
        options (its random numbers are the first rows of the execution's noise, drawn in time
        order), so it is simulated once per such inputs and restored from a saved state
        (``mj_copyData``) for every other trajectory from the same start with the same seed: the
        outcome is bit-for-bit the one of a fresh warm-up (common random numbers make this the
        usual case: every planner's path of a leg starts at the leg's start with execution k's
        seed). Not with ``trace`` or a ``numpy`` generator as ``seed``."""
        mj, m = self._mj, self.model
        opts = self.options
        t = np.asarray(times, dtype=float)
        q = np.asarray(positions, dtype=float)
        if t.ndim != 1 or t.size < 1 or q.shape != (t.size, len(joint_names)) or not (
                np.all(np.isfinite(t)) and np.all(np.isfinite(q))) or np.any(np.diff(t) <= 0):
            raise InputError(f"the trajectory needs increasing finite times (T,) and positions (T, "
                             f"{len(joint_names)}); got {t.shape} and {q.shape}")
        if isinstance(visibility, bool) or not (0.0 <= float(visibility) <= 1.0):
            raise InputError(f"visibility must be in [0, 1], got {visibility!r}")
        cur = current if current is not None else Current()
        rng = seed if isinstance(seed, np.random.Generator) else np.random.default_rng(seed)
        seed_key = None if isinstance(seed, np.random.Generator) else (
            (int(seed),) if isinstance(seed, int | np.integer) else tuple(int(v) for v in seed))
        dt_c = 1.0 / opts.control_rate_hz
        ctl_t = np.arange(0.0, t[-1] - t[0] + 1e-9, dt_c)
        # the set points of the last trajectory are kept: the executions of one path differ
        # only in their random numbers
        plan_key = (tuple(joint_names), t.tobytes(), q.tobytes())
        if self._last_plan is not None and self._last_plan[0] == plan_key:
            set_poses, arm_cmd, planned_tool = self._last_plan[1], self._last_plan[2], self._last_plan[3]
        else:
            veh_vals, arm_q = self._split(joint_names, q)
            # zero-order hold of the nearest sample at or before each control time
            idx = np.clip(np.searchsorted(t - t[0], ctl_t + 1e-9, side="right") - 1, 0, t.size - 1)
            set_poses = [self.set_pose(veh_vals[i]) for i in idx]
            arm_cmd = arm_q[idx]
            planned_tool = self.tool_position(set_poses[-1], arm_cmd[-1])
            self._last_plan = (plan_key, set_poses, arm_cmd, planned_tool)
        n_warm = int(round(opts.warmup_s / dt_c))
        n_settle = int(round(opts.settle_s / dt_c))
        n_ramp = max(1, n_warm // 2)
        n_skerr = min(n_warm, int(round(SKERR_WINDOW_S / dt_c)))
        total = n_warm + len(ctl_t) + n_settle
        d = self._data
        mj.mj_resetData(m, d)
        start = set_poses[0]
        d.qpos[:3], d.qpos[3:7] = start[:3, 3], _quat(start[:3, :3])
        d.qpos[self._arm_qpos] = arm_cmd[0]
        d.ctrl[self._servo_act] = arm_cmd[0]
        mj.mj_forward(m, d)
        # noise: estimate error (OU), velocity noise (white), turbulence (OU)
        vis = float(visibility)
        est_sig = np.array(ESTIMATE_SIGMA) * (1.0 + np.array(ESTIMATE_VISIBILITY_GAIN) * (1.0 - vis))
        a_est = math.exp(-dt_c / ESTIMATE_TIME_S)
        turb_sig = cur.turbulence_intensity * cur.speed + TURBULENCE_FLOOR_MPS
        a_turb = math.exp(-dt_c / TURBULENCE_TIME_S)
        integ = np.zeros(6)
        vel_sig = np.array(VELOCITY_SIGMA)
        steady = cur.velocity
        sub = opts.substeps
        contacts: set[str] = set()
        first_contact: float | None = None
        max_off = 0.0
        sk_sq: list[float] = []
        saturated = 0
        prev_set = start
        # every random number of the execution, drawn row by row in time: two trajectories from
        # equally seeded generators see the same water over their common duration (common
        # random numbers for paired comparisons)
        noise = rng.standard_normal((total + 1, 14))
        turb = turb_sig * noise[0, :2]  # both start from their stationary distributions
        est = est_sig * noise[0, 2:8]
        k_turb = math.sqrt(1 - a_turb * a_turb) * turb_sig
        k_est = math.sqrt(1 - a_est * a_est) * est_sig
        b_ids = np.array([b for b, _, _ in self._buoy], dtype=int)
        b_f = np.array([f for _, f, _ in self._buoy])
        b_cob = np.array([c for _, _, c in self._buoy])
        kp, ki, kd = self.kp, self.ki, self.kd
        pinv = self._alloc_pinv
        lim_hi, lim_lo = T200_MAX_FORWARD_N, -T200_MAX_REVERSE_N
        rot9 = np.empty(9)
        r_small = np.eye(3)  # the estimate's small-angle attitude error, filled in place per step
        v_meas = np.empty(6)
        v_ref = np.zeros(6)
        wind = m.opt.wind
        sp = start
        warm_key = None
        if seed_key is not None and trace is None and n_warm > 0:
            warm_key = (start.tobytes(), np.asarray(arm_cmd[0], dtype=float).tobytes(), cur, vis, seed_key, n_warm)
        k0 = 0
        saved = self._warm.get(warm_key) if warm_key is not None else None
        if saved is not None and warm_key is not None:
            self._warm.move_to_end(warm_key)
            self.warmup_hits += 1
            mj.mj_copyData(d, m, saved.data)
            turb, est, integ = saved.turb.copy(), saved.est.copy(), saved.integ.copy()
            sk_sq, saturated = list(saved.sk_sq), saved.saturated
            contacts, first_contact = set(saved.contacts), saved.first_contact
            k0 = n_warm
        for k in range(k0, total):
            if k == n_warm and warm_key is not None and saved is None:
                snap = mj.MjData(m)
                mj.mj_copyData(snap, m, d)
                self._warm[warm_key] = _WarmState(snap, turb.copy(), est.copy(), integ.copy(), list(sk_sq), saturated,
                                                  set(contacts), first_contact)
                while len(self._warm) > WARMUP_CACHE_SIZE:
                    self._warm.popitem(last=False)
            row = noise[k + 1]
            if k < n_warm:
                sp = start
                ramp = min(1.0, (k + 1) / n_ramp)
            else:
                sp = set_poses[min(k - n_warm, len(set_poses) - 1)]
                ramp = 1.0
                d.ctrl[self._servo_act] = arm_cmd[min(k - n_warm, len(arm_cmd) - 1)]
            # current: steady part plus OU turbulence in the horizontal plane
            turb = a_turb * turb + k_turb * row[:2]
            wind[0] = ramp * (steady[0] + turb[0])
            wind[1] = ramp * (steady[1] + turb[1])
            wind[2] = 0.0
            # the controller's pose estimate (OU error) and measured velocity
            est = a_est * est + k_est * row[2:8]
            mj.mju_quat2Mat(rot9, d.qpos[3:7])
            rot = rot9.reshape(3, 3)
            e_world = sp[:3, 3] - (d.qpos[:3] + est[:3])
            ex, ey, ez = est[3:].tolist()
            r_small[0, 1], r_small[0, 2], r_small[1, 0] = -ez, ey, ez
            r_small[1, 2], r_small[2, 0], r_small[2, 1] = -ex, -ey, ex
            r_est = rot @ r_small  # small-angle error
            e_pos = r_est.T @ e_world
            e_rot = _rotvec(r_est.T @ sp[:3, :3])
            # free joint: world-frame linear velocity, body-frame angular velocity
            qvel = d.qvel
            v_meas[:3] = rot.T @ qvel[:3]
            v_meas[3:] = qvel[3:6]
            v_meas += vel_sig * row[8:14]
            v_ref[:3] = r_est.T @ ((sp[:3, 3] - prev_set[:3, 3]) / dt_c)
            prev_set = sp
            err = np.concatenate([e_pos, e_rot])
            integ += err * dt_c
            wrench = kp * err + ki * integ + kd * (v_ref - v_meas)
            # buoyancy at each body's centre of buoyancy (world frame; xfrc acts at the body CoM)
            xm = d.xmat[b_ids].reshape(-1, 3, 3)
            lever = d.xpos[b_ids] + np.einsum("bij,bj->bi", xm, b_cob) - d.xipos[b_ids]
            xf = d.xfrc_applied
            xf[b_ids, 2] = b_f
            xf[b_ids, 3] = lever[:, 1] * b_f
            xf[b_ids, 4] = -lever[:, 0] * b_f
            # pseudo-inverse allocation, scaled down uniformly when a thruster saturates
            u = pinv @ wrench
            over = max(x / lim_hi if x > 0 else x / lim_lo for x in u.tolist())
            if over > 1.0:
                saturated += 1
                u = u / over
                integ -= err * dt_c  # anti-windup: no integration while saturated
            d.ctrl[self._thruster_act] = u if opts.station_keeping else 0.0
            if n_warm - n_skerr <= k < n_warm:
                sk_sq.append(float(e_world[0] ** 2 + e_world[1] ** 2))
            for _ in range(sub):
                mj.mj_step(m, d)
                if d.ncon:
                    hit = self._robot_scene_contacts(d)
                    if hit:
                        contacts |= hit
                        if first_contact is None:
                            first_contact = (k - n_warm) * dt_c
            if trace is not None:
                trace.append({"t": (k - n_warm) * dt_c, "pos": d.qpos[:3].copy(), "set": sp[:3, 3].copy(),
                              "quat": d.qpos[3:7].copy(), "thrust": d.ctrl[self._thruster_act].copy(),
                              "wind": wind.copy(), "err": err.copy()})
            if k >= n_warm:
                off = d.qpos[:3] - sp[:3, 3]
                max_off = max(max_off, math.sqrt(float(off @ off)))
            if contacts and opts.stop_at_contact:
                break
        tool_err = float(np.linalg.norm(d.xpos[self._tool_id] - planned_tool))
        contact = bool(contacts)
        final_off = d.qpos[:3] - sp[:3, 3]
        return MujocoOutcome(
            success=not contact and tool_err <= opts.goal_tolerance, contact=contact,
            contact_pairs=tuple(sorted(contacts)), first_contact_time=first_contact, tcp_error_m=tool_err,
            max_vehicle_offset_m=max_off, station_keeping_error_m=math.sqrt(float(np.mean(sk_sq))) if sk_sq else 0.0,
            saturation_fraction=saturated / max(1, total), duration_s=float(t[-1] - t[0]),
            final_vehicle_offset=(float(final_off[0]), float(final_off[1]), float(final_off[2])))

    def _robot_scene_contacts(self, d: Any) -> set[str]:
        out = set()
        for c in d.contact[: d.ncon]:
            g1, g2 = int(c.geom1), int(c.geom2)
            r1, r2 = self._robot_geom[g1], self._robot_geom[g2]
            if r1 != r2:
                robot, scene = (g1, g2) if r1 else (g2, g1)
                out.add(f"{self.geom_name(robot)}|{self.geom_name(scene)}")
        return out


def _inner_geoms(links: dict[str, _Link]) -> set[str]:
    """Names of the axis-aligned box geoms lying inside another box of the same link."""
    out = set()
    for link in links.values():
        boxes = [(n, np.array(s), t) for n, k, s, t in link.geoms if k == "box" and np.allclose(t[:3, :3], np.eye(3))]
        for n, s, t in boxes:
            for n2, s2, t2 in boxes:
                if n2 != n and np.all(np.abs(t[:3, 3] - t2[:3, 3]) + s <= s2 + 1e-9):
                    out.add(n)
    return out


def _small_rotation(v: np.ndarray) -> np.ndarray:
    """Rotation matrix of the rotation vector ``v`` (3,)."""
    ang = float(np.linalg.norm(v))
    if ang < 1e-12:
        return np.eye(3)
    a = v / ang
    k = np.array([[0, -a[2], a[1]], [a[2], 0, -a[0]], [-a[1], a[0], 0]])
    return np.eye(3) + math.sin(ang) * k + (1 - math.cos(ang)) * k @ k


def _rotvec(r: np.ndarray) -> np.ndarray:
    """Rotation vector (3,) of the rotation matrix ``r`` (per-element float arithmetic: it runs at
    every control step)."""
    (r00, r01, r02), (r10, r11, r12), (r20, r21, r22) = r.tolist()
    c = max(-1.0, min(1.0, (r00 + r11 + r22 - 1.0) / 2.0))
    ang = math.acos(c)
    w0, w1, w2 = r21 - r12, r02 - r20, r10 - r01
    if ang < 1e-9:
        return np.array([0.5 * w0, 0.5 * w1, 0.5 * w2])
    if ang < math.pi - 1e-6:
        f = ang / (2.0 * math.sin(ang))
        return np.array([f * w0, f * w1, f * w2])
    return ang * np.sqrt(np.maximum(np.diag(r) + 1, 0) / 2)
