"""Per-DOF costs of motion: seconds and joules per unit of joint travel, vehicle DOFs vs arm joints.

Moving a vehicle is slower and costs far more energy than moving an arm joint. For each planning
joint ``j`` with velocity limit ``v_j`` (URDF) and a power proxy ``P_j`` (W, drawn while it moves at
that limit):

* time per unit travel ``t_j = 1 / v_j`` (s per m or rad) — the time weights of the composite cost
  (its ``max_j |dq_j| / v_j`` term) are these, read from the URDF;
* energy per unit travel ``e_j = P_j / v_j`` (J per m or rad) — the composite cost's energy weights,
  normalized so the cheapest joint weighs 1, and the weights whole-body IK minimizes.

The power proxy (stated, not measured): a vehicle DOF is driven by four BlueROV2 Heavy T200
thrusters (four vectored horizontal ones for x, y and yaw, four vertical ones for heave) at about
100 W each for a sustained manoeuvre at manipulation speed (Blue Robotics' T200 performance charts
put ~100 W at 16 V at roughly 2 kgf; recalled public figure, unverified): 400 W. An arm joint is
an Alpha 5 actuator at its 400 mA current limit ([UVMS-sim] ros2_control ``max_effort``,
uvms-facts.md section 1b) on the arm's 24 V supply (recalled, unverified): about 10 W. On the
whole-body UVMS this charges a metre of vehicle travel (800 J) about 42 times a radian of shoulder
motion (19 J). A robot without vehicle joints gets the arm figure for every joint, so its weights
follow its velocity limits only.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from .errors import OptionsError
from .robot import RobotModel

#: Power proxy of one vehicle DOF (W): four T200 thrusters at ~100 W each (see the module text).
VEHICLE_DOF_POWER_W = 400.0
#: Power proxy of one arm joint (W): an Alpha 5 actuator at 400 mA on 24 V (see the module text).
ARM_JOINT_POWER_W = 10.0
#: Velocity (m/s or rad/s) assumed for a joint whose URDF gives no velocity limit.
DEFAULT_VELOCITY = 1.0


@dataclass(frozen=True)
class DofCosts:
    """Per-planning-joint costs of unit travel.

    Attributes:
        joint_names: the planning joints, in order.
        power_w: power proxy per joint (W).
        velocity: velocity limit per joint (m/s or rad/s).
        vehicle: True for the vehicle's joints.
    """

    joint_names: tuple[str, ...]
    power_w: np.ndarray
    velocity: np.ndarray
    vehicle: np.ndarray

    @property
    def time(self) -> np.ndarray:
        """Seconds per unit travel, ``1 / v_j``."""
        return 1.0 / self.velocity

    @property
    def energy(self) -> np.ndarray:
        """Joules per unit travel, ``P_j / v_j``."""
        return self.power_w / self.velocity

    def energy_weights(self) -> np.ndarray:
        """Energy per unit travel normalized so the cheapest joint weighs 1."""
        e = self.energy
        return e / float(e.min())


def dof_costs(
    robot: RobotModel,
    vehicle_joints: Sequence[str] = (),
    *,
    vehicle_power_w: float = VEHICLE_DOF_POWER_W,
    joint_power_w: float = ARM_JOINT_POWER_W,
) -> DofCosts:
    """The :class:`DofCosts` of ``robot``'s planning joints, ``vehicle_joints`` charged
    ``vehicle_power_w`` and the others ``joint_power_w``.

    Raises:
        OptionsError: a power is not a positive number, or a vehicle joint is not planned.
    """
    for name, value in (("vehicle_power_w", vehicle_power_w), ("joint_power_w", joint_power_w)):
        if not (math.isfinite(value) and value > 0):
            raise OptionsError(f"{name} must be a positive number of watts, got {value}")
    unknown = [j for j in vehicle_joints if j not in robot.joint_names]
    if unknown:
        raise OptionsError(f"vehicle joint(s) {unknown} are not planning joints {list(robot.joint_names)}")
    vehicle = np.array([n in vehicle_joints for n in robot.joint_names], dtype=bool)
    vel = np.asarray(robot.velocity_limits, dtype=float)
    vel = np.where(np.isfinite(vel) & (vel > 0), vel, DEFAULT_VELOCITY)
    power = np.where(vehicle, vehicle_power_w, joint_power_w).astype(float)
    return DofCosts(tuple(robot.joint_names), power, vel, vehicle)


__all__ = ["ARM_JOINT_POWER_W", "DEFAULT_VELOCITY", "VEHICLE_DOF_POWER_W", "DofCosts", "dof_costs"]
