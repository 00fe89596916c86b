"""No parameter set is acknowledged and ignored.

For every node, every parameter is either read-only (a set is refused with the reason) or has a
check here that sets a valid new value and observes its effect on what the node does next. A
writable parameter added to a table without such a check fails
:func:`test_every_writable_parameter_has_an_effect_check`.
"""

import time

import numpy as np
import pytest
from rclpy.parameter import Parameter

from sphere_common.param_table import ParamSpec
from sphere_control.feedback import Measurement
from sphere_control.planner_node import PlannerNode
from sphere_control.planner_params import PLANNER_TABLE
from sphere_harness.closed_loop import PATH
from sphere_log.log_params import RECORDER_TABLE, REPLAY_TABLE
from sphere_sim.sim_node import SimNode, WALL_TICK
from sphere_sim.sim_params import SIM_TABLE

WALL = 1.8e9


def set_ok(node, name, value):
    result = node.set_parameters([Parameter(name, value=value)])[0]
    assert result.successful, (name, result.reason)


class Published:
    """Stands in for a publisher: keeps what the node publishes."""

    def __init__(self):
        self.messages = []

    def publish(self, msg):
        self.messages.append(msg)


# -- planner ------------------------------------------------------------------------------
def _goal(node):
    return node.goal_settings()


PLANNER_CHECKS = {
    'final_orientation': ('path', lambda n: _goal(n).orientation_required),
    'duration': (30.0, lambda n: _goal(n).options.duration == 30.0),
    'ball_curve': ('great_circle', lambda n: _goal(n).options.ball_curve == 'great_circle'),
    'path_mode': ('corners', lambda n: _goal(n).options.path_mode == 'corners'),
    'corner_angle_deg': (45.0, lambda n: abs(_goal(n).options.corner_angle - np.pi / 4) < 1e-12),
    'profile': ('sin2', lambda n: _goal(n).options.profile == 'sin2'),
    'orientation_method': ('wound', lambda n: _goal(n).options.orientation_method == 'wound'),
    'motor_law': ('paper', lambda n: _goal(n).options.motor_law == 'paper'),
    'trajectory_rate_hz': (250.0, lambda n: _goal(n).trajectory_rate == 250.0),
    'max_waypoints': (3, lambda n: _rejected_long_goal(n)),
    'mode': ('open_loop', lambda n: _goal(n).feedback is None),
    'feedback.position_gain': (5.0, lambda n: _goal(n).feedback.gains.position == 5.0),
    'feedback.integral_gain': (0.5, lambda n: _goal(n).feedback.gains.integral == 0.5),
    'feedback.heading_gain': (1.5, lambda n: _goal(n).feedback.gains.heading == 1.5),
    'feedback.max_correction': (0.1, lambda n: _goal(n).feedback.gains.max_correction == 0.1),
    'feedback.orientation_gain': (0.5, lambda n: _goal(n).feedback.gains.orientation == 0.5),
    'feedback.rotor_time_constant': (
        0.02, lambda n: _goal(n).feedback.gains.rotor_time_constant == 0.02),
    'orientation_tolerance_deg': (5.0, lambda n: abs(
        _goal(n).feedback.orientation_tolerance - np.radians(5.0)) < 1e-12),
    'settle_time': (7.0, lambda n: _goal(n).feedback.settle_time == 7.0),
    'goal_tolerance': (0.002, lambda n: _goal(n).feedback.tolerance == 0.002),
    'odom_timeout': (0.25, lambda n: _odometry_loss_message(n, 0.25)),
    'follow_odometry_clock': (False, lambda n: _clock_refused(n)),
    'clock_tolerance': (1e10, lambda n: _clock_accepted(n)),
}


def _rejected_long_goal(node):
    from sphere_control.goal_node import make_path
    from sphere_control.ros_conversions import goal_from_msg
    node.goals.on_odometry(_at_rest(time.monotonic()))
    record = node.on_goal(goal_from_msg(make_path(PATH, 'odom')))
    return record.state == 'rejected' and 'max_waypoints = 3' in record.message


def _at_rest(received):
    return Measurement(0.0, PATH[0], np.array([1.0, 0, 0, 0]), np.zeros(3), None, 0.0, 0.0, 0.0,
                       received)


def _odometry_loss_message(node, timeout):
    """Start a plan and let no odometry arrive for longer than the timeout after its start."""
    from sphere_control.goal_node import make_path
    from sphere_control.goal_executor import GoalExecutor
    from sphere_control.ros_conversions import goal_from_msg
    node.goals = GoalExecutor(node.worker, node.goal_settings)     # (no goal of a check before)
    node.goals.on_odometry(_at_rest(time.monotonic()))
    record = node.on_goal(goal_from_msg(make_path(PATH, 'odom')))
    deadline = time.monotonic() + 60
    while record.state == 'planning' and time.monotonic() < deadline:
        time.sleep(0.01)
        node.on_plan_ready()
    assert record.state == 'executing', record.message
    time.sleep(timeout + 0.1)
    node.check_odometry()
    return record.state == 'aborted' and f'odom_timeout {timeout:g} s' in record.message


def _clock_refused(node):
    """Planner on wall time, sim-time odometry and a /clock publisher.

    It follows /clock, or (not following) refuses.
    """
    from rosgraph_msgs.msg import Clock
    if not hasattr(node, 'test_clock_pub'):
        node.test_clock_pub = node.create_publisher(Clock, '/clock', 1)
    set_ok(node, 'use_sim_time', False)
    node.check_time_base(12.0)
    return _goal_refused_by_the_clock(node) and not node.get_parameter('use_sim_time').value


def _clock_accepted(node):
    node.check_time_base(12.0)
    return not _goal_refused_by_the_clock(node)


def _goal_refused_by_the_clock(node):
    """Say whether a goal sent from rest is rejected for a clock mismatch (the behaviour)."""
    from sphere_control.goal_node import make_path
    from sphere_control.ros_conversions import goal_from_msg
    node.goals.on_odometry(_at_rest(time.monotonic()))
    record = node.on_goal(goal_from_msg(make_path(PATH, 'odom')))
    node.goals.cancel(record.goal_id, node.now_s())
    return record.state == 'rejected' and 'clock mismatch' in record.message


# -- simulator ----------------------------------------------------------------------------
def _after_tick(node):
    t0 = node.sim.t
    node.on_tick()
    return node.sim.t - t0


def _odometry(node):
    node.odom_pub = Published()
    node.next_publish = 0.0
    node.publish()
    return node.odom_pub.messages[-1]


def _markers_after(node, rate):
    node.next_marker = 0.0
    node.publish()
    return abs(node.next_marker - node.sim.t - 1.0 / rate) < 1e-12


def _pushed(node):
    node.on_tick()
    return np.hypot(*node.sim.y[6:8]) > 0.1 and node.sim.applied_pushes == [] and \
        node.get_parameter('pushes').value


def _reset_to(node, index, value):
    node.sim.reset()
    return abs(node.sim.y[index] - value) < 1e-12


SIM_CHECKS = {
    'publish_rate_hz': (25.0, lambda n: abs(_next_publish(n) - 1 / 25.0) < 1e-12),
    'marker_rate_hz': (2.0, lambda n: _markers_after(n, 2.0)),
    'real_time_factor': (3.0, lambda n: abs(_after_tick(n) - 3.0 * WALL_TICK) < 1e-6),
    'clock_rate_hz': (20.0, lambda n: abs(_next_clock(n) - 1 / 20.0) < 1e-12),
    'command_timeout': (2.5, lambda n: n.sim.settings.command_timeout == 2.5),
    'stop_ramp_time': (0.4, lambda n: n.sim.settings.stop_ramp_time == 0.4),
    'initial_x': (0.7, lambda n: _reset_to(n, 0, 0.7)),
    'initial_y': (-0.3, lambda n: _reset_to(n, 1, -0.3)),
    'initial_orientation': ([0.0, 1.0, 0.0, 0.0], lambda n: _reset_to(n, 3, 1.0)),
    'rolling_resistance': (0.02, lambda n: n.sim.floor.rolling_resistance == 0.02),
    'spin_resistance': (0.01, lambda n: n.sim.floor.spin_resistance == 0.01),
    'bearing_friction': (0.001, lambda n: n.sim.floor.bearing_friction == 0.001),
    'odom_noise_position': (0.01, lambda n: abs(_odometry(n).pose.covariance[0] - 1e-4) < 1e-15),
    'odom_noise_angle': (0.1, lambda n: abs(_odometry(n).pose.covariance[21] - 0.01) < 1e-15),
    'odom_noise_twist': (0.2, lambda n: abs(_odometry(n).twist.covariance[0] - 0.04) < 1e-15),
    'noise_seed': (123, lambda n: n.rng.normal() == np.random.default_rng(123).normal()),
    'pushes': ([0.0, 2.0, 0.0], lambda n: _pushed(n)),
}


def _next_publish(node):
    node.next_publish = 0.0
    node.publish()
    return node.next_publish - node.sim.t


def _next_clock(node):
    node.next_clock = 0.0
    node.publish()
    return node.next_clock - node.sim.t


# -- recorder -----------------------------------------------------------------------------
RECORDER_CHECKS = {
    'max_bag_size': (123456, lambda n: n.writer.max_bag_size == 123456),
    'max_bag_duration': (2.5, lambda n: n.writer.max_bag_duration_ns == 2_500_000_000),
}

TABLES = {'planner': (PLANNER_TABLE, PLANNER_CHECKS), 'sim': (SIM_TABLE, SIM_CHECKS),
          'recorder': (RECORDER_TABLE, RECORDER_CHECKS), 'replay': (REPLAY_TABLE, {})}


def writable(table: tuple[ParamSpec, ...]) -> set[str]:
    return {s.name for s in table if not s.read_only}


@pytest.mark.parametrize('name', sorted(TABLES))
def test_every_writable_parameter_has_an_effect_check(name):
    """Each node's writable parameters are exactly those with an effect check below."""
    table, checks = TABLES[name]
    assert writable(table) == set(checks), name


def make_node(name, context, tmp_path):
    if name == 'planner':
        return PlannerNode(context=context)
    if name == 'sim':
        return SimNode(context=context)
    if name == 'recorder':
        from sphere_log.recorder_node import RecorderNode
        return RecorderNode(context=context, parameter_overrides=[
            Parameter('output', value=str(tmp_path / 'bag'))])
    from sphere_log.bag import qos
    from sphere_log.bag.writer import BagWriter, Topic
    from sphere_log.replay_node import ReplayNode
    from sphere_log.schema import definition
    writer = BagWriter(tmp_path / 'play')
    writer.add_topic(Topic('/x', 'std_msgs/msg/Float64MultiArray',
                           definition('std_msgs/msg/Float64MultiArray'),
                           qos.to_yaml([qos.profile()])))
    writer.close()
    return ReplayNode(context=context, parameter_overrides=[
        Parameter('bag', value=str(tmp_path / 'play')),
        Parameter('wait_for_subscribers', value=0.0), Parameter('delay', value=60.0)])


CASES = [(node, spec.name) for node, (table, _) in TABLES.items() for spec in table]


@pytest.mark.parametrize('node_name, param', CASES, ids=[f'{n}:{p}' for n, p in CASES])
def test_set_is_refused_or_takes_effect(node_name, param, context, tmp_path):
    """A read-only parameter refuses a set with the reason.

    A writable one, set to a valid new value, changes what the node does.
    """
    table, checks = TABLES[node_name]
    spec = next(s for s in table if s.name == param)
    node = make_node(node_name, context, tmp_path)
    try:
        if spec.read_only:
            value = list(spec.default) if isinstance(spec.default, tuple) else spec.default
            result = node.set_parameters([Parameter(param, value=value)])[0]
            assert not result.successful and 'read-only' in result.reason, result
            return
        value, effect = checks[param]
        assert not effect(node), f'{param}: the effect holds before the set'
        set_ok(node, param, value)
        assert effect(node), f'{param}: set to {value!r} but nothing changed'
    finally:
        if node_name in ('replay', 'recorder'):
            node.on_shutdown()
        node.destroy_node()
