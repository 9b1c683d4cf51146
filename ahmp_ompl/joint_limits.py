"""Per-joint acceleration and jerk limits from a MoveIt-style ``joint_limits.yaml`` next to a URDF.

URDF carries velocity limits only. A robot may ship ``<urdf stem>_joint_limits.yaml`` (MoveIt's
format: ``joint_limits: {joint: {has_acceleration_limits: true, max_acceleration: A,
has_jerk_limits: true, max_jerk: J}}``); the whole-body UVMS does, so its vehicle DOFs get the
vehicle's (much lower) limits in the Ruckig trajectory step. Joints the file does not list (or a
robot without the file) get limits derived from their URDF velocity limit
(:func:`ahmp_ompl.cli.trajectory.trajectory_limits`).
"""

from __future__ import annotations

import math
from pathlib import Path

import yaml

from .errors import InputError
from .robot import RobotModel

#: File name suffix of the limits file next to ``<stem>.urdf``.
LIMITS_SUFFIX = "_joint_limits.yaml"


def joint_limits_file(urdf_path: Path) -> Path | None:
    """``<urdf stem>_joint_limits.yaml`` next to the URDF, or ``None`` when there is none."""
    cand = urdf_path.with_name(urdf_path.stem + LIMITS_SUFFIX)
    return cand if cand.is_file() else None


def read_joint_limits(path: Path) -> dict[str, dict[str, float]]:
    """``{joint: {"max_acceleration": A, "max_jerk": J}}`` (only the limits the file enables).

    Raises:
        InputError: the file is not YAML of that shape, or a limit is not a positive number.
    """
    try:
        doc = yaml.safe_load(path.read_text(encoding="utf-8"))
    except (OSError, yaml.YAMLError, UnicodeDecodeError) as exc:
        raise InputError(f"cannot read joint limits {path}: {exc}") from exc
    table = doc.get("joint_limits") if isinstance(doc, dict) else None
    if not isinstance(table, dict):
        raise InputError(f"joint limits {path}: expected a mapping 'joint_limits: {{joint: {{...}}}}'")
    out: dict[str, dict[str, float]] = {}
    for joint, entry in table.items():
        if not isinstance(entry, dict):
            raise InputError(f"joint limits {path}: entry of {joint!r} is not a mapping")
        limits: dict[str, float] = {}
        for key, flag in (("max_acceleration", "has_acceleration_limits"), ("max_jerk", "has_jerk_limits")):
            if not entry.get(flag, False):
                continue
            value = entry.get(key)
            if isinstance(value, bool) or not isinstance(value, int | float) or not (math.isfinite(value) and value > 0):
                raise InputError(f"joint limits {path}: {joint}.{key} must be a positive number, got {value!r}")
            limits[key] = float(value)
        out[str(joint)] = limits
    return out


def robot_limits(
    robot: RobotModel, default_acceleration: float, default_jerk: float
) -> tuple[tuple[float, ...], tuple[float, ...]] | None:
    """Per-planning-joint ``(max_acceleration, max_jerk)`` from the robot's limits file, the
    defaults for joints it does not list; ``None`` without a file."""
    path = joint_limits_file(robot.urdf_path)
    if path is None:
        return None
    table = read_joint_limits(path)
    acc = tuple(table.get(n, {}).get("max_acceleration", default_acceleration) for n in robot.joint_names)
    jerk = tuple(table.get(n, {}).get("max_jerk", default_jerk) for n in robot.joint_names)
    return acc, jerk


__all__ = ["LIMITS_SUFFIX", "joint_limits_file", "read_joint_limits", "robot_limits"]
