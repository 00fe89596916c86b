"""The simulator node: commands in, odometry out; bad commands; the watchdog."""

from diagnostic_msgs.msg import DiagnosticArray
from nav_msgs.msg import Odometry
import numpy as np
import rclpy
from rclpy.parameter import Parameter
from rclpy.qos import QoSProfile, ReliabilityPolicy
from std_msgs.msg import Float64MultiArray

from sphere_common.rotations import quat_to_matrix
from sphere_sim.sim_node import SimNode
from tests.ros.conftest import spin_until


def make_sim(context, **overrides):
    params = [Parameter('real_time_factor', value=5.0), Parameter('command_timeout', value=0.3),
              Parameter('stop_ramp_time', value=0.2)]
    params += [Parameter(k, value=v) for k, v in overrides.items()]
    return SimNode(context=context, parameter_overrides=params)


def test_commands_move_the_ball_and_odometry_follows_conventions(context, executor):
    """A speed command rolls the ball.

    Odom has frames odom/base_link, twist in base_link, small non-zero covariances; stale commands
    ramp the rotors to zero and the ball stops; bad commands are rejected and reported.
    """
    sim = make_sim(context)
    probe = rclpy.create_node('probe', context=context)
    executor.add_node(sim)
    executor.add_node(probe)
    odoms, diags = [], []
    probe.create_subscription(Odometry, 'odom', odoms.append,
                              QoSProfile(depth=50, reliability=ReliabilityPolicy.RELIABLE))
    probe.create_subscription(DiagnosticArray, '/diagnostics', diags.append, 50)
    pub = probe.create_publisher(Float64MultiArray, 'rotor_speed_controller/commands', 10)
    try:
        assert spin_until(executor, lambda: pub.get_subscription_count() > 0 and odoms)
        w = [100.0, -50.0, 80.0]
        pub.publish(Float64MultiArray(data=w))
        assert spin_until(executor, lambda: np.abs(sim.sim.y[12:15] - w).max() < 1e-12)
        assert spin_until(executor, lambda: np.hypot(*sim.sim.y[0:2]) > 0.01)
        msg = odoms[-1]
        assert msg.header.frame_id == 'odom' and msg.child_frame_id == 'base_link'
        assert msg.pose.pose.position.z == 0.15
        cov = np.array(msg.pose.covariance).reshape(6, 6)
        assert np.all(np.diag(cov) > 0) and np.all(np.diag(cov) < 1e-6)
        # twist in base_link: rolling without slipping, v = R Omega x gamma in body axes
        # (gamma the vertical in body axes, from the message's own orientation)
        q, w = msg.pose.pose.orientation, msg.twist.twist.angular
        gamma = quat_to_matrix([q.w, q.x, q.y, q.z]).T @ [0.0, 0.0, 1.0]
        v = msg.twist.twist.linear
        want = 0.15 * np.cross([w.x, w.y, w.z], gamma)
        assert np.linalg.norm(want) > 1e-3
        np.testing.assert_allclose([v.x, v.y, v.z], want, rtol=1e-9, atol=1e-12)
        pub.publish(Float64MultiArray(data=[1.0, 2.0]))
        pub.publish(Float64MultiArray(data=[float('nan'), 0.0, 0.0]))
        pub.publish(Float64MultiArray(data=[1e4, 0.0, 0.0]))
        assert spin_until(executor, lambda: any(
            'exceeds the limit' in s.message or 'NaN' in s.message or 'expected 3' in s.message
            for d in diags for s in d.status))
        assert spin_until(executor, lambda: sim.sim.stale and np.abs(sim.sim.y[6:9]).max()
                          < 1e-9, timeout=30)
        assert np.all(sim.sim.y[12:15] == 0)
        assert spin_until(executor, lambda: any('stale' in s.message for d in diags
                                                for s in d.status), timeout=10)
        assert np.all(np.isfinite(sim.sim.y))       # (the NaN command never got in)
    finally:
        sim.destroy_node()
        probe.destroy_node()


def test_markers_and_services(context, executor):
    """Markers carry the ball, its trail and the contact trace; reset, pause, resume work."""
    from std_srvs.srv import Trigger
    from visualization_msgs.msg import MarkerArray
    sim = make_sim(context, marker_rate_hz=20.0)
    probe = rclpy.create_node('probe', context=context)
    executor.add_node(sim)
    executor.add_node(probe)
    markers = []
    probe.create_subscription(MarkerArray, 'markers', markers.append, 10)
    pub = probe.create_publisher(Float64MultiArray, 'rotor_speed_controller/commands', 10)
    clients = {name: probe.create_client(Trigger, f'sphere_sim/{name}')
               for name in ('reset', 'pause', 'resume')}
    try:
        assert spin_until(executor, lambda: pub.get_subscription_count() > 0 and all(
            c.service_is_ready() for c in clients.values()))
        pub.publish(Float64MultiArray(data=[100.0, 0.0, 0.0]))
        assert spin_until(executor, lambda: markers and len(markers[-1].markers[2].points) > 5)
        ns = [m.ns for m in markers[-1].markers]
        assert ns == ['ball', 'trail', 'contact_trace']
        for name in ('pause', 'resume', 'reset'):
            future = clients[name].call_async(Trigger.Request())
            assert spin_until(executor, future.done) and future.result().success
            if name == 'pause':
                t_paused = sim.sim.t
                ticks = set()
                # the simulator's own stepping timer fires 30 times while paused (each tick
                # stamps sim.wall)
                assert spin_until(executor, lambda: ticks.add(sim.wall) or len(ticks) > 30)
                assert sim.sim.t == t_paused
        assert sim.sim.t < 0.5 and np.all(sim.sim.y[0:2] == 0)
    finally:
        sim.destroy_node()
        probe.destroy_node()


def test_voltage_input_drives_rotors_through_the_motor_law(context, executor):
    """input:=voltage: held voltages spin the rotors by the exact motor law and roll the ball.

    Speed commands are not read (the simulator subscribes to the voltages only, so a planner
    sends no speed stream); over-limit voltages are rejected and reported; stale voltages
    drop to zero and the rotors spin down.
    """
    from sensor_msgs.msg import JointState
    sim = make_sim(context, input='voltage')
    probe = rclpy.create_node('probe', context=context)
    executor.add_node(sim)
    executor.add_node(probe)
    joints, diags = [], []
    probe.create_subscription(JointState, 'joint_states', joints.append, 50)
    probe.create_subscription(DiagnosticArray, '/diagnostics', diags.append, 50)
    volt = probe.create_publisher(Float64MultiArray, 'rotor_voltage_controller/commands', 10)
    speed = probe.create_publisher(Float64MultiArray, 'rotor_speed_controller/commands', 10)
    robot = sim.robot
    u = [12.0, 0.0, -6.0]

    def drive():
        volt.publish(Float64MultiArray(data=u))
        speed.publish(Float64MultiArray(data=[500.0, 500.0, 500.0]))
        return sim.sim.t > 1.0

    try:
        assert spin_until(executor, lambda: volt.get_subscription_count() > 0 and joints)
        assert speed.get_subscription_count() == 0
        assert spin_until(executor, drive, timeout=30)
        w = sim.sim.y[12:15]
        # rotors spun up in the voltages' directions (rotor 2 only by the coupling
        # i (n_2, Omega')), below the motor's free speed c_u |u| / c_v
        free = robot.c_u * np.abs(u).max() / robot.c_v
        assert w[0] > 10.0 and w[2] < -5.0 and abs(w[1]) < 0.1 * abs(w[0])
        assert np.all(np.abs(w) < free)
        assert np.hypot(*sim.sim.y[0:2]) > 1e-3
        msg = joints[-1]
        assert len(msg.velocity) == 3 and len(msg.effort) == 3
        volt.publish(Float64MultiArray(data=[robot.voltage_limit * 2, 0.0, 0.0]))
        assert spin_until(executor, lambda: any(
            'exceeds the limit' in s.message for d in diags for s in d.status))
        w_before = np.abs(sim.sim.y[12:15]).max()
        assert spin_until(executor, lambda: sim.sim.stale, timeout=10)
        t_stale = sim.sim.t
        assert spin_until(executor, lambda: sim.sim.t > t_stale + 0.5, timeout=10)
        assert np.abs(sim.sim.y[12:15]).max() < w_before
        assert np.all(np.isfinite(sim.sim.y))
    finally:
        sim.destroy_node()
        probe.destroy_node()


def test_transport_delays_of_odometry_joint_states_and_commands(context, executor):
    """Odometry and joint states leave their transport delay after their stamp (sim time).

    Each reading stamped t is published at a sim time in [t + delay, t + delay + jitter + one
    stepping tick] (seen at the publisher: the verdict does not depend on how fast a listener
    reads); a streamed command takes effect command_delay (+ jitter) after it reached the
    simulator, on the first physics step at or after that time.
    """
    from sphere_sim.sim_node import WALL_TICK
    delays = {'odom_delay': 0.03, 'joint_states_delay': 0.05, 'command_delay': 0.04}
    jitter = 0.01
    sim = make_sim(context, real_time_factor=1.0, delay_jitter=jitter, **delays)
    probe = rclpy.create_node('probe', context=context)
    executor.add_node(sim)
    executor.add_node(probe)
    published = {'odom': [], 'joint_states': []}

    def recorder(topic, publish):
        def record(msg):
            t = msg.header.stamp.sec + 1e-9 * msg.header.stamp.nanosec
            published[topic].append(sim.sim.t - t)
            publish(msg)
        return record
    sim.odom_pub.publish = recorder('odom', sim.odom_pub.publish)
    sim.joint_pub.publish = recorder('joint_states', sim.joint_pub.publish)
    pub = probe.create_publisher(Float64MultiArray, 'rotor_speed_controller/commands', 10)
    try:
        assert spin_until(executor, lambda: pub.get_subscription_count() > 0 and len(
            published['odom']) > 40 and len(published['joint_states']) > 40, timeout=60)
        for topic, lags in published.items():
            delay = delays[f'{topic}_delay']
            assert min(lags) >= delay - 1e-9, (topic, min(lags))
            assert max(lags) <= delay + jitter + WALL_TICK + 1e-9, (topic, max(lags))
            assert max(lags) - min(lags) > 0.2 * jitter       # (jittered)
        w = [100.0, 0.0, 0.0]
        pub.publish(Float64MultiArray(data=w))
        assert spin_until(executor, lambda: len(sim.sim.commands.queue) > 0
                          or sim.sim.y[12] != 0.0)
        queued, t_seen = list(sim.sim.commands.queue), sim.sim.t
        assert queued and sim.sim.y[12] == 0.0, 'the command took effect before its delay'
        due = queued[0][0]
        assert due <= t_seen + delays['command_delay'] + jitter + 1e-9
        assert spin_until(executor, lambda: sim.sim.y[12] == 100.0)
        # on the first physics step at or after the delivery time
        assert due - 1e-9 <= sim.sim.last_command <= due + 1e-3 + 1e-9
    finally:
        sim.destroy_node()
        probe.destroy_node()
