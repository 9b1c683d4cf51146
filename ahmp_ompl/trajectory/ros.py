"""ROS 2 output of a trajectory: a ``trajectory_msgs/msg/JointTrajectory`` written to a ROS 2 bag
with the pure-Python ``rosbags`` package (optional: ``pip install 'ahmp_ompl[ros]'``), read back,
and the quintic interpolation a controller applies between its points.

The message is the dict of :meth:`Trajectory.to_joint_trajectory_dict` (the JSON file is the
same dict), so the bag and the JSON hold the same fields and values. The bag is one directory
(rosbag2 storage ``sqlite3``, metadata version :data:`BAG_VERSION`) with one message on
:data:`JOINT_TRAJECTORY_TOPIC`; ``ros2 bag play OUT`` sends it to a controller, ``ros2 bag info
OUT`` lists it.
"""

from __future__ import annotations

import importlib.util
import shutil
import tempfile
import time
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any, Literal

import numpy as np
from numpy.typing import ArrayLike

from ahmp_ompl.errors import InputError, TrajectoryError

from .model import NANOSECONDS, duration_seconds
from .options import FloatArray

#: The message type written to the bag.
JOINT_TRAJECTORY_TYPE = "trajectory_msgs/msg/JointTrajectory"
#: The topic the message is written on (the usual input of a joint trajectory controller is
#: ``/<controller>/joint_trajectory``: remap with ``ros2 bag play --remap``).
JOINT_TRAJECTORY_TOPIC = "/joint_trajectory"
#: rosbag2 metadata version written (8: ROS 2 Iron and later read it).
BAG_VERSION: Literal[8, 9] = 8
#: How to get the optional dependency.
INSTALL_HINT = "pip install 'ahmp_ompl[ros]' (or: pip install rosbags)"


def rosbags_available() -> bool:
    """Whether the optional ``rosbags`` package can be imported."""
    return importlib.util.find_spec("rosbags") is not None


def _typestore() -> Any:
    if not rosbags_available():
        raise InputError(f"writing a ROS 2 bag needs the rosbags package: {INSTALL_HINT}")
    from rosbags.typesys import Stores, get_typestore

    return get_typestore(Stores.ROS2_HUMBLE)


def _to_message(doc: Mapping[str, Any], store: Any) -> Any:
    """The rosbags message object of a JointTrajectory dict."""
    types = store.types
    time_cls = types["builtin_interfaces/msg/Time"]
    dur_cls = types["builtin_interfaces/msg/Duration"]
    header = types["std_msgs/msg/Header"](
        stamp=time_cls(sec=int(doc["header"]["stamp"]["sec"]), nanosec=int(doc["header"]["stamp"]["nanosec"])),
        frame_id=str(doc["header"]["frame_id"]),
    )
    point_cls = types["trajectory_msgs/msg/JointTrajectoryPoint"]
    points = [
        point_cls(
            positions=np.asarray(p["positions"], dtype=np.float64),
            velocities=np.asarray(p["velocities"], dtype=np.float64),
            accelerations=np.asarray(p["accelerations"], dtype=np.float64),
            effort=np.asarray(p.get("effort", []), dtype=np.float64),
            time_from_start=dur_cls(sec=int(p["time_from_start"]["sec"]), nanosec=int(p["time_from_start"]["nanosec"])),
        )
        for p in doc["points"]
    ]
    return types[JOINT_TRAJECTORY_TYPE](header=header, joint_names=list(doc["joint_names"]), points=points)


def _to_dict(msg: Any) -> dict[str, Any]:
    """A deserialized JointTrajectory as the dict of :meth:`Trajectory.to_joint_trajectory_dict`."""
    return {
        "header": {
            "stamp": {"sec": int(msg.header.stamp.sec), "nanosec": int(msg.header.stamp.nanosec)},
            "frame_id": str(msg.header.frame_id),
        },
        "joint_names": list(msg.joint_names),
        "points": [
            {
                "positions": p.positions.tolist(),
                "velocities": p.velocities.tolist(),
                "accelerations": p.accelerations.tolist(),
                "effort": p.effort.tolist(),
                "time_from_start": {"sec": int(p.time_from_start.sec), "nanosec": int(p.time_from_start.nanosec)},
            }
            for p in msg.points
        ],
    }


def write_rosbag(
    path: str | Path, message: Mapping[str, Any], *, topic: str = JOINT_TRAJECTORY_TOPIC,
    timestamp_ns: int | None = None,
) -> Path:
    """Write one JointTrajectory (a dict as :meth:`Trajectory.to_joint_trajectory_dict` makes it)
    to a new ROS 2 bag directory ``path``; returns it.

    The bag is written in a temporary directory next to ``path`` and renamed at the end, so a
    failure leaves nothing. ``timestamp_ns`` is the bag's receive time of the message (default:
    now).

    Raises:
        InputError: ``rosbags`` is not installed, or ``path`` exists.
    """
    store = _typestore()
    from rosbags.rosbag2 import Writer

    out = Path(path).expanduser()
    if out.exists():
        raise InputError(f"{out} exists; a ROS 2 bag is a new directory (remove it or choose another name)")
    stamp = time.time_ns() if timestamp_ns is None else int(timestamp_ns)
    data = store.serialize_cdr(_to_message(message, store), JOINT_TRAJECTORY_TYPE)
    tmp_root = Path(tempfile.mkdtemp(prefix=f".{out.name}.", dir=out.absolute().parent))
    try:
        tmp = tmp_root / out.name
        with Writer(tmp, version=BAG_VERSION) as writer:
            conn = writer.add_connection(topic, JOINT_TRAJECTORY_TYPE, typestore=store)
            writer.write(conn, stamp, data)
        tmp.rename(out)
    finally:
        shutil.rmtree(tmp_root, ignore_errors=True)
    return out


def read_rosbag(path: str | Path, *, topic: str = JOINT_TRAJECTORY_TOPIC) -> list[dict[str, Any]]:
    """The JointTrajectory messages on ``topic`` of a ROS 2 bag directory, as dicts.

    Raises:
        InputError: ``rosbags`` is not installed or the bag cannot be read.
        TrajectoryError: the bag has no such topic.
    """
    store = _typestore()
    from rosbags.rosbag2 import Reader

    try:
        with Reader(Path(path)) as reader:
            conns = [c for c in reader.connections if c.topic == topic]
            if not conns:
                topics = sorted({c.topic for c in reader.connections})
                raise TrajectoryError(f"bag {path} has no topic {topic!r}; topics: {', '.join(topics) or 'none'}")
            return [
                _to_dict(store.deserialize_cdr(raw, conn.msgtype))
                for conn, _, raw in reader.messages(connections=conns)
            ]
    except TrajectoryError:
        raise
    except Exception as exc:  # rosbags raises its own types for missing or damaged bags
        raise InputError(f"cannot read ROS 2 bag {path}: {exc}") from exc


def message_arrays(doc: Mapping[str, Any]) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray]:
    """(times, positions, velocities, accelerations) of a JointTrajectory dict, times in s."""
    pts: Sequence[Mapping[str, Any]] = doc["points"]
    times = np.array([duration_seconds(p["time_from_start"]) for p in pts], dtype=float)
    pos = np.array([p["positions"] for p in pts], dtype=float)
    vel = np.array([p["velocities"] for p in pts], dtype=float)
    acc = np.array([p["accelerations"] for p in pts], dtype=float)
    return times, pos, vel, acc


def quintic_interpolation(doc: Mapping[str, Any], times: ArrayLike) -> FloatArray:
    """Positions (T, dof) at ``times`` of the quintic spline through a JointTrajectory's points
    (matching position, velocity and acceleration at each point), as a controller interpolates.

    Times outside the points are clamped to the first or the last point.
    """
    t_pts, pos, vel, acc = message_arrays(doc)
    ts = np.clip(np.asarray(times, dtype=float).ravel(), t_pts[0], t_pts[-1])
    k = np.clip(np.searchsorted(t_pts, ts, side="right") - 1, 0, len(t_pts) - 2)
    h = (t_pts[k + 1] - t_pts[k])[:, None]
    s = ((ts - t_pts[k])[:, None] / np.where(h > 0, h, 1.0))
    p0, v0, a0 = pos[k], vel[k] * h, acc[k] * h * h
    p1, v1, a1 = pos[k + 1], vel[k + 1] * h, acc[k + 1] * h * h
    # Quintic Hermite basis on s in [0, 1] (derivatives scaled by the interval length h).
    s2, s3 = s * s, s * s * s
    s4, s5 = s3 * s, s3 * s2
    h0 = 1 - 10 * s3 + 15 * s4 - 6 * s5
    h1 = s - 6 * s3 + 8 * s4 - 3 * s5
    h2 = 0.5 * (s2 - 3 * s3 + 3 * s4 - s5)
    h3 = 10 * s3 - 15 * s4 + 6 * s5
    h4 = -4 * s3 + 7 * s4 - 3 * s5
    h5 = 0.5 * (s3 - 2 * s4 + s5)
    return np.asarray(h0 * p0 + h1 * v0 + h2 * a0 + h3 * p1 + h4 * v1 + h5 * a1)


__all__ = [
    "BAG_VERSION",
    "INSTALL_HINT",
    "JOINT_TRAJECTORY_TOPIC",
    "JOINT_TRAJECTORY_TYPE",
    "NANOSECONDS",
    "message_arrays",
    "quintic_interpolation",
    "read_rosbag",
    "rosbags_available",
    "write_rosbag",
]
