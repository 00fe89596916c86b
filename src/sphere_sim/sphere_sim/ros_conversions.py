"""The simulator's message conversions: the only place its message fields are read or written.

Frames (REP 103/105): ``odom`` is the fixed frame (x, y on the floor, z up); ``base_link`` is
the shell, its axes the principal body axes e1, e2, e3 (a rolling ball has no "forward"). The
odometry pose is the ball centre (x, y, R) with the shell's full orientation; its twist is in
``base_link``: the centre's velocity and the body angular velocity Omega, both in body axes.
On /tf the odometry's pose is ``odom -> base_link`` (the odometry's stamp) and each rotor's
frame ``base_link -> <joint>`` turns with its joint_states angle (:mod:`sphere_common.urdf`).
"""

from __future__ import annotations

from typing import Sequence

from builtin_interfaces.msg import Time
from geometry_msgs.msg import Point, Pose, Quaternion, Transform, TransformStamped, Vector3
from nav_msgs.msg import Odometry
import numpy as np
from numpy.typing import NDArray
from sensor_msgs.msg import JointState
from std_msgs.msg import ColorRGBA
from visualization_msgs.msg import Marker, MarkerArray

from sphere_common.errors import SimulationError
from sphere_common.robot import RobotParams
from sphere_common.urdf import rotor_transform
# (the covariance of a reading is pure: sphere_sim.sensors; used here and by the harness)
from sphere_sim.sensors import BASE_VARIANCE, covariance, OdometryReading  # noqa: F401

Vec = NDArray[np.float64]


def stamp_from_seconds(t: float) -> Time:
    """builtin_interfaces/Time from seconds (t >= 0)."""
    sec = int(np.floor(t))
    return Time(sec=sec, nanosec=min(999999999, int(round((t - sec) * 1e9))))


def seconds_from_stamp(stamp: Time) -> float:
    """Seconds of a builtin_interfaces/Time (the inverse of :func:`stamp_from_seconds`)."""
    return stamp.sec + 1e-9 * stamp.nanosec


def odometry_to_msg(reading: OdometryReading, t: float, odom_frame: str,
                    base_frame: str) -> Odometry:
    """Return the nav_msgs/Odometry of a reading at time t.

    Pose in ``odom_frame``, twist in ``base_frame``; covariances from the reading's noise,
    :data:`BASE_VARIANCE` at least.
    """
    msg = Odometry()
    msg.header.stamp = stamp_from_seconds(t)
    msg.header.frame_id = odom_frame
    msg.child_frame_id = base_frame
    pos, q, v, om = reading.position, reading.quat, reading.velocity, reading.omega
    msg.pose.pose = Pose(position=Point(x=float(pos[0]), y=float(pos[1]), z=float(pos[2])),
                         orientation=Quaternion(w=float(q[0]), x=float(q[1]), y=float(q[2]),
                                                z=float(q[3])))
    msg.pose.covariance = covariance(reading.std[0], reading.std[1])
    msg.twist.twist.linear = Vector3(x=float(v[0]), y=float(v[1]), z=float(v[2]))
    msg.twist.twist.angular = Vector3(x=float(om[0]), y=float(om[1]), z=float(om[2]))
    msg.twist.covariance = covariance(reading.std[2], reading.std[2])
    return msg


def odometry_from_msg(msg: Odometry) -> tuple[OdometryReading, float]:
    """Return the reading and the time [s] of a nav_msgs/Odometry.

    The inverse of :func:`odometry_to_msg`; the noise std is read back from the covariances, 0
    where they are the base variance.
    """
    p, o = msg.pose.pose.position, msg.pose.pose.orientation
    v, w = msg.twist.twist.linear, msg.twist.twist.angular
    pose_var = np.asarray(msg.pose.covariance, dtype=float)
    twist_var = np.asarray(msg.twist.covariance, dtype=float)

    def std(var: float) -> float:
        return 0.0 if var <= BASE_VARIANCE else float(np.sqrt(var))
    reading = OdometryReading(np.array([p.x, p.y, p.z]), np.array([o.w, o.x, o.y, o.z]),
                              np.array([v.x, v.y, v.z]), np.array([w.x, w.y, w.z]),
                              (std(pose_var[0]), std(pose_var[21]), std(twist_var[0])))
    return reading, seconds_from_stamp(msg.header.stamp)


def joint_state_to_msg(joints: Sequence[str], y: Vec, torque: Vec, t: float) -> JointState:
    """sensor_msgs/JointState: rotor angles [rad], speeds [rad/s], motor torques [N m]."""
    msg = JointState()
    msg.header.stamp = stamp_from_seconds(t)
    msg.name = list(joints)
    msg.position = [float(v) for v in y[9:12]]
    msg.velocity = [float(v) for v in y[12:15]]
    msg.effort = [float(v) for v in torque]
    return msg


def command_from_msg(data: Sequence[float], size: int, limit: float, what: str) -> Vec:
    """Validate a Float64MultiArray command: length, finiteness, limit.

    :raises SimulationError: with the reason; the command is then ignored.
    """
    values = np.asarray(list(data), dtype=float)
    if values.size != size:
        raise SimulationError(f'{what} command has {values.size} values, expected {size}')
    if not np.all(np.isfinite(values)):
        raise SimulationError(f'{what} command has NaN or infinite values: {values.tolist()}')
    if np.any(np.abs(values) > limit):
        raise SimulationError(f'{what} command {values.tolist()} exceeds the limit {limit:g}')
    return values


def trajectory_from_msg(joint_names: Sequence[str], joints: Sequence[str],
                        points: Sequence, limit: float) -> tuple[Vec, Vec, Vec]:
    """(t, omega, omega') from a trajectory_msgs/JointTrajectory, reordered to ``joints``.

    Velocities are the rotor speeds; accelerations their derivatives (required).
    :raises SimulationError: on wrong joints, missing fields, NaN, limits or bad timing.
    """
    names = list(joint_names)
    if sorted(names) != sorted(joints):
        raise SimulationError(f'trajectory joints {names} do not match {list(joints)}')
    order = [names.index(j) for j in joints]
    if len(points) < 2:
        raise SimulationError('a trajectory needs at least two points')
    t, w, dw = [], [], []
    for p in points:
        if len(p.velocities) != len(names) or len(p.accelerations) != len(names):
            raise SimulationError('every trajectory point needs velocities and accelerations')
        t.append(p.time_from_start.sec + 1e-9 * p.time_from_start.nanosec)
        w.append([p.velocities[k] for k in order])
        dw.append([p.accelerations[k] for k in order])
    t_a, w_a, dw_a = np.array(t), np.array(w), np.array(dw)
    if not (np.all(np.isfinite(w_a)) and np.all(np.isfinite(dw_a))):
        raise SimulationError('trajectory has NaN or infinite values')
    if np.any(np.diff(t_a) <= 0):
        raise SimulationError('trajectory times must increase strictly')
    if np.any(np.abs(w_a) > limit):
        raise SimulationError(f'trajectory exceeds the rotor speed limit {limit:g} rad/s')
    return t_a, w_a, dw_a


def markers_to_msg(robot: RobotParams, y: Vec, trail: Vec, contact_trace: Vec, t: float,
                   frame: str) -> MarkerArray:
    """Return the ball (a sphere), its trail on the floor and the contact trace on the shell."""
    stamp = stamp_from_seconds(t)
    out = MarkerArray()
    ball = Marker(type=Marker.SPHERE, action=Marker.ADD, id=0, ns='ball')
    ball.header.frame_id, ball.header.stamp = frame, stamp
    ball.pose.position = Point(x=float(y[0]), y=float(y[1]), z=float(robot.radius))
    q = y[2:6] / np.linalg.norm(y[2:6])
    ball.pose.orientation = Quaternion(w=float(q[0]), x=float(q[1]), y=float(q[2]),
                                       z=float(q[3]))
    d = 2 * robot.radius
    ball.scale = Vector3(x=d, y=d, z=d)
    ball.color = ColorRGBA(r=0.8, g=0.8, b=0.9, a=0.5)
    out.markers.append(ball)
    for k, (points, color) in enumerate(((trail, (0.1, 0.4, 1.0)),
                                         (contact_trace, (1.0, 0.3, 0.1))), start=1):
        line = Marker(type=Marker.LINE_STRIP, action=Marker.ADD, id=k,
                      ns='trail' if k == 1 else 'contact_trace')
        line.header.frame_id, line.header.stamp = frame, stamp
        line.pose.orientation.w = 1.0
        line.scale.x = 0.005 * max(robot.radius / 0.15, 0.1)
        line.color = ColorRGBA(r=color[0], g=color[1], b=color[2], a=1.0)
        line.points = [Point(x=float(p[0]), y=float(p[1]), z=float(p[2])) for p in points]
        out.markers.append(line)
    return out


def _transform(parent: str, child: str, stamp: Time, xyz: Sequence[float],
               quat: Sequence[float]) -> TransformStamped:
    """geometry_msgs/TransformStamped of ``child`` in ``parent``; ``quat`` is w, x, y, z."""
    msg = TransformStamped()
    msg.header.stamp = stamp
    msg.header.frame_id = parent
    msg.child_frame_id = child
    msg.transform = Transform(
        translation=Vector3(x=float(xyz[0]), y=float(xyz[1]), z=float(xyz[2])),
        rotation=Quaternion(w=float(quat[0]), x=float(quat[1]), y=float(quat[2]),
                            z=float(quat[3])))
    return msg


def odometry_transform(msg: Odometry) -> TransformStamped:
    """``odom -> base_link`` of an odometry message: its frames, stamp and pose (REP 105)."""
    p, q = msg.pose.pose.position, msg.pose.pose.orientation
    return _transform(msg.header.frame_id, msg.child_frame_id, msg.header.stamp,
                      (p.x, p.y, p.z), (q.w, q.x, q.y, q.z))


def rotor_transforms(robot: RobotParams, msg: JointState, base_frame: str
                     ) -> list[TransformStamped]:
    """``base_frame -> <joint>`` of each rotor at its joint_states angle, the message's stamp."""
    out = []
    for k, (name, angle) in enumerate(zip(msg.name, msg.position)):
        xyz, quat = rotor_transform(robot, k, angle)
        out.append(_transform(base_frame, name, msg.header.stamp, xyz, quat))
    return out


def planar_transform(parent: str, child: str, x: float, y: float, yaw: float,
                     stamp: Time) -> TransformStamped:
    """Return a transform in the floor plane: ``child`` at (x, y) in ``parent``, turned by yaw."""
    half = 0.5 * float(yaw)
    return _transform(parent, child, stamp, (x, y, 0.0),
                      (np.cos(half), 0.0, 0.0, np.sin(half)))
