"""Goals a client can follow: ids on ~/goal_status, the follow_path action, sphere_goal --wait.

The simulator and the planner run as separate processes with the repository's config; the
clients here wait on events (status reports, action results), never on wall-clock guesses.
"""

import math
import os
import subprocess

import numpy as np
import pytest
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
from sphere_interfaces.msg import GoalStatus

from sphere_control.client import SphereCommander, StatusFollower, TaskResult
from sphere_control.goal_node import make_path
from tests.ros.conftest import BIN, planner_values, ROOT, run_goal, spin_until, stamp_s

LATCHED = QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE,
                     durability=DurabilityPolicy.TRANSIENT_LOCAL)


#: The simulator's sim time waits for each of the planner's commands (its command period):
#: what the ball does while a goal executes does not depend on the machine's load (idle
#: between goals, the planner sends none: the simulator runs free after lockstep_timeout [s]
#: until the next command).
LOCKSTEP = ('-p', 'lockstep_period:=0.01', '-p', 'lockstep_timeout:=2.0')


def _start(context, executor, processes, goal=((0.0, 0.0), (0.05, 0.0)), lockstep=False):
    """Start a simulator and a planner (closed loop, sim time), a short goal, status reports.

    ``lockstep``: the simulator in :data:`LOCKSTEP`.
    """
    # (the action's mechanics are tested here; the required orientation's accuracy is the
    # scenario benchmark's, docs/benchmarks.md)
    sim_args = LOCKSTEP if lockstep else ()
    node, pub, diags, odoms, procs = run_goal(context, executor, processes, np.array(goal),
                                              sim_args=sim_args, planner_heard=not lockstep,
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


def _never_stopped(odoms, end):
    """Assert the ball never slowed below 2 cm/s between its start and its last 0.3 m.

    (The odometry's twist is in the ball's body frame, which turns: its whole length is the
    speed.)
    """
    speeds = [(np.linalg.norm([o.twist.twist.linear.x, o.twist.twist.linear.y,
                               o.twist.twist.linear.z]),
               np.linalg.norm([o.pose.pose.position.x, o.pose.pose.position.y] - end))
              for o in odoms]
    moving = [v for v, left in speeds if left > 0.3]
    start = next(i for i, v in enumerate(moving) if v > 0.05)
    assert min(moving[start:]) > 0.02, min(moving[start:])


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


def test_a_path_re_sent_every_second_continues_the_plan(context, executor, processes):
    """Nav2-style path updates over ROS: a dense S-path re-sent every second of sim time.

    Each update (the path from the ball's odometry on) continues the running plan: the goals
    it replaces end preempted and no update after the first goal executes ever waits or plans
    (its reports are executing, then preempted or succeeded); the ball never stops on the
    way; the last goal succeeds within 1 mm of the end. The simulator in lockstep: what the
    ball does does not depend on the machine's load.
    """
    from sphere_harness.scenario_run import path_ahead
    u = np.linspace(0.0, 1.0, 31)
    path = np.column_stack([1.5 * u, 0.2 * np.sin(2 * np.pi * u)])      # 5 cm apart
    node, pub, odoms, reports, procs = _start(context, executor, processes, goal=path,
                                              lockstep=True)
    try:
        seen = []
        followers = [StatusFollower((0, 0), 'odom')]

        def read():
            while reports:
                r = reports.pop(0)
                seen.append(r)
                for f in followers:
                    f.update(r)
            return followers[-1].end is not None
        # the updates start once the first goal executes (on a loaded machine the planner
        # may hear the odometry later than this test does: updates before that would only
        # replace a goal that waits for it)
        assert spin_until(executor, lambda: read() or followers[0].goal_id and any(
            r.goal_id == followers[0].goal_id and r.state == 'executing' for r in seen),
            timeout=60), seen[-3:]
        due = stamp_s(odoms[-1]) + 1.0
        while not read():
            assert spin_until(executor, lambda: read() or stamp_s(odoms[-1]) >= due,
                              timeout=60), seen[-3:]
            if read():
                break
            msg = make_path(path_ahead(path, _xy(odoms)), 'odom')
            msg.header.stamp.sec = 1000 + len(followers)
            followers.append(StatusFollower((1000 + len(followers), 0), 'odom'))
            pub.publish(msg)
            due += 1.0
        assert followers[-1].end.state == 'succeeded', followers[-1].end
        assert all(f.goal_id for f in followers)
        # the first goal planned started with a lead-in, which the rest of its plan took
        # over (for it, or for an update that continued it)
        messages = [r.message for r in seen]
        assert any('(a lead-in)' in m for m in messages), messages
        assert any('takes over from the lead-in' in m for m in messages), messages
        # (an update may find the first goal still waiting or planned, as the machine's load
        # has it; once a goal executes, every later one continues it)
        moving = min(r.goal_id for r in seen if r.state == 'executing')
        later = [f for f in followers if f.goal_id > moving]
        assert len(later) >= 3, len(later)
        for f in later:
            states = {r.state for r in seen if r.goal_id == f.goal_id}
            assert states <= {'executing', 'preempted', 'succeeded'}, (f.goal_id, states)
        assert spin_until(executor, lambda: len(odoms) > 0)
        assert np.linalg.norm(_xy(odoms) - path[-1]) < 1e-3
        _never_stopped(odoms, path[-1])
    finally:
        node.destroy_node()


def test_a_new_goal_takes_over_the_rolling_ball(context, executor, processes):
    """A different goal sent while the ball rolls: taken over at speed, never stopping.

    Goal A, a straight 2.5 m; at 1.2 s of sim time goal B from the ball's position bending
    left to another end. A ends preempted by B, whose status says it takes over the rolling
    ball at speed; B succeeds within 1 mm; the ball's speed stays up from its start to its
    last 0.3 m. The simulator in lockstep (the ball's motion does not depend on the load).
    """
    a = np.array([[0.0, 0.0], [2.5, 0.0]])
    node, pub, odoms, reports, procs = _start(context, executor, processes, goal=a,
                                              lockstep=True)
    try:
        seen = []
        follow_a, follow_b = StatusFollower((0, 0), 'odom'), StatusFollower((3000, 0), 'odom')

        def read():
            while reports:
                r = reports.pop(0)
                seen.append(r)
                follow_a.update(r)
                follow_b.update(r)
            return follow_b.end is not None
        assert spin_until(executor, lambda: read() or any(
            r.state == 'executing' for r in seen), timeout=60)
        due = stamp_s(odoms[-1]) + 1.2
        assert spin_until(executor, lambda: read() or stamp_s(odoms[-1]) >= due, timeout=60)
        here = _xy(odoms)
        b = np.array([here, here + [0.4, 0.02], here + [0.8, 0.25], here + [1.0, 0.5]])
        msg = make_path(b, 'odom')
        msg.header.stamp.sec = 3000
        pub.publish(msg)
        assert spin_until(executor, read, timeout=120), seen[-3:]
        assert follow_a.end.state == 'preempted', follow_a.end
        assert follow_b.end.state == 'succeeded', follow_b.end
        mine = [r.message for r in seen if r.goal_id == follow_b.goal_id]
        assert any('taking over the rolling ball at speed' in m for m in mine), '\n'.join(mine)
        assert spin_until(executor, lambda: len(odoms) > 0)
        assert np.linalg.norm(_xy(odoms) - b[-1]) < 1e-3
        _never_stopped(odoms, b[-1])
    finally:
        node.destroy_node()


def _commander(node, executor, feedback=None):
    """Return a client of the planner's action (sphere_control.client), ready."""
    commander = SphereCommander(node, executor=executor, on_feedback=feedback)
    assert commander.wait_until_ready(30)
    return commander


def test_follow_path_action(context, executor, processes):
    """Accept, feedback and result.

    A required orientation; cancel; preempt; reject; and sphere_goal --wait through the action
    (exit 0 on success, 3 on a rejected goal). In lockstep the feedback's tracking error does
    not depend on the machine's load: bound 0.01 m on the 0.27 m path (1.6 mm measured with
    three CPU hogs on two cores; running free, such a run reached 0.058 m).
    """
    node, pub, odoms, reports, procs = _start(context, executor, processes, lockstep=True)
    try:
        _follow(executor, reports, StatusFollower((0, 0), 'odom'))
        # success, with feedback and a required final orientation
        feedback = []
        commander = _commander(node, executor, feedback.append)
        start = _xy(odoms)
        q = np.array([math.cos(0.4), 0.0, 0.0, math.sin(0.4)])
        assert commander.follow_path([start, start + [0.25, 0.1]], orientation=q,
                                     orientation_required=True)
        assert commander.wait_for_result(120) == TaskResult.SUCCEEDED, commander.result
        r = commander.result
        assert r.state == 'succeeded' and commander.get_feedback() is feedback[-1]
        assert r.position_error < 0.005 and r.orientation_error < math.radians(10), r
        assert np.linalg.norm(_xy(odoms) - (start + [0.25, 0.1])) < 0.005
        ids = {f.goal_id for f in feedback}
        assert ids == {r.goal_id}, ids
        progress = [f.progress for f in feedback if f.state == 'executing']
        assert len(progress) >= 3 and progress == sorted(progress) and progress[-1] > 0.5
        tracking = [f.tracking_error for f in feedback if math.isfinite(f.tracking_error)]
        print(f'follow_path: tracking error up to {max(tracking, default=math.nan):.4f} m, '
              f'final {r.position_error * 1000:.3f} mm, '
              f'{math.degrees(r.orientation_error):.2f} deg')
        assert tracking and max(tracking) < 0.01, [
            (f.state, round(f.progress, 3), f.distance_to_goal, f.tracking_error)
            for f in feedback]
        # cancel while executing: the ball is brought to rest, the goal ends canceled
        start = _xy(odoms)
        assert commander.follow_path([start, start + [0.6, 0.0]])
        assert commander.spin_until(lambda: commander.get_feedback() is not None
                                    and commander.get_feedback().state == 'executing', 60)
        t_exec = stamp_s(odoms[-1])
        assert spin_until(executor, lambda: stamp_s(odoms[-1]) > t_exec + 1.0, timeout=60)
        assert commander.cancel_task()
        assert commander.wait_for_result(120) == TaskResult.CANCELED, commander.result
        assert commander.result.state == 'canceled' and 'rest' in commander.result.message
        assert spin_until(executor, lambda: np.linalg.norm(
            [odoms[-1].twist.twist.angular.x, odoms[-1].twist.twist.angular.y]) < 1e-9,
            timeout=30)
        # preempt: a second goal ends the first (aborted, state preempted) and succeeds
        start = _xy(odoms)
        first, second = _commander(node, executor), _commander(node, executor)
        assert first.follow_path([start, start + [0.5, 0.0]])
        assert second.follow_path([start, start + [0.0, -0.1]])
        assert first.wait_for_result(120) == TaskResult.FAILED
        assert second.wait_for_result(120) == TaskResult.SUCCEEDED, second.result
        a, b = first.result, second.result
        assert a.state == 'preempted' and f'goal {b.goal_id}' in a.message
        assert b.goal_id == a.goal_id + 1
        # reject: the reason comes back in the result, with no position error
        assert commander.follow_path([start, start + [0.1, 0]], frame='map')
        assert commander.wait_for_result(120) == TaskResult.FAILED
        bad = commander.result
        assert bad.state == 'rejected' and "frame 'map'" in bad.message, bad
        assert math.isnan(bad.position_error)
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
        assert 'rejected: rejected' not in refused.stdout and 'goal rejected' not in \
            refused.stdout, refused.stdout      # (said once)
        topic = subprocess.run([str(BIN / 'sphere_goal'), '--preset', 'square', '--scale',
                                '0.2', '--wait', '--topic'], cwd=ROOT, env=env,
                               capture_output=True, text=True, timeout=300)
        assert topic.returncode == 0 and '(topic)' in topic.stdout, topic.stdout + topic.stderr
    finally:
        node.destroy_node()


def test_the_planner_estimates_a_servo_it_is_not_told_and_publishes_it(context, executor,
                                                                       processes):
    """Rotors behind a 30 ms servo and a 10 ms bus the config does not state, over ROS.

    While the goal runs, the planner estimates both from joint states against its commands,
    publishes the estimate on ~/rotor_estimate (with the config's values), puts it on
    /diagnostics and says in its log that it differs from the config. The simulator runs in
    lockstep with the commands (:data:`LOCKSTEP`): the estimate is then the servo's and the
    bus's within 10 % whatever the machine's load. The
    simulated ball's inertia and mass are 5-7 % off the config too: ~/ball_estimate has them
    within 2 % (odometry and joint states paired by their stamps), and the log says so.
    """
    from diagnostic_msgs.msg import DiagnosticArray
    from sphere_harness.robots import load_robot
    config = load_robot('sphere')
    inertia = np.array(config.inertia) * [1.07, 0.93, 1.05]
    mass = config.mass * 0.95
    # (a path long enough for several estimation windows: on a loaded machine one window's
    # estimate may be too imprecise to use)
    node, pub, diags, odoms, procs = run_goal(
        context, executor, processes,
        np.array([[0.0, 0.0], [0.3, 0.1], [0.5, -0.1], [0.8, 0.0], [0.9, 0.3]]),
        sim_args=('-p', 'stream_follow:=servo', '-p', 'servo_time_constant:=0.03',
                  '-p', 'command_delay:=0.01', '-p',
                  f'robot.inertia:=[{", ".join(f"{v:.9g}" for v in inertia)}]',
                  '-p', f'robot.mass:={mass:.9g}', *LOCKSTEP), planner_heard=False)
    estimates, balls = [], []
    node.create_subscription(DiagnosticArray, 'sphere_planner/rotor_estimate',
                             estimates.append, LATCHED)
    node.create_subscription(DiagnosticArray, 'sphere_planner/ball_estimate', balls.append,
                             LATCHED)
    sim, planner = procs
    assert spin_until(executor, lambda: bool(estimates), timeout=120), planner.interrupt()[1]
    values = {kv.key: float(kv.value) for kv in estimates[-1].status[0].values}
    print('rotor estimate over ROS in lockstep:', values)
    # (in lockstep each command takes effect at the sim time it was computed for, plus the
    # bus's 10 ms, whatever the load: both within 10 %, 30.0 and 10.0 ms measured with three
    # CPU hogs on two cores; running free, the processes' scheduling added lag and jitter of
    # its own: 51 and 2 ms were seen with a busy loop on each core)
    assert values['time_constant'] == pytest.approx(0.03, rel=0.1), values
    assert values['delay'] == pytest.approx(0.01, rel=0.1), values
    assert values['stated_time_constant'] == 0.0 and values['stated_delay'] == 0.0
    assert spin_until(executor, lambda: 'rotor_time_constant_estimate' in planner_values(
        diags)[0], timeout=30)
    assert float(planner_values(diags)[0]['rotor_delay_sigma']) >= 0.0
    assert spin_until(executor, lambda: bool(balls), timeout=60), planner.interrupt()[1]
    ball = {kv.key: kv.value for kv in balls[-1].status[0].values}
    got = np.array([float(ball[f'inertia_{k}']) for k in (1, 2, 3)])
    np.testing.assert_allclose(got, inertia, rtol=0.02)
    assert float(ball['m_r2']) == pytest.approx(mass * config.radius ** 2, rel=0.02)
    assert all(float(ball[f'inertia_{k}_sigma']) > 0 for k in (1, 2, 3))
    code, out = planner.interrupt()
    assert 'rotor response estimated from joint states' in out, out
    assert 'ball inertia estimated from odometry and joint states' in out, out
