"""The bridge's message conversions: the only place it reads message fields."""

from __future__ import annotations

from typing import Any

from nav_msgs.msg import Odometry, Path
import numpy as np
from numpy.typing import NDArray
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray

Vec = NDArray[np.float64]


def time_ns(stamp: Any) -> int:
    """Integer nanoseconds of a builtin_interfaces/Time."""
    return int(stamp.sec) * 1_000_000_000 + int(stamp.nanosec)


def odometry(msg: Odometry) -> tuple[int, Vec, Vec, str, str]:
    """Return (stamp [ns], centre (x, y, z) [m], orientation (w, x, y, z), frame, child frame)."""
    p, o = msg.pose.pose.position, msg.pose.pose.orientation
    return (time_ns(msg.header.stamp), np.array([p.x, p.y, p.z]),
            np.array([o.w, o.x, o.y, o.z]), msg.header.frame_id, msg.child_frame_id)


def planned_path(msg: Path) -> tuple[Vec, Vec | None, str]:
    """Return positions (n, 2) [m], the poses' times [s] (None if they share one stamp), frame."""
    xy = np.array([(p.pose.position.x, p.pose.position.y) for p in msg.poses],
                  dtype=float).reshape(-1, 2)
    times = np.array([time_ns(p.header.stamp) * 1e-9 for p in msg.poses], dtype=float)
    timed = len(times) > 1 and bool(np.all(np.diff(times) > 0))
    return xy, times if timed else None, msg.header.frame_id


def joint_speeds(msg: JointState) -> Vec:
    """Joint velocities [rad/s]."""
    return np.asarray(msg.velocity, dtype=float)


def command_values(msg: Float64MultiArray) -> Vec:
    """Return the values of a forward command (ros2_control convention)."""
    return np.asarray(msg.data, dtype=float)
