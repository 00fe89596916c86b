"""tf and the robot model: what RViz and Foxglove need to show the ball (REP 105).

The simulator publishes ``odom -> base_link`` with each odometry, ``base_link -> rotor_k`` with
each joint state, a latched ``map -> odom`` on /tf_static when given, and the URDF latched on
``robot_description``. Checked against the odometry and joint_states themselves, composed here
with this file's own quaternion arithmetic, and against the URDF read by yourdfpy.
"""

import io
import json
from pathlib import Path

from ament_index_python.packages import get_package_share_directory
from nav_msgs.msg import Odometry
import numpy as np
import pytest
import rclpy
from rclpy.parameter import Parameter
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray, String
from tf2_msgs.msg import TFMessage

from sphere_sim.sim_node import SimNode
from tests.ros.conftest import spin_until

#: tf2_msgs/msg/TFMessage's type hash in ROS 2 Jazzy (what every ROS tool on /tf expects)
JAZZY_TF_HASH = 'RIHS01_e369d0f05a23ae52508854b66f6aa0437f3449d652e8cbf22d5abe85d020f087'
#: rotor axes a few degrees off the body axes (unit rows)
AXES = np.array([[1.0, 0.04, -0.02], [0.03, 1.0, 0.05], [-0.02, 0.03, 1.0]])
AXES /= np.linalg.norm(AXES, axis=1)[:, None]
LATCHED = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE,
                     durability=DurabilityPolicy.TRANSIENT_LOCAL)


def qmul(p, q):
    """Hamilton product of quaternions w, x, y, z (this file's own)."""
    pw, pv, qw, qv = p[0], np.asarray(p[1:]), q[0], np.asarray(q[1:])
    return np.concatenate([[pw * qw - pv @ qv], pw * qv + qw * pv + np.cross(pv, qv)])


def qrot(q, v):
    """Rotate v by the unit quaternion q."""
    return qmul(qmul(q, np.concatenate([[0.0], v])), [q[0], -q[1], -q[2], -q[3]])[1:]


def pose(t):
    """Return (translation, quaternion w, x, y, z) of a geometry_msgs Transform."""
    p, q = t.translation, t.rotation
    return np.array([p.x, p.y, p.z]), np.array([q.w, q.x, q.y, q.z])


def stamp_ns(header):
    return header.stamp.sec * 1_000_000_000 + header.stamp.nanosec


def test_the_tf_message_is_jazzys():
    """The venv's tf2_msgs (built from its definition) has the type hash of ROS 2 Jazzy's."""
    share = Path(get_package_share_directory('tf2_msgs'))
    hashes = json.loads((share / 'msg' / 'TFMessage.json').read_text())['type_hashes']
    assert {h['type_name']: h['hash_string'] for h in hashes}['tf2_msgs/msg/TFMessage'] \
        == JAZZY_TF_HASH


def test_tf_composes_to_the_odometry_and_the_rotor_angles(context, executor):
    """The odom -> rotor_k of /tf is the odometry pose composed with the joint angle (1e-9)."""
    yourdfpy = pytest.importorskip('yourdfpy', reason='the URDF parser (make venv installs it)')
    sim = SimNode(context=context, parameter_overrides=[
        Parameter('real_time_factor', value=4.0),
        Parameter('robot.rotor_axes', value=[float(v) for v in AXES.ravel()]),
        Parameter('map_to_odom', value=[0.5, -0.25, 0.3])])
    probe = rclpy.create_node('probe', context=context)
    executor.add_node(sim)
    executor.add_node(probe)
    tfs, odoms, joints = [], {}, {}
    probe.create_subscription(TFMessage, 'tf', tfs.append, QoSProfile(
        depth=100, reliability=ReliabilityPolicy.RELIABLE))
    probe.create_subscription(Odometry, 'odom', lambda m: odoms.__setitem__(
        stamp_ns(m.header), m), QoSProfile(depth=50, reliability=ReliabilityPolicy.RELIABLE))
    probe.create_subscription(JointState, 'joint_states', lambda m: joints.__setitem__(
        stamp_ns(m.header), m), 50)
    pub = probe.create_publisher(Float64MultiArray, 'rotor_speed_controller/commands', 10)
    try:
        assert spin_until(executor, lambda: pub.get_subscription_count() > 0 and odoms)
        pub.publish(Float64MultiArray(data=[120.0, -70.0, 90.0]))

        def paired():
            """How many base and rotor transforms have their odometry (and joint state)."""
            stamps = [(t.child_frame_id, stamp_ns(t.header)) for m in list(tfs)
                      for t in m.transforms]
            return (sum(1 for c, k in stamps if c == 'base_link' and k in odoms),
                    sum(1 for c, k in stamps if c != 'base_link' and k in joints and k in odoms))
        # (waits for the pairs, not for an amount of time: a loaded machine drops some samples)
        assert spin_until(executor, lambda: np.abs(sim.sim.y[9:12]).min() > 3.0
                          and paired()[0] > 10 and paired()[1] > 30, timeout=120), paired()
        # (late subscribers: the latched messages reach them)
        statics, descriptions = [], []
        probe.create_subscription(TFMessage, 'tf_static', statics.append, LATCHED)
        probe.create_subscription(String, 'robot_description', descriptions.append, LATCHED)
        assert spin_until(executor, lambda: statics and descriptions)
        checked_base = checked_rotors = 0
        for msg in list(tfs):
            for t in msg.transforms:
                key = stamp_ns(t.header)
                xyz, q = pose(t.transform)
                if t.child_frame_id == 'base_link' and key in odoms:
                    o = odoms[key].pose.pose
                    assert t.header.frame_id == 'odom'
                    np.testing.assert_array_equal(xyz, [o.position.x, o.position.y,
                                                        o.position.z])
                    np.testing.assert_array_equal(q, [o.orientation.w, o.orientation.x,
                                                      o.orientation.y, o.orientation.z])
                    checked_base += 1
                elif t.child_frame_id.startswith('rotor_') and key in joints and key in odoms:
                    assert t.header.frame_id == 'base_link'
                    k = int(t.child_frame_id[-1]) - 1
                    js = joints[key]
                    angle = js.position[js.name.index(t.child_frame_id)]
                    n = AXES[k] / np.linalg.norm(AXES[k])
                    o = odoms[key].pose.pose
                    qb = np.array([o.orientation.w, o.orientation.x, o.orientation.y,
                                   o.orientation.z])
                    pb = np.array([o.position.x, o.position.y, o.position.z])
                    # odom -> rotor_k: the odometry's pose, then the rotor frame from tf, and
                    # the same from the angle: offset along n_k, turned about n_k
                    got_p, got_q = pb + qrot(qb, xyz), qmul(qb, q)
                    turn = np.concatenate([[np.cos(angle / 2)], np.sin(angle / 2) * n])
                    np.testing.assert_allclose(got_q, qmul(qb, turn), rtol=0, atol=1e-9)
                    np.testing.assert_allclose(got_p, pb + qrot(qb, 0.45 * 0.15 * n),
                                               rtol=0, atol=1e-9)
                    checked_rotors += 1
        assert checked_base > 10 and checked_rotors > 30, (checked_base, checked_rotors)
        static = statics[-1].transforms[0]
        assert (static.header.frame_id, static.child_frame_id) == ('map', 'odom')
        xyz, q = pose(static.transform)
        np.testing.assert_allclose(xyz, [0.5, -0.25, 0.0], atol=1e-15)
        np.testing.assert_allclose(q, [np.cos(0.15), 0, 0, np.sin(0.15)], atol=1e-15)
        model = yourdfpy.URDF.load(io.StringIO(descriptions[-1].data), load_meshes=False)
        for k, joint in enumerate(model.robot.joints):
            assert joint.name == f'rotor_{k + 1}'
            np.testing.assert_allclose(joint.axis, AXES[k] / np.linalg.norm(AXES[k]),
                                       rtol=0, atol=1e-15)
    finally:
        sim.destroy_node()
        probe.destroy_node()


def test_publish_tf_false_leaves_tf_to_the_robots_driver(context, executor):
    sim = SimNode(context=context, parameter_overrides=[Parameter('publish_tf', value=False)])
    probe = rclpy.create_node('probe', context=context)
    executor.add_node(sim)
    executor.add_node(probe)
    odoms, tfs = [], []
    probe.create_subscription(Odometry, 'odom', odoms.append, QoSProfile(
        depth=50, reliability=ReliabilityPolicy.RELIABLE))
    probe.create_subscription(TFMessage, 'tf', tfs.append, QoSProfile(
        depth=100, reliability=ReliabilityPolicy.RELIABLE))
    try:
        # (the graph may still list an earlier test's simulator for a while: judged by the
        # messages, not by the publisher count)
        assert spin_until(executor, lambda: len(odoms) > 20)
        assert sim.tf_pub is None and not tfs, len(tfs)
    finally:
        sim.destroy_node()
        probe.destroy_node()


def test_a_goal_in_map_ends_at_the_transformed_point(context, executor, processes):
    """Simulator and planner in their own processes; map -> odom from the simulator's parameter.

    A goal in ``map`` ends within 1 mm of its last point transformed to ``odom``; a goal in a
    frame nobody publishes is rejected with that frame's name; a frame only /tf has (as a
    localisation's) is read once a goal needs it.
    """
    from tests.ros.conftest import run_goal
    from tests.ros.test_pipeline import final_pose, planner_state
    x0, y0, yaw = 0.5, -0.25, 0.3
    goal = np.array([[x0, y0], [x0 + 0.25, y0 + 0.15]])
    node, pub, diags, odoms, (sim, planner) = run_goal(
        context, executor, processes, goal, frame='map',
        sim_args=('-p', f'map_to_odom:=[{x0}, {y0}, {yaw}]'))
    try:
        assert spin_until(executor, lambda: planner_state(diags)[0] == 'succeeded',
                          timeout=120), (planner_state(diags), planner.output()[-3000:])
        xy, _ = final_pose(executor, odoms)
        c, s = np.cos(yaw), np.sin(yaw)
        want = np.array([[c, s], [-s, c]]) @ (goal[-1] - [x0, y0])
        print(f'goal in map: {np.linalg.norm(xy - want) * 1000:.3f} mm from the transformed '
              'point')
        assert np.linalg.norm(xy - want) < 1e-3, (xy, want)
        assert "transformed from 'map' to 'odom'" in planner.output()
        from sphere_control.goal_node import make_path
        pub.publish(make_path(np.array([xy, xy + [0.1, 0.0]]), 'dock'))
        assert spin_until(executor, lambda: planner_state(diags)[0] == 'rejected',
                          timeout=30), planner_state(diags)
        assert "'dock'" in planner_state(diags)[1], planner_state(diags)
        # 'dock' on /tf only, 0.2 m ahead of odom's origin and turned 90 degrees, at 20 Hz
        from geometry_msgs.msg import TransformStamped
        tf_pub = node.create_publisher(TFMessage, 'tf', QoSProfile(
            depth=100, reliability=ReliabilityPolicy.RELIABLE))
        dock = TransformStamped()
        dock.header.frame_id, dock.child_frame_id = 'odom', 'dock'
        dock.transform.translation.x = 0.2
        dock.transform.rotation.w = dock.transform.rotation.z = np.sqrt(0.5)
        node.create_timer(0.05, lambda: tf_pub.publish(TFMessage(transforms=[dock])))
        start = xy
        pub.publish(make_path(np.array([[start[1], 0.2 - start[0]], [0.1, 0.0]]), 'dock'))
        assert spin_until(executor, lambda: planner_state(diags)[0] == 'succeeded',
                          timeout=120), (planner_state(diags), planner.output()[-3000:])
        xy2, _ = final_pose(executor, odoms)
        assert np.linalg.norm(xy2 - [0.2, 0.1]) < 1e-3, xy2     # (0.1, 0) of dock in odom
    finally:
        node.destroy_node()


def test_replayed_tf_static_is_latched_for_late_subscribers(
        context, executor, processes, tmp_path):
    """Two static broadcasters' /tf_static, recorded volatile, replayed latched.

    A subscriber that joins after both were replayed still gets both (transient local, deep
    enough for the two), as tf2 listeners need.
    """
    from rclpy.serialization import serialize_message

    from sphere_log.bag import qos
    from sphere_log.bag.writer import BagWriter, Topic
    from sphere_log.schema import definition
    from sphere_sim import ros_conversions as conv
    from tests.ros.test_recorder import Probe
    bag = tmp_path / 'statics'
    writer = BagWriter(bag)
    volatile = qos.to_yaml([qos.profile()])
    writer.add_topic(Topic('/tf_static', 'tf2_msgs/msg/TFMessage',
                           definition('tf2_msgs/msg/TFMessage'), volatile))
    writer.add_topic(Topic('/other', 'std_msgs/msg/Float64MultiArray',
                           definition('std_msgs/msg/Float64MultiArray'), volatile))
    t0 = 1_700_000_000_000_000_000
    for k, (parent, child) in enumerate((('map', 'odom'), ('odom', 'dock'))):
        msg = TFMessage(transforms=[conv.planar_transform(parent, child, 1.0 + k, 0.0, 0.1,
                                                          conv.stamp_from_seconds(0.0))])
        writer.write('/tf_static', serialize_message(msg), t0 + k, t0 + k)
    for k in range(1, 201):                     # 4 s of another topic after them
        t = t0 + k * 20_000_000
        writer.write('/other', serialize_message(Float64MultiArray(data=[float(k)])), t, t)
    writer.close()
    probe = Probe(context, executor)
    other, late = [], []
    probe.node.create_subscription(Float64MultiArray, 'other', other.append, 10)
    play = processes('sphere_replay', params=(), extra=[str(bag), '--delay', '1.0'])
    try:
        assert probe.spin(lambda: len(other) > 5, 30), play.output()
        probe.node.create_subscription(TFMessage, 'tf_static', late.append, QoSProfile(
            depth=100, reliability=ReliabilityPolicy.RELIABLE,
            durability=DurabilityPolicy.TRANSIENT_LOCAL))
        assert probe.spin(lambda: len(late) == 2, 10), len(late)
        assert play.proc.poll() is None             # (joined while the replay still ran)
    finally:
        probe.destroy()
    assert [m.transforms[0].child_frame_id for m in late] == ['odom', 'dock']
