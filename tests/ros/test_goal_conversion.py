"""Goal paths read from their CDR bytes equal those read from the deserialized message."""

from geometry_msgs.msg import PoseStamped
from nav_msgs.msg import Path
import numpy as np
import pytest
from rclpy.serialization import serialize_message

from sphere_common.errors import PlanningError
from sphere_control.ros_conversions import goal_from_cdr, goal_from_msg


def a_path(n, frame='odom', pose_frames=None, seed=0):
    rng = np.random.default_rng(seed)
    msg = Path()
    msg.header.frame_id = frame
    msg.header.stamp.sec, msg.header.stamp.nanosec = 17, 5
    for k in range(n):
        p = PoseStamped()
        p.header.frame_id = pose_frames[k % len(pose_frames)] if pose_frames else frame
        p.pose.position.x, p.pose.position.y, p.pose.position.z = (float(v) for v in
                                                                   rng.normal(size=3))
        q = rng.normal(size=4)
        p.pose.orientation.w, p.pose.orientation.x, p.pose.orientation.y, \
            p.pose.orientation.z = (float(v) for v in q)
        msg.poses.append(p)
    return msg


@pytest.mark.parametrize('n, frame, pose_frames', [
    (0, 'odom', None), (1, 'odom', None), (2, '', None), (9, 'map', None),
    (10, 'odom', None), (1000, 'odom', None), (100000, 'o', None),
    (50, 'odom', ['a', 'abcdefg', '', 'odom']),      # poses at varying offsets
    (30, 'abc', ['xyz1234']),                          # first pose differs from the rest
])
def test_cdr_goal_equals_message_goal(n, frame, pose_frames):
    """Frame, every waypoint and the last orientation agree exactly."""
    msg = a_path(n, frame, pose_frames, seed=n)
    fast, slow = goal_from_cdr(serialize_message(msg)), goal_from_msg(msg)
    assert fast.frame_id == slow.frame_id == frame
    assert fast.size == n
    np.testing.assert_array_equal(fast.points, slow.points)
    if n:
        np.testing.assert_array_equal(fast.last_quat, slow.last_quat)
    else:
        assert fast.last_quat is None and slow.last_quat is None


@pytest.mark.parametrize('cut', [0, 3, 10, 40, -1, -57])
def test_truncated_bytes_are_a_planning_error(cut):
    """A message cut short is a clear PlanningError, never an IndexError or garbage."""
    data = serialize_message(a_path(20))
    with pytest.raises(PlanningError, match='goal_path'):
        goal_from_cdr(data[:cut])      # (negative: that many bytes short of the end)
