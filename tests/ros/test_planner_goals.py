"""The planner node against a fake robot at rest (the test owns /clock and odom).

Bad goals are rejected with a specific message and no rotor motion, and the node still serves
the next good goal; losing odometry mid-maneuver aborts and ramps the rotors to zero.
"""

import time

from builtin_interfaces.msg import Time
from diagnostic_msgs.msg import DiagnosticArray
from nav_msgs.msg import Odometry, Path
import numpy as np
import pytest
import rclpy
from rclpy.qos import QoSProfile, ReliabilityPolicy
from rosgraph_msgs.msg import Clock
from std_msgs.msg import Float64MultiArray

from sphere_control.goal_node import make_path
from tests.ros.conftest import set_remote_parameters, spin_until


class FakeRobot:
    """Publishes /clock (5 ms steps) and odometry of a ball at rest at the origin."""

    def __init__(self, node):
        self.node, self.t, self.odom_on = node, 0.0, True
        self.clock = node.create_publisher(Clock, '/clock', 10)
        self.odom = node.create_publisher(Odometry, 'odom', QoSProfile(
            depth=10, reliability=ReliabilityPolicy.RELIABLE))
        self.diags, self.commands = [], []
        node.create_subscription(DiagnosticArray, '/diagnostics', self.diags.append, 100)
        node.create_subscription(Float64MultiArray, 'rotor_speed_controller/commands',
                                 lambda m: self.commands.append(list(m.data)), 1000)
        self.goal = node.create_publisher(Path, 'goal_path', QoSProfile(
            depth=1, reliability=ReliabilityPolicy.RELIABLE))
        node.create_timer(0.005, self.tick)

    def tick(self):
        self.t += 0.005
        stamp = Time(sec=int(self.t), nanosec=int(round((self.t % 1) * 1e9)) % 1000000000)
        self.clock.publish(Clock(clock=stamp))
        if self.odom_on:
            msg = Odometry()
            msg.header.stamp, msg.header.frame_id = stamp, 'odom'
            msg.child_frame_id = 'base_link'
            msg.pose.pose.orientation.w = 1.0
            self.odom.publish(msg)

    def values(self):
        for d in reversed(self.diags):
            for s in d.status:
                if s.name.endswith('sphere_planner'):
                    return {k.key: k.value for k in s.values}
        return {}

    def messages(self):
        return [s.message for d in self.diags for s in d.status
                if s.name.endswith('sphere_planner')]

    def state(self):
        for d in reversed(self.diags):
            for s in d.status:
                if s.name.endswith('sphere_planner'):
                    return {k.key: k.value for k in s.values}.get('state'), s.message
        return None, ''


def path_msg(points, frame='odom', quat=(1.0, 0.0, 0.0, 0.0)):
    msg = make_path(np.asarray(points, dtype=float).reshape(-1, 2), frame)
    if msg.poses:
        o = msg.poses[-1].pose.orientation
        o.w, o.x, o.y, o.z = quat
    return msg


BAD = [
    ('empty', [], {}, 'the path is empty'),
    ('one pose', [[0.0, 0.0]], {}, 'single point'),
    ('nan', [[0.0, 0.0], [float('nan'), 1.0]], {}, 'NaN or infinite'),
    ('inf', [[0.0, 0.0], [float('inf'), 1.0]], {}, 'NaN or infinite'),
    ('duplicates', [[0.0, 0.0], [0.0, 0.0], [0.0, 0.0]], {}, 'same point'),
    ('wrong frame', [[0.0, 0.0], [1.0, 0.0]], {'frame': 'map'}, "frame 'map'"),
    ('too short', [[0.0, 0.0], [0.01, 0.0]], {'quat': (0.0, 1.0, 0.0, 0.0)}, 'too short'),
    ('non-unit quaternion', [[0.0, 0.0], [1.0, 0.0]], {'quat': (1.0, 1.0, 0.0, 0.0)},
     'not a unit quaternion'),
]


@pytest.fixture
def fake(context, executor, processes):
    planner = processes('sphere_planner', '-p', 'use_sim_time:=true', '-p',
                        'final_orientation:=path', '-p', 'odom_timeout:=0.3')
    node = rclpy.create_node('fake_robot', context=context)
    executor.add_node(node)
    robot = FakeRobot(node)
    assert spin_until(executor, lambda: robot.goal.get_subscription_count() > 0
                      and robot.state()[0] == 'idle', timeout=60), planner.interrupt()[1]
    # the planner must have heard the odometry before a goal can be planned
    assert spin_until(executor, lambda: robot.values().get('odometry_received') == 'True',
                      timeout=30), planner.interrupt()[1]
    yield robot
    node.destroy_node()
    code, out = planner.interrupt()
    assert code == 0, out[-3000:]


def test_bad_goals_rejected_then_good_goal_served(fake, executor):
    """Each bad goal: state rejected, its reason, no rotor motion; then a good goal runs."""
    for name, points, extra, words in BAD:
        n_before = len(fake.diags)
        fake.goal.publish(path_msg(points, **extra))
        assert spin_until(executor, lambda: len(fake.diags) > n_before and
                          fake.state()[0] == 'rejected' and words in fake.state()[1],
                          timeout=20), (name, fake.state())
    assert all(not any(c) for c in fake.commands), 'rotors moved on a bad goal'
    # the largest goal max_waypoints accepts (100,000 poses) is served after them all
    big = np.stack([np.linspace(0, 1, 100000), np.zeros(100000)], 1)
    fake.goal.publish(path_msg(big))
    assert spin_until(executor, lambda: fake.state()[0] == 'executing', timeout=120), \
        fake.state()
    assert 'executing a 1.000 m plan' in fake.state()[1], fake.state()


def test_odometry_loss_aborts_and_ramps_to_zero(fake, executor):
    """No odometry while executing: aborted, said so, rotor commands ramp smoothly to zero."""
    fake.goal.publish(path_msg([[0.0, 0.0], [0.5, 0.0]]))
    assert spin_until(executor, lambda: fake.state()[0] == 'executing', timeout=20)
    assert spin_until(executor, lambda: len(fake.commands) > 50, timeout=20)
    fake.odom_on = False
    assert spin_until(executor, lambda: fake.state()[0] == 'aborted', timeout=20)
    assert 'no odometry' in fake.state()[1]
    ramp_start = len(fake.commands) - 1     # (before: the closed loop against a ball that
    #                                          never moves, which says nothing of the ramp)
    assert spin_until(executor, lambda: fake.commands and not any(fake.commands[-1]),
                      timeout=20)
    w = np.array(fake.commands[ramp_start:])
    steps = np.abs(np.diff(w, axis=0)).max(axis=1)
    assert steps.max() < 0.1 * np.abs(w).max(), 'a step in rotor speed'


def test_first_command_samples_the_plan_at_its_start(fake, executor):
    """A 20,000-pose goal takes a while to plan.

    The plan starts when it is ready, so the first streamed command is the plan's start (rest: zero
    rotor speeds), not a point as far into the plan as planning took (open loop: the commands are
    the plan's samples).
    """
    result = set_remote_parameters(fake.node, executor, '/sphere_planner',
                                   {'mode': 'open_loop'})
    assert result[0].successful, result[0].reason
    s = np.linspace(0.0, 1.0, 20000)
    fake.goal.publish(path_msg(np.stack([s, 0.2 * np.sin(3 * s)], 1)))
    assert spin_until(executor, lambda: len(fake.commands) >= 3, timeout=120), fake.state()
    first = np.abs(fake.commands[0]).max()
    assert first < 1e-9, fake.commands[:3]
    assert np.abs(fake.commands[2]).max() > first


def test_newer_goal_supersedes_the_one_being_planned(fake, executor):
    """A 100,000-pose goal, then at once a 0.5 m goal.

    The short goal is executed and the long one never is; the planner reports 'planning' meanwhile.
    """
    s = np.linspace(0.0, 1.0, 100000)
    fake.goal.publish(path_msg(np.stack([2.0 * s, 0.3 * np.sin(5 * s)], 1)))
    fake.goal.publish(path_msg([[0.0, 0.0], [0.5, 0.0]], quat=(1.0, 0.0, 0.0, 0.0)))
    assert spin_until(executor, lambda: fake.state()[0] == 'executing', timeout=120), \
        fake.state()
    executing = [m for m in fake.messages() if m.startswith('executing')]
    assert executing and all('0.500 m plan' in m for m in executing), executing
    assert any(m.startswith('planning a goal of 2 poses') for m in fake.messages())


def test_the_latched_planned_path_is_the_latest_plans(context):
    """Two plans started one after the other: planned_path ends with the second's.

    The first plan's messages take long to publish (a 100 m plan, and a publisher made slow
    here); the second's are small. Published from one thread in the order the plans started,
    the latched message a late subscriber gets is the second plan's (with a thread per plan,
    the first plan's path went out after the second's).
    """
    from sphere_control.execution import Run
    from sphere_control.goal_executor import PlanStarted
    from sphere_control.planner_node import PlannerNode
    from sphere_control.planning import plan_waypoints
    node = PlannerNode(context=context)
    published = []

    class SlowPath:
        def publish(self, msg):
            if len(msg.poses) > 1000:
                time.sleep(0.5)
            published.append(msg)
    try:
        robot = node.goal_settings().robot
        long_plan = plan_waypoints(np.array([[0.0, 0.0], [100.0, 0.0]]), robot)
        short_plan = plan_waypoints(np.array([[0.0, 0.0], [0.2, 0.0]]), robot)
        node.path_pub = SlowPath()
        for k, plan in enumerate((long_plan, short_plan)):
            node.start_plan(PlanStarted(None, Run(plan, plan.sample(
                np.array([plan.duration])).position[0], float(k)), None))
        deadline = time.monotonic() + 60.0
        while not any(abs(m.poses[-1].pose.position.x - 0.2) < 1e-9 for m in published) \
                and time.monotonic() < deadline:
            time.sleep(0.01)
        node.plan_publisher.close(timeout=60.0)       # (after the job it runs, if any)
        assert published, 'nothing published'
        last = published[-1]
        assert abs(last.poses[-1].pose.position.x - 0.2) < 1e-9, len(last.poses)
        assert (last.header.stamp.sec, last.header.stamp.nanosec) == (1, 0)
    finally:
        node.destroy_node()
