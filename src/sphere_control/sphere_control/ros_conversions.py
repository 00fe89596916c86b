"""The planner's message conversions: the only place its message fields are read or written."""

from __future__ import annotations

from typing import Sequence

import numpy as np
from numpy.typing import NDArray

from builtin_interfaces.msg import Duration
from geometry_msgs.msg import Point, PoseStamped
from nav_msgs.msg import Odometry, Path
from std_msgs.msg import Float64MultiArray
from trajectory_msgs.msg import JointTrajectory, JointTrajectoryPoint
from visualization_msgs.msg import Marker, MarkerArray

from sphere_common.errors import PlanningError
from sphere_common.rotations import quat_to_matrix
from sphere_control.maneuver import PlanTable

Vec = NDArray[np.float64]


def path_points(msg: Path, frame: str, max_points: int) -> tuple[Vec, Vec | None]:
    """Waypoints (n, 2) and the last pose's quaternion (w, x, y, z) of a nav_msgs/Path.

    :raises PlanningError: on a wrong frame or too many poses (validity of the points is checked
        by the planner).
    """
    if msg.header.frame_id and msg.header.frame_id != frame:
        raise PlanningError(f'goal path is in frame {msg.header.frame_id!r}, but the odometry '
                            f'frame is {frame!r} (no tf here): publish it in {frame!r}')
    n = len(msg.poses)
    if n > max_points:
        raise PlanningError(f'goal path has {n} poses, more than max_waypoints = {max_points}')
    pts = np.array([(p.pose.position.x, p.pose.position.y) for p in msg.poses],
                   dtype=float).reshape(-1, 2)
    if n == 0:
        return pts, None
    o = msg.poses[-1].pose.orientation
    return pts, np.array([o.w, o.x, o.y, o.z], dtype=float)


def odom_state(msg: Odometry) -> tuple[Vec, Vec, float]:
    """(x, y), quaternion (w, x, y, z) and motion |v| + R-free |omega| of an odometry message,
    less what its twist covariance explains (4 sigma per component), so that a ball at rest
    with noisy odometry counts as at rest."""
    p, o = msg.pose.pose.position, msg.pose.pose.orientation
    v, w = msg.twist.twist.linear, msg.twist.twist.angular
    motion = float(np.linalg.norm([v.x, v.y, v.z])) + float(np.linalg.norm([w.x, w.y, w.z]))
    cov = np.asarray(msg.twist.covariance, dtype=float)
    if cov.size == 36 and np.all(np.isfinite(cov)):
        sigma = np.sqrt(np.clip(np.diag(cov.reshape(6, 6)), 0.0, None))
        motion = max(0.0, motion - 4.0 * np.sqrt(3.0) * (sigma[:3].max() + sigma[3:].max()))
    return np.array([p.x, p.y]), np.array([o.w, o.x, o.y, o.z]), motion


def rotor_speeds(msg, joints: Sequence[str]) -> Vec | None:
    """Rotor speeds of a sensor_msgs/JointState in the order of ``joints`` (None when the
    message lacks one of them or a speed is not finite)."""
    try:
        index = [list(msg.name).index(j) for j in joints]
        speeds = np.array([msg.velocity[k] for k in index], dtype=float)
    except (ValueError, IndexError):
        return None
    return speeds if np.all(np.isfinite(speeds)) else None


def stamp_seconds(stamp) -> float:
    """A builtin_interfaces/Time as seconds."""
    return stamp.sec + 1e-9 * stamp.nanosec


def measurement(msg: Odometry, rotor_speed: Vec, now: float):
    """The closed loop's measurement from odometry (twist.angular is Omega in body axes)."""
    from sphere_control.feedback import Measurement
    xy, q, _ = odom_state(msg)
    w = msg.twist.twist.angular
    stamp = stamp_seconds(msg.header.stamp)
    t = stamp if stamp > 0 else now
    return Measurement(t, xy, q / np.linalg.norm(q), np.array([w.x, w.y, w.z]),
                       np.asarray(rotor_speed, dtype=float))


def float_array(values: Sequence[float]) -> Float64MultiArray:
    """A forward command; the caller guarantees finite values within limits."""
    return Float64MultiArray(data=[float(v) for v in values])


def _duration(t: float) -> Duration:
    sec = int(np.floor(t))
    return Duration(sec=sec, nanosec=min(999999999, int(round((t - sec) * 1e9))))


def joint_trajectory(table: PlanTable, joints: Sequence[str], rotor_inertia: float,
                     axes: Vec, angles0: Vec | None = None) -> JointTrajectory:
    """The whole timed plan: rotor angle, speed and acceleration per point.

    Angles are integrated from the speeds by the trapezoidal rule (starting at ``angles0``);
    accelerations are N^-T K' / i.
    """
    msg = JointTrajectory()
    msg.joint_names = list(joints)
    acc = np.linalg.solve(axes.T, table.dmomentum.T).T / rotor_inertia
    w = table.rotor_speed
    angles = np.zeros_like(w) if angles0 is None else np.array(angles0, float)[None] + 0 * w
    if table.t.size > 1:
        steps = 0.5 * (w[1:] + w[:-1]) * np.diff(table.t)[:, None]
        angles = angles + np.vstack([np.zeros((1, 3)), np.cumsum(steps, axis=0)])
    for k, t in enumerate(table.t):
        msg.points.append(JointTrajectoryPoint(
            positions=[float(v) for v in angles[k]], velocities=[float(v) for v in w[k]],
            accelerations=[float(v) for v in acc[k]], time_from_start=_duration(float(t))))
    return msg


def planned_path(table: PlanTable, frame: str, stamp: object) -> Path:
    """The planned contact path as nav_msgs/Path (positions and orientations of the ball)."""
    msg = Path()
    msg.header.frame_id = frame
    msg.header.stamp = stamp
    for (x, y), q in zip(table.position, table.quat):
        pose = PoseStamped()
        pose.header = msg.header
        pose.pose.position.x, pose.pose.position.y = float(x), float(y)
        pose.pose.orientation.w, pose.pose.orientation.x = float(q[0]), float(q[1])
        pose.pose.orientation.y, pose.pose.orientation.z = float(q[2]), float(q[3])
        msg.poses.append(pose)
    return msg


def ball_trace(table: PlanTable, radius: float, stamp: object,
               frame: str = 'base_link') -> MarkerArray:
    """The planned contact trace on the shell, -R gamma(t), as a line in the body frame."""
    gamma = quat_to_matrix(table.quat)[:, 2, :]
    marker = Marker(type=Marker.LINE_STRIP, action=Marker.ADD, id=0, ns='planned_ball_trace')
    marker.header.frame_id = frame
    marker.header.stamp = stamp
    marker.pose.orientation.w = 1.0
    marker.scale.x = 0.01 * radius
    marker.color.r, marker.color.g, marker.color.a = 1.0, 0.4, 1.0
    marker.points = [Point(x=float(-radius * g[0]), y=float(-radius * g[1]),
                           z=float(-radius * g[2])) for g in gamma]
    return MarkerArray(markers=[marker])
