"""Planning-joint names of the robots the tests load (the shipped UVMS, example-robot-data's
UR5), in model order: what the tests expect, so they are written out, not read from a model."""

from __future__ import annotations

UVMS_JOINTS = ("heave", "axis_e", "axis_d", "axis_c", "axis_b")
UR5_JOINTS = (
    "shoulder_pan_joint",
    "shoulder_lift_joint",
    "elbow_joint",
    "wrist_1_joint",
    "wrist_2_joint",
    "wrist_3_joint",
)
