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
from sphere_sim.dynamics import P_DAMPING
from sphere_sim.sim_node import SimNode, WALL_TICK
from sphere_sim.sim_params import SIM_TABLE

WALL = 1.8e9
Q0 = np.array([1.0, 0.0, 0.0, 0.0])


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
# Each check observes what the node does: the plan it makes for a goal, the commands its closed
# loop sends for a measurement off the plan, how a goal ends, a message it publishes; compared
# with a planner left at its defaults, it must differ after the set and not before.
CORNERED = np.array([[0.0, 0.0], [0.4, 0.0], [0.4, 0.35]])   # a corner of 90 degrees
BENT = np.array([[0.0, 0.0], [0.4, 0.0], [0.7, 0.11]])        # a bend of 20 degrees
Q_REQUIRED = np.array([np.cos(0.6), 0.3 * np.sin(0.6), 0.0, np.sqrt(0.91) * np.sin(0.6)])


def _baseline(node):
    """Return a planner of the same context left at its defaults (made once per node)."""
    if not hasattr(node, 'test_baseline'):
        node.test_baseline = PlannerNode(context=node.context)
    return node.test_baseline


def _executor(node, points=CORNERED, quat=None, own_lead_in=False):
    """Return (executor, record, worker): a goal planned from rest with the node's settings.

    The goal is planned whole (lead_in off: the other parameters act on the whole plan),
    unless ``own_lead_in``: then as the node's lead_in says.
    """
    from dataclasses import replace
    from sphere_control.goal_executor import GoalExecutor, GoalPath
    from sphere_harness.workers import FakeWorker
    worker = FakeWorker()
    goals = GoalExecutor(worker, node.goal_settings if own_lead_in
                         else lambda: replace(node.goal_settings(), lead_in=False))
    goals.on_odometry(_at_rest(0.0))
    record = goals.on_goal(GoalPath('odom', points, Q0 if quat is None else quat), 0.0,
                           'action', quat is not None)
    goals.on_plan_ready(*worker.run(), 0.0, 0.0)
    assert record.state == 'executing', record.message
    return goals, record, worker


def _plan(node, quat=None, points=CORNERED):
    """Return the plan's rotor speeds every 10 ms and its duration."""
    plan = _executor(node, points, quat)[1].run.plan
    return plan.duration, plan.sample(plan.times(0.01)).rotor_speed


def _changes_plan(node, quat=None, points=CORNERED):
    (d1, w1), (d0, w0) = _plan(node, quat, points), _plan(_baseline(node), quat, points)
    return d1 != d0 or w1.shape != w0.shape or not np.array_equal(w1, w0)


def _changes_rounding(node):
    """Return whether the node's rounded plan differs from a rounded one at the defaults.

    (corner_tolerance acts in path mode rounded only: both planners are put in it.)
    """
    if not hasattr(node, 'test_rounded'):
        node.test_rounded = PlannerNode(context=node.context, parameter_overrides=[
            Parameter('path_mode', value='rounded')])
    set_ok(node, 'path_mode', 'rounded')
    (d1, w1), (d0, w0) = _plan(node), _plan(node.test_rounded)
    return d1 != d0 or w1.shape != w0.shape or not np.array_equal(w1, w0)


def _commands(node, quat=None, offset=(0.0, 0.01), turn=0.2, ticks=5):
    """Return the closed loop's commands for a ball beside and turned off its plan.

    ``offset`` [m] (1 cm: the position correction stays below max_correction), ``turn`` [rad]
    about the vertical.
    """
    from sphere_common.rotations import quat_multiply, rotvec_to_quat
    goals, record, _ = _executor(node, quat=quat)
    out = []
    for k in range(ticks):
        t = 0.3 + 0.01 * k
        tab = record.run.plan.sample(np.array([t]))
        q = quat_multiply(rotvec_to_quat([0.0, 0.0, turn]), tab.quat[0])
        goals.on_odometry(Measurement(t, tab.position[0] + offset, q, tab.omega[0], None, 1.0,
                                      0.0, 0.0, t))
        goals.on_rotor_speeds(tab.rotor_speed[0])
        out.append(np.concatenate(goals.tick(t, t, 0.0)))
    return np.array(out)


def _changes_commands(node, quat=None, offset=(0.0, 0.01)):
    return not np.array_equal(_commands(node, quat, offset),
                              _commands(_baseline(node), quat, offset))


def _end(node, xy_error=0.0, angle_error=0.0, after=None):
    """Return how a goal with a required orientation ends (state, message).

    With ``after``: its state that long [s] past the plan's end. The fake ball is at rest,
    ``xy_error`` [m] and ``angle_error`` [deg] off the goal.
    """
    from sphere_common.rotations import quat_multiply, rotvec_to_quat
    goals, record, worker = _executor(node, quat=Q_REQUIRED)
    end = record.run.plan.duration
    q = quat_multiply(rotvec_to_quat([0.0, np.radians(angle_error), 0.0]), Q_REQUIRED)
    xy = CORNERED[-1] + [xy_error, 0.0]
    t = end
    while record.state == 'executing' and t < end + (after if after else 60.0):
        goals.on_odometry(Measurement(t, xy, q, np.zeros(3), None, 0.0, 0.0, 0.0, t))
        goals.tick(t, t, 0.0)
        t += 0.01
    return record.state, record.message


def _trajectory_rate(node):
    """Return the time between the points of the timed plan the node publishes (open loop)."""
    from sphere_control.goal_executor import PlanStarted
    set_ok(node, 'mode', 'open_loop')
    published = Published()
    node.traj_pub, node.path_pub, node.trace_pub = published, Published(), Published()
    goals, _, _ = _executor(node)
    started = next(e for e in goals.events() if isinstance(e, PlanStarted))
    node.publish_plan(started.run.plan, started.trajectory_rate, 0.01, 'odom', 0)
    step = published.messages[-1].points[1].time_from_start
    return step.sec + 1e-9 * step.nanosec


def _inertia_off_is_quiet(node):
    """Say whether a precise estimate 10 % off the config's inertia goes without a warning."""
    from sphere_control.estimation import BallInertia
    from sphere_control.goal_executor import GoalExecutor, Log
    from sphere_harness.workers import FakeWorker
    goals = GoalExecutor(FakeWorker(), node.goal_settings)
    robot = node.goal_settings().robot
    inertia = 1.1 * np.array(robot.inertia)
    goals.on_ball_estimate(BallInertia(inertia, 1.1 * robot.D, np.zeros(3), np.zeros(2),
                                       1e-4 * inertia, 1e-4 * robot.D, np.zeros(3),
                                       np.zeros(2), 0.0, 100))
    return not any(isinstance(e, Log) and 'ball inertia estimated' in e.text
                   for e in goals.events())


def _update_continues(node, shift=0.0):
    """Say whether CORNERED re-sent after 0.3 s of its plan continues it.

    From where the plan has the ball, its last leg moved sideways by ``shift`` [m].
    """
    from sphere_control.goal_executor import GoalPath
    goals, record, _ = _executor(node)
    t = 0.3
    tab = record.run.plan.sample(np.array([t]))
    goals.on_odometry(Measurement(t, tab.position[0], tab.quat[0], tab.omega[0], None, 1.0,
                                  0.0, 0.0, t))
    goals.tick(t, t, 0.0)
    points = np.vstack([tab.position[0], CORNERED[1:]]) + [[0.0, 0.0], [shift, 0.0],
                                                           [shift, 0.0]]
    points[-1] = CORNERED[-1]
    new = goals.on_goal(GoalPath('odom', points, Q0), t, 'action', False)
    return new.state == 'executing'


PLANNER_CHECKS = {
    'final_orientation': ('path', lambda n: _topic_goal_requires_orientation(n)),
    'duration': (30.0, lambda n: abs(_plan(n)[0] - 30.0) < 1e-9),
    'ball_curve': ('great_circle', _changes_plan),
    'path_mode': ('corners', lambda n: _changes_plan(n, points=BENT)),
    'corner_angle_deg': (120.0, _changes_plan),
    'corner_tolerance': (0.05, _changes_rounding),
    'profile': ('sin2', _changes_plan),
    'orientation_method': ('wound', lambda n: _changes_plan(n, Q_REQUIRED)),
    'motor_law': ('paper', _changes_commands),
    'trajectory_rate_hz': (250.0, lambda n: abs(_trajectory_rate(n) - 1 / 250.0) < 1e-9),
    'max_waypoints': (3, lambda n: _rejected_long_goal(n)),
    'mode': ('open_loop', lambda n: _executor(n)[0].execution.tracker is None),
    'feedback.position_gain': (5.0, _changes_commands),
    'feedback.integral_gain': (0.5, _changes_commands),
    'feedback.heading_gain': (1.5, _changes_commands),
    'feedback.max_correction': (0.1, lambda n: _changes_commands(n, offset=(0.0, 0.1))),
    'feedback.orientation_gain': (0.5, lambda n: _changes_commands(n, Q_REQUIRED)),
    'feedback.rotor_time_constant': (0.02, _changes_commands),
    'feedback.rotor_delay': (0.02, _changes_commands),
    'feedback.inertia_tolerance': (0.2, _inertia_off_is_quiet),
    'feedback.reserve': (0.4, lambda n: _plan(n)[0] > _plan(_baseline(n))[0]),
    'orientation_tolerance_deg': (5.0, lambda n: _end(n, angle_error=2.0)[0] == 'succeeded'),
    'settle_time': (7.0, lambda n: _end(n, xy_error=0.01, after=5.0)[0] == 'executing'),
    # (held still 3 mm off: within 5 mm it succeeds, within 2 mm a correction is planned)
    'goal_tolerance': (0.002, lambda n: _end(n, xy_error=0.003, after=5.0)[0] != 'succeeded'),
    'odom_timeout': (0.25, lambda n: _odometry_loss_message(n, 0.25)),
    'follow_odometry_clock': (False, lambda n: _clock_refused(n)),
    'clock_tolerance': (1e10, lambda n: _clock_accepted(n)),
    # (a re-sent path continues the running plan by default; stop, and it stops the ball)
    'goal_update': ('stop', lambda n: not _update_continues(n)
                    and _update_continues(_baseline(n))),
    # (its corner moved 1 cm: continued within 2 cm, not within 5 mm)
    'goal_update_tolerance': (0.005, lambda n: not _update_continues(n, 0.01)
                              and _update_continues(_baseline(n), 0.01)),
    # (by default a goal from rest starts with a lead-in of its first piece; off: whole)
    'lead_in': (False, lambda n: _executor(n, own_lead_in=True)[1].lead_in is None
                and _executor(_baseline(n), own_lead_in=True)[1].lead_in is not None),
    # (a rotor that stays at rest while told to accelerate: declared failed by default)
    'rotor_monitor': (False, lambda n: not _declares_stuck(n)),
    'rotor_fault_threshold': (1000.0, lambda n: not _declares_stuck(n)),
    # (the node's next goal is planned for the two other rotors: rotor 2 planned at rest)
    'dead_rotor': (2, lambda n: _plans_with_two(n, 1)),
}


def _declares_stuck(node):
    """Say whether the node's executor declares a rotor failed that does not follow.

    Rotor 1 is told to accelerate at 500 rad/s^2 and reports zero for 0.8 s.
    """
    from sphere_control.goal_executor import GoalExecutor
    node.goals = GoalExecutor(node.worker, node.goal_settings)
    node.apply_rotor_settings()
    node.goals.execution.feedback = node.goal_settings().feedback     # (in closed loop)
    for k in range(40):
        t = 0.02 * k
        node.goals._sent.append((t, np.array([500.0 * t, 0.0, 0.0])))
        node.goals.on_rotor_speeds(np.zeros(3), t)
    return node.goals._failure_due is not None


def _plans_with_two(node, rotor):
    """Say whether the node plans its next goal with ``rotor`` at rest (two-rotor mode)."""
    from sphere_control.goal_executor import GoalExecutor, GoalPath
    node.goals = GoalExecutor(node.worker, node.goal_settings)     # (no goal of a check before)
    node.apply_rotor_settings()
    node.goals.on_odometry(_at_rest(time.monotonic()))
    record = node.goals.on_goal(GoalPath('odom', CORNERED, Q0), node.now_s())
    deadline = time.monotonic() + 60
    while record.state == 'planning' and time.monotonic() < deadline:
        time.sleep(0.01)
        node.on_plan_ready()
    assert record.state == 'executing', record.message
    speeds = record.run.plan.sample(record.run.plan.times(0.01)).rotor_speed
    node.goals.cancel(record.goal_id, node.now_s())
    return bool(np.abs(speeds[:, rotor]).max() < 1e-9)


def _topic_goal_requires_orientation(node):
    from sphere_control.goal_node import make_path
    from sphere_control.ros_conversions import goal_from_msg
    node.goals.on_odometry(_at_rest(time.monotonic()))
    record = node.on_goal(goal_from_msg(make_path(CORNERED, 'odom', tuple(Q_REQUIRED))))
    node.goals.cancel(record.goal_id, node.now_s())
    return record.quat is not None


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
    """Start a plan; its odometry then stops: aborted after the new timeout, not before.

    The watchdog is given the steady clock's readings (0.8 and 1.2 of the timeout after the
    last odometry) instead of waiting for them, with the timeout the node reads.
    """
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
    last = time.monotonic()
    node.goals.on_odometry(_at_rest(last))
    node.goals.watchdog(node.now_s(), last + 0.8 * timeout, node.param('odom_timeout'))
    before = record.state
    node.goals.watchdog(node.now_s(), last + 1.2 * timeout, node.param('odom_timeout'))
    return before == 'executing' and record.state == 'aborted' \
        and 'no odometry' in record.message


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


HELD = np.array([80.0, -40.0, 60.0])     # rotor speeds [rad/s] the checks command


def _stale_after(node, seconds):
    """Say whether the rotors are stale ``seconds`` of sim time after one command."""
    node.sim.reset()
    node.sim.command_speeds(HELD)
    node.sim.advance(seconds)
    return node.sim.stale


def _rotors_stopped_after(node, seconds):
    """Say whether the rotors are at rest ``seconds`` after one command (timeout 0.5 s)."""
    _stale_after(node, seconds)
    return bool(np.all(node.sim.y[12:15] == 0.0))


def _momentum_change(node):
    """Return the change of M (fixed axes) over 0.3 s of rolling with held rotor speeds."""
    from sphere_sim.dynamics import momentum_fixed
    node.sim.reset()
    node.sim.command_speeds(HELD)
    m0 = momentum_fixed(node.sim.robot, node.sim.y)
    node.sim.advance(0.3)
    return momentum_fixed(node.sim.robot, node.sim.y) - m0


def _markers_after(node, rate):
    node.next_marker = 0.0
    node.publish()
    return abs(node.next_marker - node.sim.t - 1.0 / rate) < 1e-12


def _pushed(node):
    node.on_tick()
    return np.hypot(*node.sim.y[6:8]) > 0.1 and node.sim.applied_pushes == [] and \
        node.get_parameter('pushes').value


def _rotor_stuck(node, rotor):
    """Say whether ``rotor`` stays at rest while commanded (and the others follow)."""
    node.sim.command_speeds(HELD)
    node.sim.advance(0.05)
    return node.sim.y[12 + rotor] == 0.0 and \
        all(node.sim.y[12 + k] == HELD[k] for k in range(3) if k != rotor)


def _reset_to(node, index, value):
    node.sim.reset()
    return abs(node.sim.y[index] - value) < 1e-12


def _waits_for_commands(node, wall):
    """Say whether sim time stopped by the lockstep still waits after ``wall`` seconds."""
    from sphere_sim.lockstep import Lockstep
    # (the config runs free and lockstep_period is read-only: the node's lockstep is set up)
    node.lockstep = Lockstep(0.01, node.lockstep.timeout, until=node.sim.t + node.sim.carry)
    node.tick_sim = 0.002
    return node._lockstep_limit(100.0) == 0.0 and node._lockstep_limit(100.0 + wall) == 0.0


SIM_CHECKS = {
    'publish_rate_hz': (25.0, lambda n: abs(_next_publish(n) - 1 / 25.0) < 1e-12),
    'marker_rate_hz': (2.0, lambda n: _markers_after(n, 2.0)),
    'real_time_factor': (3.0, lambda n: abs(_after_tick(n) - 3.0 * WALL_TICK) < 1e-6),
    'clock_rate_hz': (20.0, lambda n: abs(_next_clock(n) - 1 / 20.0) < 1e-12),
    'command_timeout': (2.5, lambda n: not _stale_after(n, 1.0)),
    'stop_ramp_time': (0.4, lambda n: _rotors_stopped_after(n, 0.5 + 0.5)),
    'initial_x': (0.7, lambda n: _reset_to(n, 0, 0.7)),
    'initial_y': (-0.3, lambda n: _reset_to(n, 1, -0.3)),
    'initial_orientation': ([0.0, 1.0, 0.0, 0.0], lambda n: _reset_to(n, 3, 1.0)),
    'rolling_resistance': (0.02, lambda n: np.abs(_momentum_change(n)[:2]).max() > 1e-6),
    'spin_resistance': (0.01, lambda n: abs(_momentum_change(n)[2]) > 1e-6),
    # (in voltage input only: the speed-driven simulator of the config prescribes the rotor
    # speeds; the check reads the damping c_v + b the integrator's kernel is given)
    'bearing_friction': (0.001, lambda n: abs(
        n.sim.model.params[P_DAMPING] - n.sim.robot.c_v - 0.001) < 1e-15),
    'odom_noise_position': (0.01, lambda n: abs(_odometry(n).pose.covariance[0] - 1e-4) < 1e-15),
    'odom_noise_angle': (0.1, lambda n: abs(_odometry(n).pose.covariance[21] - 0.01) < 1e-15),
    'odom_noise_twist': (0.2, lambda n: abs(_odometry(n).twist.covariance[0] - 0.04) < 1e-15),
    'noise_seed': (123, lambda n: n.rng.normal() == np.random.default_rng(123).normal()),
    'pushes': ([0.0, 2.0, 0.0], lambda n: _pushed(n)),
    'rotor_faults': (['2 stuck 0'], lambda n: _rotor_stuck(n, 1)),
    'lockstep_timeout': (2.5, lambda n: _waits_for_commands(n, 2.4)
                         and not _waits_for_commands(n, 2.6)),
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
    # (the writer's own thread writes; that it splits at these is test_recorder's
    # test_split_by_size_and_duration, over ROS: here, that a set reaches the writer)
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
        for other in ('test_baseline', 'test_rounded'):
            if hasattr(node, other):
                getattr(node, other).destroy_node()
        node.destroy_node()
