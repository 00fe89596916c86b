"""Round trips of the message conversions.

Every *_to_msg read back by its *_from_msg (within a package, and across the planner-simulator
boundary the topics form), through CDR bytes too.
"""

from nav_msgs.msg import Odometry, Path
import numpy as np
import pytest
from rclpy.serialization import deserialize_message, serialize_message
from std_msgs.msg import Float64MultiArray
from trajectory_msgs.msg import JointTrajectory

from sphere_common.errors import PlanningError
from sphere_common.robot import RobotParams
from sphere_control import ros_conversions as planner
from sphere_control.planning import plan_waypoints
from sphere_sim import ros_conversions as sim
from sphere_sim.dynamics import rest_state
from sphere_sim.sensors import read_odometry

RNG = np.random.default_rng(13)


def _cdr(msg, kind):
    return deserialize_message(serialize_message(msg), kind)


def test_goal_to_msg_and_back_through_cdr():
    pts = RNG.uniform(-2, 2, (57, 2))
    q = np.array([0.5, 0.5, -0.5, 0.5])
    msg = planner.goal_to_msg(pts, 'odom', q, (12, 345))
    for goal in (planner.goal_from_msg(msg), planner.goal_from_cdr(serialize_message(msg))):
        np.testing.assert_array_equal(goal.points, pts)
        np.testing.assert_array_equal(goal.last_quat, q)
        assert goal.stamp == (12, 345) and goal.frame_id == 'odom'


def test_stamp_round_trip_to_the_nanosecond():
    for t in (0.0, 1e-9, 0.5, 12.345678901, 1.8e9 + 0.123456789):
        back = sim.seconds_from_stamp(sim.stamp_from_seconds(t))
        assert abs(back - t) <= max(1e-9, 2 * np.spacing(t)), (t, back)


def test_odometry_reading_round_trip_and_the_planners_view(sphere_robot: RobotParams):
    """Simulator reading -> message -> (CDR) -> the simulator's and the planner's readers."""
    y = rest_state(0.4, -0.3, (0.8, 0.36, 0.3, 0.3741657))
    y[6:9] = [0.3, -0.7, 0.2]
    for std in ((0.0, 0.0, 0.0), (0.002, 0.01, 0.05)):
        reading = read_odometry(sphere_robot, y, np.random.default_rng(3), std)
        msg = _cdr(sim.odometry_to_msg(reading, 7.25, 'odom', 'base_link'), Odometry)
        back, t = sim.odometry_from_msg(msg)
        assert t == 7.25
        for name in ('position', 'quat', 'velocity', 'omega'):
            np.testing.assert_allclose(getattr(back, name), getattr(reading, name), rtol=0,
                                       atol=1e-15)
        np.testing.assert_allclose(back.std, std, rtol=1e-12)
        seen = planner.odometry_from_msg(msg, received=1.0, now=99.0)
        np.testing.assert_array_equal(seen.xy, reading.position[:2])
        np.testing.assert_array_equal(seen.quat, reading.quat)
        np.testing.assert_array_equal(seen.omega, reading.omega)
        assert seen.t == 7.25 and seen.received == 1.0
        # the planner's reader of the raw bytes: the same measurement, field for field
        raw, stamp = planner.odometry_from_cdr(serialize_message(msg), received=1.0, now=99.0)
        assert stamp == 7.25 and _same(raw, seen)
    # a noiseless reading is the state's own: the centre above the contact point, |v| = R |Omega
    # horizontal| (no slip)
    exact = read_odometry(sphere_robot, y)
    np.testing.assert_allclose(exact.position, [0.4, -0.3, sphere_robot.radius])
    assert np.linalg.norm(exact.velocity) > 0


def _same(a, b) -> bool:
    for name in a.__dataclass_fields__:
        x, y = getattr(a, name), getattr(b, name)
        if isinstance(x, np.ndarray) or isinstance(y, np.ndarray):
            np.testing.assert_array_equal(x, y, err_msg=name)
        else:
            assert x == y, (name, x, y)
    return True


def test_odometry_cdr_reader_on_every_alignment():
    """Frame ids of every length mod 8 (all alignments), odd covariances, a stamp of 0."""
    rng = np.random.default_rng(17)
    for k in range(16):
        msg = Odometry()
        msg.header.frame_id, msg.child_frame_id = 'o' * k, 'b' * (3 * k % 11)
        msg.header.stamp.sec, msg.header.stamp.nanosec = (0, 0) if k == 3 else (k, 123456789)
        p, o = msg.pose.pose.position, msg.pose.pose.orientation
        p.x, p.y, p.z = rng.normal(size=3)
        o.w, o.x, o.y, o.z = rng.normal(size=4)
        t = msg.twist.twist
        t.linear.x, t.linear.y, t.linear.z = rng.normal(size=3)
        t.angular.x, t.angular.y, t.angular.z = rng.normal(size=3)
        msg.pose.covariance = list(rng.uniform(0, 1e-4, 36))
        msg.twist.covariance = list(rng.uniform(0, 1e-4, 36)) if k % 4 else [np.nan] * 36
        want = planner.odometry_from_msg(msg, received=2.0, now=5.0)
        got, stamp = planner.odometry_from_cdr(serialize_message(msg), received=2.0, now=5.0)
        assert _same(got, want) and stamp == planner.seconds_from_stamp(msg.header.stamp)
    with pytest.raises(PlanningError, match='odom'):
        planner.odometry_from_cdr(serialize_message(msg)[:100], 0.0, 0.0)


def test_planned_trajectory_read_by_the_simulator(sphere_robot):
    """The planner's JointTrajectory, as the simulator reads it: the same samples."""
    plan = plan_waypoints(np.array([[0.0, 0.0], [0.3, 0.1]]), sphere_robot)
    table = plan.sample(plan.times(0.01))
    msg = _cdr(planner.joint_trajectory_to_msg(table, ['r1', 'r2', 'r3'],
                                               sphere_robot.rotor_inertia, sphere_robot.N),
               JointTrajectory)
    t, w, dw = sim.trajectory_from_msg(msg.joint_names, ['r1', 'r2', 'r3'], msg.points,
                                       sphere_robot.rotor_speed_limit)
    np.testing.assert_allclose(t, table.t, atol=1e-9)
    np.testing.assert_allclose(w, table.rotor_speed, rtol=0, atol=1e-12)
    shuffled = sim.trajectory_from_msg(msg.joint_names, ['r3', 'r1', 'r2'], msg.points,
                                       sphere_robot.rotor_speed_limit)[1]
    np.testing.assert_array_equal(shuffled, w[:, [2, 0, 1]])
    assert dw.shape == w.shape


def test_joint_states_cdr_reader_equals_the_message_reader():
    """Names of every length and order, empty positions, a missing joint, a NaN speed."""
    from sensor_msgs.msg import JointState
    rng = np.random.default_rng(5)
    joints = ['rotor_1', 'rotor_2', 'rotor_3']
    read = 0
    for k in range(24):
        msg = JointState()
        msg.header.frame_id = 'f' * (k % 9)
        names = ['x' * (k % 5)] + joints + ['another_joint_' + 'y' * (k % 3)]
        order = rng.permutation(len(names))
        msg.name = [names[i] for i in order]
        if k % 6 == 5:
            msg.name = msg.name[:-2]                 # (one rotor may be missing)
        n = len(msg.name)
        msg.position = [] if k % 2 else list(rng.normal(size=n))
        msg.velocity = list(rng.normal(0, 300, n))
        if k % 7 == 3:
            msg.velocity[n // 2] = float('nan')
        msg.effort = list(rng.normal(size=n)) if k % 3 else []
        want = planner.rotor_speeds_from_msg(msg, joints)
        got = planner.rotor_speeds_from_cdr(serialize_message(msg), joints)
        if want is None:
            assert got is None, k
        else:
            np.testing.assert_array_equal(got, want)
            read += 1
    assert read > 12
    with pytest.raises(PlanningError, match='joint_states'):
        planner.rotor_speeds_from_cdr(serialize_message(msg)[:30], joints)


def test_commands_read_by_the_simulator():
    values = RNG.uniform(-500, 500, 3)
    msg = planner.command_to_msg(values)
    np.testing.assert_array_equal(sim.command_from_msg(msg.data, 3, 550.0, 'rotor speed'),
                                  values)


def test_serialized_commands_are_the_messages_cdr():
    """The planner's hand-packed command bytes decode (by rclpy) to the values, any length."""
    for n in (0, 1, 3, 4, 7):
        values = RNG.uniform(-500, 500, n)
        data = planner.command_cdr(values)
        msg = deserialize_message(data, Float64MultiArray)
        np.testing.assert_array_equal(msg.data, values)
        assert (msg.layout.dim, msg.layout.data_offset) == ([], 0)
        assert len(data) == len(serialize_message(planner.command_to_msg(values)))


def test_planned_path_and_pose_round_trips(sphere_robot):
    plan = plan_waypoints(np.array([[0.0, 0.0], [0.2, 0.2], [0.4, 0.0]]), sphere_robot)
    table = plan.sample(plan.times(0.05))
    start_ns = 12 * 10**9 + 345
    msg = _cdr(planner.planned_path_to_msg(table, 'odom', start_ns), Path)
    xy, q = planner.planned_path_from_msg(msg)
    np.testing.assert_array_equal(xy, table.position)
    np.testing.assert_array_equal(q, table.quat)
    # each pose carries its planned time: the plan's start + t, to the nanosecond
    stamps = [p.header.stamp.sec * 10**9 + p.header.stamp.nanosec for p in msg.poses]
    assert stamps == [start_ns + int(round(t * 1e9)) for t in table.t]
    assert (msg.header.stamp.sec, msg.header.stamp.nanosec) == (12, 345)
    xy0, q0 = planner.pose_from_msg(planner.pose_to_msg(np.array([1.5, -2.0]), q[3]))
    np.testing.assert_array_equal(xy0, [1.5, -2.0])
    np.testing.assert_array_equal(q0, q[3])


def test_the_time_of_a_serialized_clock():
    """The time of a serialized Clock, as the bridge and the planner's sim-time ticks read it.

    sphere_common.cdr.clock_ns against rclpy's serialization, and the simulator's clocks.
    """
    from rclpy.serialization import serialize_message
    from rosgraph_msgs.msg import Clock

    from sphere_common.cdr import clock_ns
    for sec, nanosec in ((0, 0), (1797326099, 244_000_001), (2**31 - 1, 999_999_999)):
        msg = Clock()
        msg.clock.sec, msg.clock.nanosec = sec, nanosec
        assert clock_ns(serialize_message(msg)) == sec * 10**9 + nanosec
    for t in (0.01, 2.5e-9, 12.34, 86400.999999999, 1.8e9 + 0.25):
        ns = clock_ns(serialize_message(Clock(clock=sim.stamp_from_seconds(t))))
        assert abs(ns * 1e-9 - t) <= 1e-9 + 4e-16 * t, (t, ns)     # (a double's spacing)
    assert clock_ns(b'\x00\x01\x00') is None
