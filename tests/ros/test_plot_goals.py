"""sphere_plot draws a bag of several goals one goal at a time (by goal_status)."""

import subprocess

from geometry_msgs.msg import PoseStamped
from nav_msgs.msg import Odometry, Path as PathMsg
import numpy as np
from rclpy.serialization import serialize_message
from sphere_interfaces.msg import GoalStatus

from sphere_log import series
from sphere_log.bag import qos
from sphere_log.bag.writer import BagWriter, Topic
from sphere_log.schema import definition
from tests.ros.conftest import BIN, ROOT

#: Two goals of 2 s each: (id, start [s], from, to).
GOALS = [(1, 1.0, (0.0, 0.0), (1.0, 0.0)), (2, 4.0, (1.0, 0.0), (1.0, 0.8))]


def _stamp(msg, t):
    msg.sec, msg.nanosec = int(t), int(round((t % 1) * 1e9))


def _bag(path):
    """Write a bag in which the ball follows each goal's plan exactly (odometry at 50 Hz)."""
    writer = BagWriter(path)
    for topic, typ in (('/odom', 'nav_msgs/msg/Odometry'), ('/planned_path', 'nav_msgs/msg/Path'),
                       ('/sphere_planner/goal_status', 'sphere_interfaces/msg/GoalStatus')):
        writer.add_topic(Topic(topic, typ, definition(typ), qos.to_yaml([qos.profile()])))

    def write(topic, msg, t):
        writer.write(topic, serialize_message(msg), int(t * 1e9), int(t * 1e9))

    def where(t):
        for goal_id, t0, a, b in reversed(GOALS):
            if t >= t0:
                u = min(1.0, max(0.0, (t - t0 - 0.5) / 2.0))
                return np.asarray(a) + u * (np.asarray(b) - a)
        return np.asarray(GOALS[0][2])
    for goal_id, t0, a, b in GOALS:
        for t, state, active in ((t0, 'planning', True), (t0 + 0.5, 'executing', True),
                                 (t0 + 2.6, 'succeeded', False)):
            status = GoalStatus(goal_id=goal_id, state=state, active=active, message=state)
            _stamp(status.header.stamp, t)
            write('/sphere_planner/goal_status', status, t)
        path = PathMsg()
        path.header.frame_id = 'odom'
        _stamp(path.header.stamp, t0 + 0.5)
        for u in np.linspace(0.0, 1.0, 101):
            pose = PoseStamped()
            pose.pose.position.x, pose.pose.position.y = np.asarray(a) + u * (np.asarray(b) - a)
            _stamp(pose.header.stamp, t0 + 0.5 + 2.0 * u)
            path.poses.append(pose)
        write('/planned_path', path, t0 + 0.5)
    for t in np.arange(0.0, 7.0, 0.02):
        odom = Odometry()
        _stamp(odom.header.stamp, t)
        odom.pose.pose.position.x, odom.pose.pose.position.y = where(t)
        odom.pose.pose.orientation.w = 1.0
        write('/odom', odom, t)
    writer.close()


def test_each_goal_of_a_bag_is_drawn_against_its_own_plan(tmp_path):
    bag = tmp_path / 'two_goals'
    _bag(bag)
    last = series.from_bag(bag)
    assert [g.goal_id for g in last.notes['goals']] == [1, 2]
    assert 'goal 2 (succeeded)' in last.title
    for goal_id, t0, a, b in GOALS:
        s = series.from_bag(bag, goal=goal_id)
        np.testing.assert_allclose(s.plan_xy[[0, -1]], [a, b], atol=1e-12)
        assert s.t[0] >= t0 and s.t[-1] <= t0 + 2.6 + 1e-9
        # the ball on its own goal's plan: cross track to round-off, ending at its goal
        assert series.cross_track(s.xy, s.plan_xy).max() < 1e-9
        assert np.linalg.norm(s.xy[-1] - b) < 1e-9
    window = series.from_bag(bag, window=(4.0, 5.0))
    np.testing.assert_allclose(window.plan_xy[-1], GOALS[1][3], atol=1e-12)
    out = tmp_path / 'goals.png'
    done = subprocess.run([str(BIN / 'sphere_plot'), '--bag', str(bag), '--goal', 'all',
                           '--out', str(out)], cwd=ROOT, capture_output=True, text=True,
                          timeout=120)
    assert done.returncode == 0, done.stderr
    assert (tmp_path / 'goals_goal1.png').stat().st_size > 10000
    assert (tmp_path / 'goals_goal2.png').stat().st_size > 10000
    assert 'goal 1: 1.000-3.600 s, succeeded' in done.stdout
    missing = subprocess.run([str(BIN / 'sphere_plot'), '--bag', str(bag), '--goal', '7',
                              '--out', str(out)], cwd=ROOT, capture_output=True, text=True,
                             timeout=120)
    assert missing.returncode == 1 and 'no goal 7' in missing.stderr and '1, 2' in missing.stderr
