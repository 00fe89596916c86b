"""Goals a client can follow: ids on ~/goal_status, the follow_path action, sphere_goal --wait.

The simulator and the planner run as separate processes with the repository's config; the
clients here wait on events (status reports, action results), never on wall-clock guesses.
"""

import math
import os
import subprocess

from action_msgs.msg import GoalStatus as ActionStatus
import numpy as np
from rclpy.action import ActionClient
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
from sphere_interfaces.action import FollowPath
from sphere_interfaces.msg import GoalStatus

from sphere_control.goal_node import make_path, StatusFollower
from tests.ros.conftest import BIN, ROOT, run_goal, spin_until, stamp_s

LATCHED = QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE,
                     durability=DurabilityPolicy.TRANSIENT_LOCAL)


def _start(context, executor, processes, goal=((0.0, 0.0), (0.05, 0.0))):
    """Start a simulator and a planner (closed loop, sim time), a short goal, status reports."""
    # (the action's mechanics are tested here; the required orientation's accuracy is the
    # robustness table's: over ROS the corrective loops end within about 2 degrees)
    node, pub, diags, odoms, procs = run_goal(context, executor, processes, np.array(goal),
                                              planner_args=('-p',
                                                            'orientation_tolerance_deg:=10.0'))
    reports = []
    node.create_subscription(GoalStatus, 'sphere_planner/goal_status', reports.append, LATCHED)
    return node, pub, odoms, reports, procs


def _follow(executor, reports, follower, timeout=120):
    def ended():
        while reports:
            follower.update(reports.pop(0))
        return follower.end is not None
    assert spin_until(executor, ended, timeout=timeout), follower.goal_id
    return follower.end


def _xy(odoms):
    p = odoms[-1].pose.pose.position
    return np.array([p.x, p.y])


def test_back_to_back_goals_are_followed_by_id(context, executor, processes):
    """Six goals on the topic, each sent as soon as the previous one's end is reported.

    Every end report is about the goal it ends (its id, its echoed stamp), and the ball is at that
    goal. Then two goals at once: the first ends preempted, by id, and the second succeeds.
    """
    node, pub, odoms, reports, procs = _start(context, executor, processes)
    try:
        first = _follow(executor, reports, StatusFollower((0, 0), 'odom'))
        assert first.goal_id == 1 and first.state == 'succeeded', first
        rng = np.random.default_rng(15)
        seen = {1}
        for k in range(6):
            start = _xy(odoms)
            end = start + rng.uniform(-0.15, 0.15, 2)
            msg = make_path([start, (start + end) / 2 + rng.uniform(-0.03, 0.03, 2), end],
                            'odom')
            msg.header.stamp.sec, msg.header.stamp.nanosec = 1000 + k, 17
            pub.publish(msg)
            report = _follow(executor, reports, StatusFollower((1000 + k, 17), 'odom'))
            assert report.goal_id not in seen and not report.active, report
            assert (report.goal_stamp.sec, report.goal_stamp.nanosec) == (1000 + k, 17)
            seen.add(report.goal_id)
            assert report.state == 'succeeded', report
            assert spin_until(executor, lambda: len(odoms) > 0)
            error = np.linalg.norm(_xy(odoms) - end)
            print(f'goal {report.goal_id}: {error * 1e3:.2f} mm from its end')
            assert error < 0.01, (report, error)
        # two at once: the second preempts the first
        start = _xy(odoms)
        a = make_path([start, start + [0.3, 0.0]], 'odom')
        b = make_path([start, start + [0.0, 0.1]], 'odom')
        a.header.stamp.sec, b.header.stamp.sec = 2001, 2002
        follow_a = StatusFollower((2001, 0), 'odom')
        follow_b = StatusFollower((2002, 0), 'odom')
        pub.publish(a)
        pub.publish(b)

        def both():
            while reports:
                r = reports.pop(0)
                follow_a.update(r)
                follow_b.update(r)
            return follow_a.end is not None and follow_b.end is not None
        assert spin_until(executor, both, timeout=120)
        assert follow_b.goal_id == follow_a.goal_id + 1
        assert follow_a.end.goal_id in (follow_a.goal_id, follow_b.goal_id)
        if follow_a.end.goal_id == follow_a.goal_id:
            assert follow_a.end.state == 'preempted', follow_a.end
        assert follow_b.end.goal_id == follow_b.goal_id and follow_b.end.state == 'succeeded'
        assert np.linalg.norm(_xy(odoms) - (start + [0.0, 0.1])) < 0.01
    finally:
        node.destroy_node()


def _send(executor, client, path, required=False, feedback=None):
    goal = FollowPath.Goal(path=path, orientation_required=required)
    sent = client.send_goal_async(goal, feedback_callback=feedback)
    assert spin_until(executor, sent.done, timeout=30)
    handle = sent.result()
    assert handle.accepted
    return handle


def _result(executor, handle, timeout=120):
    future = handle.get_result_async()
    assert spin_until(executor, future.done, timeout=timeout)
    return future.result()


def test_follow_path_action(context, executor, processes):
    """Accept, feedback and result.

    A required orientation; cancel; preempt; reject; and sphere_goal --wait through the action
    (exit 0 on success, 3 on a rejected goal).
    """
    node, pub, odoms, reports, procs = _start(context, executor, processes)
    try:
        client = ActionClient(node, FollowPath, 'sphere_planner/follow_path')
        assert spin_until(executor, client.server_is_ready, timeout=30)
        _follow(executor, reports, StatusFollower((0, 0), 'odom'))
        # success, with feedback and a required final orientation
        feedback = []
        start = _xy(odoms)
        q = np.array([math.cos(0.4), 0.0, 0.0, math.sin(0.4)])
        path = make_path([start, start + [0.25, 0.1]], 'odom', q)
        handle = _send(executor, client, path, True, lambda f: feedback.append(f.feedback))
        answer = _result(executor, handle)
        r = answer.result
        assert answer.status == ActionStatus.STATUS_SUCCEEDED and r.state == 'succeeded', r
        assert r.position_error < 0.005 and r.orientation_error < math.radians(10), r
        assert np.linalg.norm(_xy(odoms) - (start + [0.25, 0.1])) < 0.005
        ids = {f.goal_id for f in feedback}
        assert ids == {r.goal_id}, ids
        progress = [f.progress for f in feedback if f.state == 'executing']
        assert len(progress) >= 3 and progress == sorted(progress) and progress[-1] > 0.5
        tracking = [f.tracking_error for f in feedback if math.isfinite(f.tracking_error)]
        assert tracking and max(tracking) < 0.05
        # cancel while executing: the ball is brought to rest, the goal ends canceled
        start = _xy(odoms)
        states = []
        handle = _send(executor, client, make_path([start, start + [0.6, 0.0]], 'odom'),
                       feedback=lambda f: states.append(f.feedback.state))
        assert spin_until(executor, lambda: 'executing' in states, timeout=60), states
        t_exec = stamp_s(odoms[-1])
        assert spin_until(executor, lambda: stamp_s(odoms[-1]) > t_exec + 1.0, timeout=60)
        cancel = handle.cancel_goal_async()
        assert spin_until(executor, cancel.done, timeout=30)
        assert len(cancel.result().goals_canceling) == 1
        answer = _result(executor, handle)
        assert answer.status == ActionStatus.STATUS_CANCELED, answer.result
        assert answer.result.state == 'canceled' and 'rest' in answer.result.message
        assert spin_until(executor, lambda: np.linalg.norm(
            [odoms[-1].twist.twist.angular.x, odoms[-1].twist.twist.angular.y]) < 1e-9,
            timeout=30)
        # preempt: a second goal ends the first (aborted, state preempted) and succeeds
        start = _xy(odoms)
        first = _send(executor, client, make_path([start, start + [0.5, 0.0]], 'odom'))
        second = _send(executor, client, make_path([start, start + [0.0, -0.1]], 'odom'))
        a, b = _result(executor, first), _result(executor, second)
        assert a.status == ActionStatus.STATUS_ABORTED and a.result.state == 'preempted'
        assert f'goal {b.result.goal_id}' in a.result.message
        assert b.status == ActionStatus.STATUS_SUCCEEDED, b.result
        assert b.result.goal_id == a.result.goal_id + 1
        # reject: the reason comes back in the result
        bad = _result(executor, _send(executor, client, make_path([start, start + [0.1, 0]],
                                                                  'map')))
        assert bad.status == ActionStatus.STATUS_ABORTED and bad.result.state == 'rejected'
        assert "frame 'map'" in bad.result.message
        assert math.isnan(bad.result.position_error)
        # the CLI through the action
        env = dict(os.environ)
        ok = subprocess.run([str(BIN / 'sphere_goal'), '--preset', 'square', '--scale', '0.2',
                             '--wait'], cwd=ROOT, env=env, capture_output=True, text=True,
                            timeout=300)
        assert ok.returncode == 0 and 'succeeded' in ok.stdout, ok.stdout + ok.stderr
        refused = subprocess.run([str(BIN / 'sphere_goal'), '--preset', 'square', '--frame',
                                  'map', '--wait'], cwd=ROOT, env=env, capture_output=True,
                                 text=True, timeout=300)
        assert refused.returncode == 3 and 'rejected' in refused.stdout, refused.stdout
        topic = subprocess.run([str(BIN / 'sphere_goal'), '--preset', 'square', '--scale',
                                '0.2', '--wait', '--topic'], cwd=ROOT, env=env,
                               capture_output=True, text=True, timeout=300)
        assert topic.returncode == 0 and '(topic)' in topic.stdout, topic.stdout + topic.stderr
    finally:
        node.destroy_node()
