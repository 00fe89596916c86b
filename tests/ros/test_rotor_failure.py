"""A rotor fails mid-goal, over ROS: the planner declares it, stops the ball, drives on with two.

The simulator (its ``rotor_faults`` parameter, in lockstep with the planner's commands, so that
what the ball does does not depend on the machine's load) and the planner run as separate
processes with the repository's config; this test waits on their reports only.
"""

import numpy as np
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
from sphere_interfaces.msg import GoalStatus

from sphere_control.client import StatusFollower
from sphere_control.goal_node import make_path
from tests.ros.conftest import run_goal, spin_until
from tests.ros.test_goal_tracking import _follow, _xy, LOCKSTEP

LATCHED = QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE,
                     durability=DurabilityPolicy.TRANSIENT_LOCAL)


def _planner_status(diags):
    for d in reversed(diags):
        for s in d.status:
            if s.name.endswith('sphere_planner'):
                return s
    return None


def test_a_rotor_stuck_mid_goal_is_declared_and_the_next_goal_reached_with_two(
        context, executor, processes):
    """Rotor 2 jams 1 s into a 1.2 m goal; the next goal is reached with two rotors.

    The goal ends aborted naming it, /diagnostics is an error naming it, and the next goal (a
    point nobody tuned, the final orientation free) succeeds within 1 mm.
    """
    goal = np.array([[0.0, 0.0], [0.6, 0.25], [1.2, 0.0]])
    node, pub, diags, odoms, procs = run_goal(
        context, executor, processes, goal,
        sim_args=(*LOCKSTEP, '-p', 'rotor_faults:=["2 stuck 1.0"]'), planner_heard=False,
        planner_args=('-p', 'goal_tolerance:=0.001'))
    reports = []
    node.create_subscription(GoalStatus, 'sphere_planner/goal_status', reports.append, LATCHED)
    first = _follow(executor, reports, StatusFollower((0, 0), 'odom'))
    assert first.state == 'aborted' and 'rotor 2 failed' in first.message, first
    assert spin_until(executor, lambda: (s := _planner_status(diags)) is not None
                      and {v.key: v.value for v in s.values}.get('dead_rotor') == '2',
                      timeout=30)
    status = _planner_status(diags)
    assert status.level in (2, b'\x02') and 'rotor 2 failed' in status.message, status
    rng = np.random.default_rng(2812)
    start = _xy(odoms)
    end = start + rng.uniform(-0.8, 0.8, 2)
    msg = make_path([start, end], 'odom')
    msg.header.stamp.sec = 500
    pub.publish(msg)
    second = _follow(executor, reports, StatusFollower((500, 0), 'odom'), timeout=240)
    assert second.state == 'succeeded', (second, procs[1].output()[-3000:])
    assert np.linalg.norm(_xy(odoms) - end) < 1e-3
    for proc in procs:
        proc.interrupt()
