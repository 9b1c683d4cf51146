"""Ruckig time parameterization of joint-space paths, its verification, plots and ROS export.

The package's modules, bottom first: :mod:`.options` (options, named constants, limit checks),
:mod:`.paths` (simplification, shortcuts), :mod:`.model` (:class:`Trajectory`), :mod:`.segments`
(Ruckig wrapping), :mod:`.blends` (corner blends), :mod:`.parameterize` (:func:`time_parameterize`, with the modes explained),
:mod:`.verify` (1 kHz check), :mod:`.plot` (figures people read) and :mod:`.ros`
(``trajectory_msgs/msg/JointTrajectory`` as a dict, a JSON file and a ROS 2 bag).
"""

from __future__ import annotations

from .blends import CornerReport
from .model import Trajectory, TrajectorySegment, concatenate_trajectories
from .options import TrajectoryOptions
from .parameterize import time_parameterize
from .paths import shortcut_path, simplify_path
from .plot import PlotMarkers, plot_trajectories, trajectory_figure
from .ros import (
    JOINT_TRAJECTORY_TOPIC,
    JOINT_TRAJECTORY_TYPE,
    message_arrays,
    quintic_interpolation,
    read_rosbag,
    rosbags_available,
    write_rosbag,
)
from .verify import VerificationReport, verify_trajectory

__all__ = [
    "JOINT_TRAJECTORY_TOPIC",
    "JOINT_TRAJECTORY_TYPE",
    "CornerReport",
    "PlotMarkers",
    "Trajectory",
    "TrajectoryOptions",
    "TrajectorySegment",
    "VerificationReport",
    "concatenate_trajectories",
    "message_arrays",
    "plot_trajectories",
    "quintic_interpolation",
    "read_rosbag",
    "rosbags_available",
    "shortcut_path",
    "simplify_path",
    "time_parameterize",
    "trajectory_figure",
    "verify_trajectory",
    "write_rosbag",
]
