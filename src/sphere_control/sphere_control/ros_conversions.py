"""The planner's message conversions: the only place its message fields are read or written."""

from __future__ import annotations

import struct
from typing import Sequence

from builtin_interfaces.msg import Duration, Time
from geometry_msgs.msg import Point, Pose, PoseStamped
from nav_msgs.msg import Odometry, Path
import numpy as np
from numpy.typing import NDArray
from std_msgs.msg import Float64MultiArray
from trajectory_msgs.msg import JointTrajectory, JointTrajectoryPoint
from visualization_msgs.msg import Marker, MarkerArray

from sphere_common.errors import PlanningError
from sphere_common.rotations import angle_between, quat_to_matrix
from sphere_control.feedback import Measurement, measurement_from_odometry
from sphere_control.goal_executor import GoalPath, GoalRecord
from sphere_control.maneuver import PlanTable

Vec = NDArray[np.float64]

#: CDR encapsulation header: plain CDR, little endian.
CDR_LE = b'\x00\x01\x00\x00'


def goal_to_msg(points, frame: str, quat=(1.0, 0.0, 0.0, 0.0),
                stamp: tuple[int, int] = (0, 0)) -> Path:
    """Return a nav_msgs/Path goal through ``points`` (n, 2) in ``frame``.

    The last pose has orientation ``quat`` (w, x, y, z), the others the identity (the inverse of
    :func:`goal_from_msg`).
    """
    msg = Path()
    msg.header.frame_id = frame
    msg.header.stamp.sec, msg.header.stamp.nanosec = stamp
    for x, y in points:
        pose = PoseStamped()
        pose.header.frame_id = frame
        pose.pose.position.x, pose.pose.position.y = float(x), float(y)
        pose.pose.orientation.w = 1.0
        msg.poses.append(pose)
    if msg.poses:
        o = msg.poses[-1].pose.orientation
        o.w, o.x, o.y, o.z = (float(v) for v in quat)
    return msg


def goal_from_msg(msg: Path) -> GoalPath:
    """Return the goal of a nav_msgs/Path message."""
    pts = np.array([(p.pose.position.x, p.pose.position.y) for p in msg.poses],
                   dtype=float).reshape(-1, 2)
    q = None
    if msg.poses:
        o = msg.poses[-1].pose.orientation
        q = np.array([o.w, o.x, o.y, o.z], dtype=float)
    stamp = msg.header.stamp
    return GoalPath(msg.header.frame_id, pts, q, (stamp.sec, stamp.nanosec))


_POSE_MIN_BYTES = 8 + 4 + 1 + 56    # stamp, string length, NUL, position and orientation


def _cdr_align(pos: int, n: int) -> int:
    """Return ``pos`` rounded up to a multiple of ``n`` counted from the payload start."""
    return 4 + -(-(pos - 4) // n) * n


def _cdr_byte_order(buf: bytes, what: str, least: int) -> str:
    """Return the struct byte order of CDR bytes of at least ``least`` bytes.

    :raises PlanningError: when they are not CDR (named ``what`` in the message).
    """
    if len(buf) < least or buf[0] != 0 or buf[1] not in (0, 1):
        raise PlanningError(f'{what}: not a CDR-encoded message')
    return '<' if buf[1] == 1 else '>'


def goal_from_cdr(data: bytes) -> GoalPath:
    """Return the goal of a serialized nav_msgs/Path (CDR, as a raw subscription delivers it).

    Reading the bytes directly costs a fraction of building 100,000 PoseStamped objects: after
    the first pose every pose starts 8-byte aligned, so when their frame_id strings have one
    length the poses lie at one stride and numpy reads them in one view (else pose by pose).

    :raises PlanningError: when the bytes are not a whole nav_msgs/Path.
    """
    buf = bytes(data)
    try:
        e = _cdr_byte_order(buf, 'goal_path', 4)

        def string(pos: int) -> tuple[str, int]:
            (size,) = struct.unpack_from(e + 'I', buf, pos)
            if size > len(buf) - pos - 4:
                raise PlanningError('goal_path: truncated string')
            return buf[pos + 4:pos + 4 + max(size - 1, 0)].decode('utf-8', 'replace'), \
                pos + 4 + size

        stamp = struct.unpack_from(e + 'iI', buf, 4)
        frame, pos = string(_cdr_align(4, 4) + 8)
        pos = _cdr_align(pos, 4)
        (count,) = struct.unpack_from(e + 'I', buf, pos)
        pos += 4
        if count * _POSE_MIN_BYTES > len(buf) - pos:
            raise PlanningError(f'goal_path: {count} poses do not fit in {len(buf)} bytes')
        pts = np.empty((count, 2))
        last = np.empty(7)
        k = 0
        while k < count:
            start = _cdr_align(pos, 4)
            (size,) = struct.unpack_from(e + 'I', buf, start + 8)
            body = _cdr_align(start + 12 + size, 8)
            stride, n = body + 56 - start, count - k
            if k == 1 and n > 8 and start + n * stride <= len(buf):     # (tried once)
                sizes = np.ndarray((n,), e + 'u4', buf, start + 8, (stride,))
                if np.all(sizes == size):
                    values = np.ndarray((n, 7), e + 'f8', buf, body, (stride, 8))
                    pts[k:] = values[:, :2]
                    last = values[-1].copy()
                    break
            values = struct.unpack_from(e + '7d', buf, body)
            pts[k] = values[:2]
            last = np.array(values)
            pos = body + 56
            k += 1
    except struct.error as exc:
        raise PlanningError(f'goal_path: truncated message ({exc})') from exc
    quat = np.array([last[6], last[3], last[4], last[5]]) if count else None
    return GoalPath(frame, pts, quat, stamp)


def odometry_from_msg(msg: Odometry, received: float, now: float) -> Measurement:
    """Return the planner's view of one odometry message (:func:`measurement_from_odometry`)."""
    p, o = msg.pose.pose.position, msg.pose.pose.orientation
    v, w = msg.twist.twist.linear, msg.twist.twist.angular
    return measurement_from_odometry(seconds_from_stamp(msg.header.stamp), (p.x, p.y, p.z),
                                     (o.w, o.x, o.y, o.z), (v.x, v.y, v.z), (w.x, w.y, w.z),
                                     msg.pose.covariance, msg.twist.covariance, received, now)


def odometry_from_cdr(data: bytes, received: float, now: float) -> tuple[Measurement, float]:
    """Return :func:`odometry_from_msg` of a serialized nav_msgs/Odometry, and its stamp [s].

    (The stamp as it is, 0 included: the clock check needs it.)

    The 50-100 Hz odometry read from its bytes: rclpy's conversion to Python objects (two
    36-element covariances among them) was most of a reading's cost. Layout (CDR, aligned
    relative to the payload): header (stamp int32 + uint32, frame_id string), child_frame_id
    string, then 8-byte aligned: position 3, orientation 4, covariance 36, linear 3, angular 3,
    covariance 36 doubles.

    :raises PlanningError: when the bytes are not a whole nav_msgs/Odometry.
    """
    buf = bytes(data)
    e = _cdr_byte_order(buf, 'odom', 16)
    try:
        sec, nsec, size = struct.unpack_from(e + 'iII', buf, 4)
        pos = _cdr_align(16 + size, 4)                    # after frame_id
        (size,) = struct.unpack_from(e + 'I', buf, pos)
        pos = _cdr_align(pos + 4 + size, 8)               # after child_frame_id
        values = struct.unpack_from(e + '85d', buf, pos)
    except struct.error as exc:
        raise PlanningError(f'odom: truncated message ({exc})') from exc
    stamp = sec + nsec * 1e-9
    return measurement_from_odometry(stamp, values[0:3], values[6:7] + values[3:6],
                                     values[43:46], values[46:49], values[7:43],
                                     values[49:85], received, now), stamp


def rotor_speeds_from_msg(msg, joints: Sequence[str]) -> Vec | None:
    """Return the rotor speeds of a sensor_msgs/JointState in the order of ``joints``.

    None when the message lacks one of them or a speed is not finite.
    """
    try:
        index = [list(msg.name).index(j) for j in joints]
        speeds = np.array([msg.velocity[k] for k in index], dtype=float)
    except (ValueError, IndexError):
        return None
    return speeds if np.all(np.isfinite(speeds)) else None


def rotor_speeds_from_cdr(data: bytes, joints: Sequence[str]) -> Vec | None:
    """Return :func:`rotor_speeds_from_msg` of a serialized sensor_msgs/JointState.

    Layout (CDR, aligned relative to the payload): header (stamp, frame_id), name (a sequence
    of strings), then position, velocity and effort (sequences of doubles, 8-byte aligned).

    :raises PlanningError: when the bytes are not a whole sensor_msgs/JointState.
    """
    buf = bytes(data)
    e = _cdr_byte_order(buf, 'joint_states', 16)
    try:
        (size,) = struct.unpack_from(e + 'I', buf, 12)
        pos = _cdr_align(16 + size, 4)
        (count,) = struct.unpack_from(e + 'I', buf, pos)
        pos += 4
        names = []
        for _ in range(count):
            pos = _cdr_align(pos, 4)
            (size,) = struct.unpack_from(e + 'I', buf, pos)
            names.append(buf[pos + 4:pos + 3 + size].decode('utf-8', 'replace'))
            pos += 4 + size
        arrays = []
        for _ in range(2):                 # position, velocity
            pos = _cdr_align(pos, 4)
            (n,) = struct.unpack_from(e + 'I', buf, pos)
            pos += 4
            if n:
                pos = _cdr_align(pos, 8)
            arrays.append(struct.unpack_from(f'{e}{n}d', buf, pos))
            pos += 8 * n
    except struct.error as exc:
        raise PlanningError(f'joint_states: truncated message ({exc})') from exc
    try:
        index = [names.index(j) for j in joints]
        speeds = np.array([arrays[1][k] for k in index], dtype=float)
    except (ValueError, IndexError):
        return None
    return speeds if np.all(np.isfinite(speeds)) else None


def stamp_from_cdr(data: bytes) -> float:
    """Return the header stamp [s] of a serialized message that starts with a std_msgs/Header.

    0 when it has none, or the bytes are too short.
    """
    buf = bytes(data)
    if len(buf) < 12:
        return 0.0
    e = '<' if buf[1] & 1 else '>'
    sec, nsec = struct.unpack_from(e + 'iI', buf, 4)
    return sec + nsec * 1e-9


def seconds_from_stamp(stamp) -> float:
    """Return a builtin_interfaces/Time as seconds."""
    return stamp.sec + 1e-9 * stamp.nanosec


def command_to_msg(values: Sequence[float]) -> Float64MultiArray:
    """Return a forward command; the caller guarantees finite values within limits."""
    return Float64MultiArray(data=[float(v) for v in values])


def command_cdr(values: Sequence[float]) -> bytes:
    """Return a forward command as serialized ``std_msgs/Float64MultiArray`` (CDR, little end).

    What a publisher sends for :func:`command_to_msg` (published as bytes, the message's
    conversion to C is skipped: the 100 Hz command stream's cost): the encapsulation header,
    an empty layout (no dimensions, data_offset 0), the data's length and, aligned to 8 bytes
    from the header's end, the values. The caller guarantees finite values within limits.
    """
    n = len(values)
    return struct.pack(f'<4sIII4x{n}d', CDR_LE, 0, 0, n, *map(float, values))


def _duration(t: float) -> Duration:
    sec = int(np.floor(t))
    return Duration(sec=sec, nanosec=min(999999999, int(round((t - sec) * 1e9))))


def joint_trajectory_to_msg(table: PlanTable, joints: Sequence[str], rotor_inertia: float,
                            axes: Vec, angles0: Vec | None = None) -> JointTrajectory:
    """Return the whole timed plan: rotor angle, speed and acceleration per point.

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


def planned_path_to_msg(table: PlanTable, frame: str, start_ns: int,
                        before: tuple[PlanTable, int] | None = None) -> Path:
    """Return the planned contact path as nav_msgs/Path (positions and orientations).

    The header is stamped with the plan's start, each pose with its planned time (start + t),
    so that a viewer can tell where the ball should be when. ``before``: poses of the plan
    running until this one takes over (its table, and the node time of its t = 0 [ns]), put
    first; the header is then stamped with the first of them.
    """
    msg = Path()
    msg.header.frame_id = frame
    parts = ([before] if before is not None and len(before[0].t) else []) + [(table, start_ns)]
    msg.header.stamp = stamp_from_ns(parts[0][1] + int(round(parts[0][0].t[0] * 1e9))
                                     if before is not None and len(before[0].t) else start_ns)
    for part, zero_ns in parts:
        for t, (x, y), q in zip(part.t, part.position, part.quat):
            pose = PoseStamped()
            pose.header.frame_id = frame
            pose.header.stamp = stamp_from_ns(zero_ns + int(round(t * 1e9)))
            pose.pose.position.x, pose.pose.position.y = float(x), float(y)
            pose.pose.orientation.w, pose.pose.orientation.x = float(q[0]), float(q[1])
            pose.pose.orientation.y, pose.pose.orientation.z = float(q[2]), float(q[3])
            msg.poses.append(pose)
    return msg


def stamp_from_ns(t_ns: int) -> Time:
    """builtin_interfaces/Time of integer nanoseconds (t_ns >= 0)."""
    sec, nanosec = divmod(int(t_ns), 1_000_000_000)
    return Time(sec=sec, nanosec=nanosec)


def planned_path_from_msg(msg: Path) -> tuple[Vec, Vec]:
    """Return positions (n, 2) and orientations (n, 4) of a planned path.

    The inverse of :func:`planned_path_to_msg`.
    """
    xy = np.array([(p.pose.position.x, p.pose.position.y) for p in msg.poses],
                  dtype=float).reshape(-1, 2)
    q = np.array([(p.pose.orientation.w, p.pose.orientation.x, p.pose.orientation.y,
                   p.pose.orientation.z) for p in msg.poses], dtype=float).reshape(-1, 4)
    return xy, q


def ball_trace_to_msg(table: PlanTable, radius: float, stamp: object,
                      frame: str = 'base_link') -> MarkerArray:
    """Return the planned contact trace on the shell, -R gamma(t), as a line in the body frame."""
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


def pose_to_msg(xy: Vec, quat: Vec) -> Pose:
    """Return a contact point (x, y) [m] on the floor (z = 0) and an orientation (w, x, y, z)."""
    pose = Pose()
    pose.position.x, pose.position.y = float(xy[0]), float(xy[1])
    o = pose.orientation
    o.w, o.x, o.y, o.z = (float(v) for v in quat)
    return pose


def pose_from_msg(pose: Pose) -> tuple[Vec, Vec]:
    """Return (x, y) and (w, x, y, z) of a geometry_msgs/Pose.

    The inverse of :func:`pose_to_msg` for poses on the floor.
    """
    o = pose.orientation
    return np.array([pose.position.x, pose.position.y]), np.array([o.w, o.x, o.y, o.z])


def goal_status_to_msg(record: GoalRecord | None, progress: float, distance: float,
                       stamp: object, msg):
    """Fill a sphere_interfaces/GoalStatus ``msg`` about ``record`` (None: no goal yet)."""
    msg.header.stamp = stamp
    if record is None:
        msg.state, msg.message = 'idle', 'waiting for a goal on goal_path'
        msg.distance_to_goal = float('nan')
        return msg
    msg.header.frame_id = record.path.frame_id
    msg.goal_id = record.goal_id
    msg.goal_stamp.sec, msg.goal_stamp.nanosec = record.path.stamp
    msg.goal_frame_id = record.path.given_frame or record.path.frame_id
    msg.source = record.source
    msg.state, msg.message, msg.active = str(record.state), record.message, record.active
    msg.progress, msg.distance_to_goal = float(progress), float(distance)
    msg.plan_duration = float(record.plan_duration)
    return msg


def follow_path_feedback_to_msg(record: GoalRecord, progress: float, distance: float,
                                tracking_error: float, msg):
    """Fill a FollowPath feedback ``msg``."""
    msg.goal_id, msg.state = record.goal_id, str(record.state)
    msg.progress, msg.distance_to_goal = float(progress), float(distance)
    msg.tracking_error = float(tracking_error)
    return msg


def follow_path_result_to_msg(record: GoalRecord, msg):
    """Fill a FollowPath result ``msg`` from an ended goal.

    State, message, the ball's final pose and, for a goal that was executed, its position and
    orientation errors against the goal's last pose (NaN otherwise).
    """
    msg.goal_id, msg.state, msg.message = record.goal_id, str(record.state), record.message
    nan = float('nan')
    msg.position_error = msg.orientation_error = nan
    if record.final_xy is not None:
        msg.final_pose = pose_to_msg(record.final_xy, record.final_quat)
    if record.final_xy is not None and record.plan_duration > 0:   # (it was executed)
        if record.path.size:
            msg.position_error = float(np.linalg.norm(record.final_xy - record.path.points[-1]))
        if record.quat is not None:
            msg.orientation_error = float(angle_between(record.quat, record.final_quat))
    return msg
