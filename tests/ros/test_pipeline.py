"""Planner and simulator as processes: a goal is reached; a bad goal is rejected and the
planner still serves the next one."""

import numpy as np
import rclpy
from diagnostic_msgs.msg import DiagnosticArray
from nav_msgs.msg import Odometry, Path
from rclpy.qos import QoSProfile, ReliabilityPolicy

from sphere_control.goal_node import make_path
from tests.ros.conftest import spin_until


def planner_state(diags):
    for d in reversed(diags):
        for s in d.status:
            if s.name.endswith('sphere_planner'):
                return {k.key: k.value for k in s.values}.get('state'), s.message
    return None, ''


def test_goal_reached_in_trajectory_mode_and_bad_goal_rejected(context, executor, processes):
    """Trajectory mode follows the plan exactly; an empty path is rejected with a reason."""
    sim = processes('sphere_sim', '-p', 'speed_source:=trajectory', '-p',
                    'real_time_factor:=4.0')
    planner = processes('sphere_planner', '-p', 'use_sim_time:=true')
    node = rclpy.create_node('tester', context=context)
    executor.add_node(node)
    diags, odoms = [], []
    node.create_subscription(DiagnosticArray, '/diagnostics', diags.append, 100)
    node.create_subscription(Odometry, 'odom', odoms.append,
                             QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE))
    pub = node.create_publisher(Path, 'goal_path',
                                QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE))
    try:
        assert spin_until(executor, lambda: pub.get_subscription_count() > 0 and odoms,
                          timeout=60), (sim.interrupt()[1], planner.interrupt()[1])
        pub.publish(make_path([], 'odom'))
        assert spin_until(executor, lambda: planner_state(diags)[0] == 'rejected', timeout=30)
        assert 'empty' in planner_state(diags)[1]
        goal = np.array([[0.0, 0.0], [0.2, 0.0], [0.3, 0.1]])
        pub.publish(make_path(goal, 'odom'))
        assert spin_until(executor, lambda: planner_state(diags)[0] == 'executing', timeout=30)
        assert spin_until(executor, lambda: planner_state(diags)[0] == 'succeeded',
                          timeout=120), planner_state(diags)
        spin_until(executor, lambda: False, timeout=1.0)
        p = odoms[-1].pose.pose.position
        err = np.hypot(p.x - goal[-1, 0], p.y - goal[-1, 1])
        length = 0.2 + np.hypot(0.1, 0.1)
        assert err < 1e-5 * length, err
        assert sim.interrupt()[0] == 0
        assert planner.interrupt()[0] == 0
    finally:
        node.destroy_node()
