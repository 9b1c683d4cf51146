"""The disturbance simulator: a floating base pushed around by the current, plus arm tracking error.

It closes AHMP's learning loop without a vehicle (shared/DESIGN.md, "The Bayesian network"): the
benchmarks and the tests execute Ruckig trajectories here and feed the outcomes to the Bayesian
network of :mod:`ahmp_ompl.belief`.

**What is simulated.** A BlueROV2 Heavy holding station in a current does not stay where it was
told: its station-keeping controller fights the drag and the vehicle wanders around the set point.
The planner plans heave and four arm joints only, but the whole vehicle moves, so the simulator
displaces the **floating base** by an error pose ``(x, y, z, yaw)`` in the robot root frame and
checks the displaced robot against the scene (exact geometry). Each base axis is an
Ornstein-Uhlenbeck (first-order Gauss-Markov) process, the standard model of a closed-loop
station-keeping error: mean zero, time constant ``tau_a`` (the loop's correlation time) and a
stationary standard deviation

    sigma_a = (still_a + gain_a * c^2) * (1 + vis_a * (1 - v)) + skerr_a * k

(``c`` current speed, m/s; ``v`` visibility in [0, 1]; ``k`` the station-keeping-error reading,
m). Drag grows with ``c^2``; visual station keeping degrades in turbid water; a high reading means
the vehicle is already moving more than the current alone explains (waves, tether, thruster
saturation). The arm's planned joints get a faster OU tracking error on top (the vehicle DOFs among
the planned joints, such as heave, get none: their error *is* the base error). The base error
starts from its stationary distribution (the vehicle was already holding station when the motion
began); the arm error starts at zero (the arm starts where it is).

An execution **fails** when a checked sample of the displaced robot touches the scene or itself, or
when the tool ends farther than the goal tolerance from where the plan puts it (base error at the
last sample, arm error after settling).

**Why these numbers (BlueROV2 Heavy, shared/reference/uvms-facts.md).** The vehicle is 0.457 x
0.575 x 0.254 m and about 11-13.5 kg. In still water it holds station to a few centimetres (depth
to about a centimetre on its pressure sensor, heading to about half a degree on its IMU). Its
frontal area is about 0.575 x 0.254 = 0.15 m^2; at c = 0.6 m/s the drag 1/2 rho C_d A c^2 with
C_d ~ 1 is about 27 N, a large part of what its four vectored T200s deliver sideways, so the
error grows steeply: with the defaults the horizontal RMS error sqrt(sigma_x^2 + sigma_y^2) is
0.02 m at 0.1 m/s, 0.09 m at 0.5 m/s, 0.12 m at 0.6 m/s and 0.30 m at 1 m/s — the "few cm in still
water, 0.1-0.3 m in 0.5-1 m/s currents" a BlueROV2 Heavy shows. See :class:`DisturbanceOptions`
for every constant.

Randomness comes only from a numpy generator. For each execution the simulator draws ONE array of
standard normals of shape (T, 4 + arm DOF) row by row in time, plus the initial base error, so two
trajectories executed from equally seeded generators see the same disturbance over their common
duration (common random numbers: a paired comparison of planners measures their paths, not their
luck).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from scipy.signal import lfilter

from ..belief import Observation
from ..errors import InputError, OptionsError

__all__ = [
    "BASE_AXES",
    "DisturbanceOptions",
    "DisturbanceSimulator",
    "ExecutionOutcome",
    "RobotUnderTest",
    "base_transform",
]

#: The base error axes, in the order of every per-axis option: root-frame x, y, z (m), yaw (rad).
BASE_AXES = ("x", "y", "z", "yaw")
_NB = len(BASE_AXES)
#: Relative tolerance within which sample times count as uniform (the fast OU filter path).
_UNIFORM_DT_RTOL = 1e-6

Axes4 = tuple[float, float, float, float]


def _real(name: str, value: object, error: type[Exception] = InputError) -> float:
    """Convert a real number (not a bool, not NaN) to float, or raise ``error`` naming it."""
    if isinstance(value, bool | np.bool_) or not isinstance(value, int | float | np.integer | np.floating):
        raise error(f"{name} must be a real number, got {value!r}")
    out = float(value)
    if math.isnan(out):
        raise error(f"{name} must not be NaN")
    return out


def _nonneg(name: str, value: object, *, positive: bool = False) -> float:
    v = _real(name, value, OptionsError)
    if not math.isfinite(v) or v < 0.0 or (positive and v == 0.0):
        raise OptionsError(f"DisturbanceOptions.{name} must be finite and {'> 0' if positive else '>= 0'}, got {value!r}")
    return v


def _axes(name: str, value: object, *, positive: bool = False) -> Axes4:
    if not isinstance(value, tuple | list) or len(value) != _NB:
        raise OptionsError(f"DisturbanceOptions.{name} needs one value per base axis {BASE_AXES}, got {value!r}")
    out = tuple(_nonneg(f"{name}[{a}]", v, positive=positive) for a, v in zip(BASE_AXES, value, strict=True))
    return out  # type: ignore[return-value]


@dataclass(frozen=True)
class DisturbanceOptions:
    """The disturbance model of :class:`DisturbanceSimulator` (module docstring for the formula).

    Per-axis values are ``(x, y, z, yaw)`` in the robot root frame (m, m, m, rad).

    Attributes:
        base_still_sigma: stationary std of the station-keeping error in still water. x, y
            0.015 m: a BlueROV2 Heavy holds station to a few cm; z 0.01 m: depth hold on the
            pressure sensor; yaw 0.01 rad: heading hold on the IMU (about 0.6 degrees).
        base_current_gain: std added per (m/s)^2 of current (drag ~ c^2). x, y 0.20: horizontal
            RMS 0.09 m at 0.5 m/s and 0.30 m at 1 m/s (the observed 0.1-0.3 m); z 0.08: the
            current is mostly horizontal, the vertical thrusters only fight its coupling; yaw
            0.15: asymmetric drag on the arm and the tether turns the vehicle by ~3 degrees at
            0.6 m/s.
        base_visibility_gain: relative std increase at zero visibility. x, y, yaw 1.0: visual
            station keeping loses its features in turbid water and the error doubles; z 0: depth
            comes from the pressure sensor, which does not see.
        base_skerr_gain: std added per metre of the station-keeping-error reading (m per m; rad
            per m on yaw). x, y 0.5 (a 0.1 m reading adds 0.05 m per axis: half the measured
            excess shows on each horizontal axis); z 0.25; yaw 0.
        base_time_constant: OU time constant tau per axis, s (> 0). 2 s horizontally and in yaw
            (a position-hold loop of ~0.5 rad/s bandwidth), 1 s in depth (a stiffer loop).
        arm_still_sigma: arm-joint tracking error std in still water, rad (Alpha 5 joint
            servos: a few milliradians).
        arm_current_gain: arm-joint std added per (m/s)^2 of current, rad (drag on the
            0.04 m links loads the joints: 0.007 rad at 0.6 m/s).
        arm_time_constant: OU time constant of the arm tracking error, s (> 0): servo bandwidth.
        arm_settle_factor: in [0, 1]; the arm error at the goal is the last sample's times this
            factor (the joint servos settle once the motion stops; the base keeps wandering).
        collision_stride: check every ``collision_stride``-th executed sample (the last one
            always). At the default 50 Hz sampling, 2 checks every 40 ms: the tool moves at most
            ~8 mm (0.5 rad/s at 0.4 m) and the base error ~1 mm between checks.
    """

    base_still_sigma: Axes4 = (0.015, 0.015, 0.01, 0.01)
    base_current_gain: Axes4 = (0.20, 0.20, 0.08, 0.15)
    base_visibility_gain: Axes4 = (1.0, 1.0, 0.0, 1.0)
    base_skerr_gain: Axes4 = (0.5, 0.5, 0.25, 0.0)
    base_time_constant: Axes4 = (2.0, 2.0, 1.0, 2.0)
    arm_still_sigma: float = 0.003
    arm_current_gain: float = 0.02
    arm_time_constant: float = 0.3
    arm_settle_factor: float = 0.2
    collision_stride: int = 2

    def __post_init__(self) -> None:
        for name in ("base_still_sigma", "base_current_gain", "base_visibility_gain", "base_skerr_gain"):
            object.__setattr__(self, name, _axes(name, getattr(self, name)))
        object.__setattr__(self, "base_time_constant", _axes("base_time_constant", self.base_time_constant,
                                                             positive=True))
        for name in ("arm_still_sigma", "arm_current_gain"):
            object.__setattr__(self, name, _nonneg(name, getattr(self, name)))
        object.__setattr__(self, "arm_time_constant", _nonneg("arm_time_constant", self.arm_time_constant,
                                                              positive=True))
        settle = _nonneg("arm_settle_factor", self.arm_settle_factor)
        if settle > 1.0:
            raise OptionsError(f"DisturbanceOptions.arm_settle_factor must be in [0, 1], got {settle!r}")
        object.__setattr__(self, "arm_settle_factor", settle)
        stride = self.collision_stride
        if isinstance(stride, bool) or not isinstance(stride, int) or stride < 1:
            raise OptionsError(f"DisturbanceOptions.collision_stride must be an integer >= 1, got {stride!r}")

    def base_sigma(self, observation: Observation) -> np.ndarray:
        """Stationary std of the base error per axis (x, y, z, yaw), shape (4,), m and rad."""
        c, v, k = observation.current_speed, observation.visibility, observation.station_keeping_error
        still, gain = np.array(self.base_still_sigma), np.array(self.base_current_gain)
        vis, sk = np.array(self.base_visibility_gain), np.array(self.base_skerr_gain)
        return (still + gain * c * c) * (1.0 + vis * (1.0 - v)) + sk * k

    def arm_sigma(self, observation: Observation) -> float:
        """Stationary std of each arm joint's tracking error, rad."""
        return self.arm_still_sigma + self.arm_current_gain * observation.current_speed**2

    def horizontal_rms(self, observation: Observation) -> float:
        """RMS horizontal station-keeping error sqrt(sigma_x^2 + sigma_y^2), m."""
        s = self.base_sigma(observation)
        return float(math.hypot(s[0], s[1]))


def base_transform(error: np.ndarray) -> np.ndarray:
    """Homogeneous 4x4 transform of a base error ``(x, y, z, yaw)``: translate, then yaw about the
    root frame's z axis (on the shipped UVMS the vehicle's vertical axis: its heave joint lies on it)."""
    x, y, z, yaw = (float(e) for e in error)
    c, s = math.cos(yaw), math.sin(yaw)
    return np.array([[c, -s, 0.0, x], [s, c, 0.0, y], [0.0, 0.0, 1.0, z], [0.0, 0.0, 0.0, 1.0]])


@dataclass(frozen=True)
class RobotUnderTest:
    """What the simulator needs of the robot and the scene.

    Attributes:
        collides: ``collides(q, base)`` is True when planning configuration ``q`` (d,) with the
            robot root displaced by the 4x4 transform ``base`` touches the scene or itself.
        tool_position: position (3,) of the tool in the root frame at ``q`` (undisplaced base).
        arm_mask: (d,) bools, True for the arm joints that get a tracking error; the others are
            vehicle DOFs (heave) whose error is the base error.
    """

    collides: Callable[[np.ndarray, np.ndarray], bool]
    tool_position: Callable[[np.ndarray], np.ndarray]
    arm_mask: np.ndarray


@dataclass(frozen=True)
class ExecutionOutcome:
    """Result of one simulated execution.

    Attributes:
        success: no checked sample in collision and ``final_error <= goal_tolerance``.
        collided: a checked sample of the displaced robot touched the scene (execution stops there).
        first_collision_time: time of that sample, s, or None.
        final_error: distance (m) of the tool from its planned goal position at the end (after a
            collision: at the stopped sample, from the planned position at that time).
        max_base_offset: largest translation of the base error over the executed samples, m.
        max_tracking_error: largest norm of the arm tracking error over the executed samples, rad.
    """

    success: bool
    collided: bool
    first_collision_time: float | None
    final_error: float
    max_base_offset: float
    max_tracking_error: float


def _ou(noise: np.ndarray, decay: np.ndarray, sigma: np.ndarray, start: np.ndarray) -> np.ndarray:
    """OU samples (T, n) from standard normals ``noise`` (T - 1, n): exact transitions
    ``e' = a e + sigma sqrt(1 - a^2) xi`` with ``a = decay`` (T - 1, n) per step and axis."""
    num = noise.shape[0] + 1
    out = np.empty((num, noise.shape[1]))
    out[0] = start
    if num == 1:
        return out
    kicks = noise * np.sqrt(1.0 - decay**2) * sigma
    if np.allclose(decay, decay[0], rtol=_UNIFORM_DT_RTOL, atol=0.0):
        for j in range(noise.shape[1]):  # a linear recursion: one IIR filter per axis
            a = float(decay[0, j])
            y, _ = lfilter([1.0], [1.0, -a], kicks[:, j], zi=[a * start[j]])
            out[1:, j] = y
        return out
    for i in range(num - 1):
        out[i + 1] = decay[i] * out[i] + kicks[i]
    return out


class DisturbanceSimulator:
    """Execute sampled trajectories with a wandering floating base and arm tracking error.

    Args:
        options: the disturbance model (default :class:`DisturbanceOptions`).
        rng: the generator every execution draws from unless it is given its own.
    """

    def __init__(
        self,
        options: DisturbanceOptions | None = None,
        rng: np.random.Generator | int | None = None,
    ) -> None:
        self._options = options if options is not None else DisturbanceOptions()
        self._rng = np.random.default_rng(rng)

    @property
    def options(self) -> DisturbanceOptions:
        """The disturbance model."""
        return self._options

    def errors(
        self, times: np.ndarray, arm_dof: int, observation: Observation, rng: np.random.Generator | None = None
    ) -> tuple[np.ndarray, np.ndarray]:
        """Draw one execution's errors at ``times`` (T,): base (T, 4) and arm (T, arm_dof)."""
        t = np.asarray(times, dtype=float)
        gen = rng if rng is not None else self._rng
        opts = self._options
        sig_b = opts.base_sigma(observation)
        start = gen.standard_normal(_NB) * sig_b
        noise = gen.standard_normal((t.size - 1, _NB + arm_dof))
        dt = np.diff(t)[:, None]
        base = _ou(noise[:, :_NB], np.exp(-dt / np.array(opts.base_time_constant)), sig_b, start)
        sig_a = np.full(arm_dof, opts.arm_sigma(observation))
        arm = _ou(noise[:, _NB:], np.repeat(np.exp(-dt / opts.arm_time_constant), arm_dof, axis=1), sig_a,
                  np.zeros(arm_dof))
        return base, arm

    def execute(
        self,
        times: np.ndarray,
        positions: np.ndarray,
        observation: Observation,
        robot: RobotUnderTest,
        goal_tolerance: float,
        *,
        rng: np.random.Generator | None = None,
    ) -> ExecutionOutcome:
        """Execute ``positions`` (T, d) sampled at ``times`` (T,) s under ``observation``.

        ``goal_tolerance`` (m, > 0) bounds the tool's final distance from its planned position.
        ``rng`` (default: the simulator's generator) supplies this execution's noise.
        """
        t, q = _check_trajectory(times, positions)
        tol = _real("goal_tolerance", goal_tolerance)
        if not (math.isfinite(tol) and tol > 0.0):
            raise InputError(f"goal_tolerance must be finite and > 0 m, got {tol!r}")
        mask = np.asarray(robot.arm_mask, dtype=bool)
        if mask.shape != (q.shape[1],):
            raise InputError(f"arm_mask has shape {mask.shape}, the trajectory {q.shape[1]} DOF")
        opts = self._options
        base, arm = self.errors(t, int(mask.sum()), observation, rng)
        executed = q.copy()
        executed[:, mask] += arm
        num = len(t)
        checked = list(range(0, num, opts.collision_stride))
        if checked[-1] != num - 1:
            checked.append(num - 1)
        offsets = np.linalg.norm(base[:, :3], axis=1)
        track = np.linalg.norm(arm, axis=1) if arm.shape[1] else np.zeros(num)
        for i in checked:
            pose = base_transform(base[i])
            if robot.collides(executed[i], pose):
                tool = pose[:3, :3] @ robot.tool_position(executed[i]) + pose[:3, 3]
                return ExecutionOutcome(
                    success=False, collided=True, first_collision_time=float(t[i]),
                    final_error=float(np.linalg.norm(tool - robot.tool_position(q[i]))),
                    max_base_offset=float(offsets[: i + 1].max()), max_tracking_error=float(track[: i + 1].max()),
                )
        settled = q[-1].copy()
        settled[mask] += opts.arm_settle_factor * arm[-1]
        pose = base_transform(base[-1])
        tool = pose[:3, :3] @ robot.tool_position(settled) + pose[:3, 3]
        final_error = float(np.linalg.norm(tool - robot.tool_position(q[-1])))
        return ExecutionOutcome(
            success=final_error <= tol, collided=False, first_collision_time=None, final_error=final_error,
            max_base_offset=float(offsets.max()), max_tracking_error=float(track.max()),
        )


def _check_trajectory(times: np.ndarray, positions: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    try:
        t = np.asarray(times, dtype=float)
        q = np.asarray(positions, dtype=float)
    except (TypeError, ValueError):
        raise InputError("times and positions must be numeric arrays") from None
    if t.ndim != 1 or t.size < 1:
        raise InputError(f"times must have shape (T,) with T >= 1, got {t.shape}")
    if q.ndim != 2 or q.shape[0] != t.size or q.shape[1] < 1:
        raise InputError(f"positions must have shape ({t.size}, dof), got {q.shape}")
    if not (np.all(np.isfinite(t)) and np.all(np.isfinite(q))):
        raise InputError("times and positions must be finite")
    if np.any(np.diff(t) <= 0.0):
        raise InputError("times must be strictly increasing")
    return t, q
