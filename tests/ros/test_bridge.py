"""sphere_bridge as a process beside the simulator and the planner, seen by WebSocket clients.

The client is the tests' own (:mod:`tests.ros.foxglove_client`, the ``websockets`` package); the
CDR payloads are decoded by mcap-ros2-support's decoder from the schema the bridge advertised,
and compared with what an rclpy subscriber in the test received.
"""

import json
import math
import os
from pathlib import Path
import re
import socket
import time

from diagnostic_msgs.msg import DiagnosticArray
from mcap_ros2._dynamic import generate_dynamic
from nav_msgs.msg import Path as PathMsg
import numpy as np
import rclpy
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
from std_msgs.msg import String
import yaml

from sphere_harness.foxglove_client import FoxgloveClient, garbage_client, stalled_client
from sphere_viz import scene
from tests.ros.conftest import planner_values, ROOT, run_goal

LATCHED = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE,
                     durability=DurabilityPolicy.TRANSIENT_LOCAL)
ROBOT = yaml.safe_load((ROOT / 'config/sphere.yaml').read_text())['/**']['ros__parameters'][
    'robot']


def start_bridge(processes, *args):
    """Start sphere_bridge on a free port; return (process, port) once it listens."""
    bridge = processes('sphere_bridge', '-p', 'port:=0', *args)
    deadline = time.monotonic() + 60
    while time.monotonic() < deadline:
        found = re.search(r'server on ws://\S+:(\d+)', bridge.output())
        if found:
            return bridge, int(found.group(1))
        assert bridge.proc.poll() is None, bridge.output()
        time.sleep(0.05)
    raise AssertionError(bridge.output())


def stamp_ns(stamp):
    return stamp.sec * 10**9 + stamp.nanosec


def bridge_status(diags):
    for d in reversed(diags):
        for s in d.status:
            if s.name.endswith('sphere_bridge'):
                return s.level, s.message, {k.key: k.value for k in s.values}
    return None, '', {}


def test_bridge_relays_every_topic_raw_and_draws_the_scene(context, executor, processes):
    """A client sees every topic with its type and the scene drawn from the odometry.

    Advertisements with the ROS types, /odom decoded from CDR equal to the simulator's, the
    ball's transform equal to the odometry, the floor's plan equal to planned_path, sim time,
    topics advertised when they appear and unadvertised when they go.
    """
    bridge, port = start_bridge(processes)
    # it yields the CPU to the nodes it shows: nice 10 on every thread, the middleware's too
    threads = list(Path(f'/proc/{bridge.proc.pid}/task').iterdir())
    assert len(threads) > 10
    assert {os.getpriority(os.PRIO_PROCESS, int(t.name)) for t in threads} == {
        min(19, os.getpriority(os.PRIO_PROCESS, 0) + 10)}
    client = FoxgloveClient(port)
    assert client.server_info['op'] == 'serverInfo'
    assert 'time' in client.server_info['capabilities']
    goal = np.array([[0.0, 0.0], [0.3, 0.1]])
    node, _, diags, odoms, _ = run_goal(context, executor, processes, goal, rtf=2.0)
    planned = []
    node.create_subscription(PathMsg, 'planned_path', planned.append, LATCHED)

    def spin():
        executor.spin_once(timeout_sec=0)
    wanted = ['/odom', '/joint_states', '/clock', '/planned_path', scene.TRANSFORM_TOPIC,
              scene.BALL_TOPIC, scene.FLOOR_TOPIC, scene.TRACKING_TOPIC, scene.ROTORS_TOPIC]
    assert client.wait(lambda: all(t in client.channels for t in wanted), 60, spin), \
        (sorted(client.channels), bridge.output()[-3000:])
    client.subscribe(*wanted)
    # the scene on the SDK's typed channels: protobuf with the SDK's schemas
    for topic, name in ((scene.TRANSFORM_TOPIC, 'foxglove.FrameTransform'),
                        (scene.BALL_TOPIC, 'foxglove.SceneUpdate'),
                        (scene.FLOOR_TOPIC, 'foxglove.SceneUpdate')):
        adv = client.channels[topic]
        assert (adv['encoding'], adv['schemaEncoding'], adv['schemaName']) == (
            'protobuf', 'protobuf', name), adv

    drawn, seen = {}, [0]

    def trace_points():     # the trace drawn so far, in order: the latest of each chunk over
        # every update (not the last update alone: that one may hold only a chunk just begun)
        count = len(client.messages.get(scene.FLOOR_TOPIC, ()))
        if count > seen[0]:
            for m in client.decoded(scene.FLOOR_TOPIC, last=count - seen[0]):
                drawn.update((e['id'], e) for e in m['entities'])
            seen[0] = count
        chunks = sorted((int(name.split('/')[1]), e) for name, e in drawn.items()
                        if name.startswith('trace/'))
        points = np.array([[pt['x'], pt['y'], pt['z']] for _, e in chunks
                           for pt in e['lines'][0]['points']]).reshape(-1, 3)
        # (successive chunks share their end point)
        return points[np.r_[True, np.any(np.diff(points, axis=0) != 0, axis=1)]] \
            if len(points) else points

    def traced():
        # the trace reaches where the ball rests. How many points it has between depends on
        # the odometry the bridge took while the ball moved: the bridge runs at nice 10 and on
        # a loaded machine may take only a few messages of a short motion (seen in CI)
        points = trace_points()
        if len(points) < 2 or not odoms:
            return False
        end = odoms[-1].pose.pose.position
        return math.dist(points[-1][:2], (end.x, end.y)) < 0.002 + 1e-9

    def recomputable():     # tracking samples whose odometry this test has too
        stamps = {stamp_ns(m.header.stamp) for m in odoms}
        return sum(1 for m in client.json_messages(scene.TRACKING_TOPIC)
                   if m['error'] is not None
                   and m['timestamp']['sec'] * 10**9 + m['timestamp']['nsec'] in stamps)

    def done():
        return planner_values(diags)[0].get('state') == 'succeeded' and \
            len(client.messages.get('/odom', ())) > 40 and planned and traced() \
            and recomputable() > 10
    assert client.wait(done, 120, spin), (
        planner_values(diags), {t: len(m) for t, m in client.messages.items()}, bool(planned),
        traced(), recomputable(), client.statuses[-3:], bridge.output()[-3000:])
    # the bridge's /diagnostics counts the subscriptions the SDK's listener reported
    assert client.wait(lambda: int(bridge_status(diags)[2].get('subscriptions', 0))
                       == len(wanted), 30, spin), bridge_status(diags)
    assert bridge_status(diags)[2]['clients_subscribed'] == '1'

    # every relayed ROS topic: cdr with the ros2msg schema of its real type, nested types in it
    graph = dict(node.get_topic_names_and_types())
    for topic in ('/odom', '/joint_states', '/clock', '/planned_path'):
        adv = client.channels[topic]
        assert (adv['encoding'], adv['schemaEncoding']) == ('cdr', 'ros2msg')
        assert adv['schemaName'] == graph[topic][0]
    odom_adv = client.channels['/odom']
    for nested in ('geometry_msgs/PoseWithCovariance', 'geometry_msgs/Twist', 'std_msgs/Header',
                   'builtin_interfaces/Time', 'geometry_msgs/Quaternion'):
        assert f'MSG: {nested}\n' in odom_adv['schema']

    # /odom: decoded by an independent decoder from the advertised schema, equal to rclpy's
    decode = generate_dynamic(odom_adv['schemaName'], odom_adv['schema'])[odom_adv['schemaName']]
    by_stamp = {stamp_ns(m.header.stamp): m for m in odoms}
    matched = 0
    for _, data in client.messages['/odom']:
        m = decode(data)
        ros = by_stamp.get(stamp_ns(m.header.stamp))
        if ros is None:
            continue
        matched += 1
        p, q = m.pose.pose.position, m.pose.pose.orientation
        r, s = ros.pose.pose.position, ros.pose.pose.orientation
        assert (p.x, p.y, p.z, q.w, q.x, q.y, q.z) == (r.x, r.y, r.z, s.w, s.x, s.y, s.z)
        w, v = m.twist.twist.angular, ros.twist.twist.angular
        assert (w.x, w.y, w.z) == (v.x, v.y, v.z)
        assert (m.header.frame_id, m.child_frame_id) == (ros.header.frame_id, ros.child_frame_id)
    assert matched > 30

    # the ball's frame: the odometry's pose at the odometry's stamp, to the last digit
    transforms = client.decoded(scene.TRANSFORM_TOPIC)
    checked = 0
    for tf in transforms:
        ros = by_stamp.get(tf['timestamp']['sec'] * 10**9 + tf['timestamp']['nsec'])
        if ros is None:
            continue
        checked += 1
        p, q = ros.pose.pose.position, ros.pose.pose.orientation
        assert (tf['parent_frame_id'], tf['child_frame_id']) == ('odom', 'base_link')
        assert tf['translation'] == {'x': p.x, 'y': p.y, 'z': p.z}
        assert tf['rotation'] == {'x': q.x, 'y': q.y, 'z': q.z, 'w': q.w}
    assert checked > 5

    # the ball: a sphere of radius R in base_link, the body axes, the rotor axes and bars
    ball = client.decoded(scene.BALL_TOPIC)[-1]['entities'][0]
    radius = ROBOT['radius']
    assert (ball['frame_id'], ball['frame_locked']) == ('base_link', True)
    assert ball['spheres'][0]['size'] == {'x': 2 * radius, 'y': 2 * radius, 'z': 2 * radius}
    assert len(ball['arrows']) == 3 and len(ball['lines']) == 3 and len(ball['cubes']) == 3
    axes = np.array(ROBOT['rotor_axes']).reshape(3, 3)
    for line, n in zip(ball['lines'], axes):
        a, b = (np.array([pt['x'], pt['y'], pt['z']]) for pt in line['points'])
        np.testing.assert_allclose((b - a) / np.linalg.norm(b - a), n / np.linalg.norm(n),
                                   atol=1e-12)

    # the floor: the planned path as the planner published it, the trace on the floor
    floor = {e['id']: e for m in client.decoded(scene.FLOOR_TOPIC) for e in m['entities']}
    path_pts = np.array([[pt['x'], pt['y']] for pt in floor['planned_path']['lines'][0]['points']])
    np.testing.assert_array_equal(path_pts, [[p.pose.position.x, p.pose.position.y]
                                             for p in planned[-1].poses])
    # the trace: contact points on the floor, from the start towards the goal, one kept each
    # time the contact point moved trace_spacing (2 mm) or more from the last one kept
    trace = trace_points()
    assert np.all(trace[:, 2] == 0.0)
    assert np.all(np.linalg.norm(np.diff(trace[:, :2], axis=0), axis=1) >= 0.002 - 1e-12)
    assert np.linalg.norm(trace[0, :2] - goal[0]) < np.linalg.norm(trace[-1, :2] - goal[0])

    # tracking error against the timed plan: the distance from the odometry's contact point
    # at the message's stamp to the planned pose at that time, recomputed here; the ball on
    # the planned path (cross track: the model robot keeps millimetres; the distance to the
    # timed plan itself grows on a loaded machine, where the tracker's plan clock runs slower
    # than the node's); the goal reached, and the rotor speeds drawn against the limit
    # (the plan in force at the odometry's time: a goal's lead-in, then the rest of its plan,
    # published ahead of its switch; or the plan before it: a corrective plan starts at the
    # odometry it was planned from, and may reach the bridge after the bridge drew that
    # odometry's error against the plan it had)
    plans = [(np.array([stamp_ns(p.header.stamp) * 1e-9 for p in msg.poses]),
              np.array([[p.pose.position.x, p.pose.position.y] for p in msg.poses]))
             for msg in planned if len(msg.poses) > 1]
    tracking = client.json_messages(scene.TRACKING_TOPIC)
    recomputed = 0
    for m in tracking:
        ros = by_stamp.get(m['timestamp']['sec'] * 10**9 + m['timestamp']['nsec'])
        if m['error'] is None or ros is None:
            continue
        t = stamp_ns(ros.header.stamp) * 1e-9
        k = next((k for k in reversed(range(len(plans))) if plans[k][0][0] <= t), 0)
        wants = [np.hypot(ros.pose.pose.position.x - np.interp(t, plan_t, plan_xy[:, 0]),
                          ros.pose.pose.position.y - np.interp(t, plan_t, plan_xy[:, 1]))
                 for plan_t, plan_xy in plans[max(k - 1, 0):k + 1]]
        assert min(abs(m['error'] - want) for want in wants) < 1e-9, (m, wants)
        recomputed += 1
    assert recomputed > 10
    cross = [m['cross_track'] for m in tracking if m['cross_track'] is not None]
    assert len(cross) > 10 and max(cross) < 5e-3, max(cross)

    def arrived():   # (the client may still be reading the last moments of the roll)
        last = client.messages[scene.TRACKING_TOPIC][-1][1]
        return json.loads(last)['distance_to_goal'] < 1e-3
    assert client.wait(arrived, 30, spin), client.json_messages(scene.TRACKING_TOPIC)[-1]
    rotors = client.json_messages(scene.ROTORS_TOPIC)[-1]
    assert rotors['speed_limit'] == ROBOT['rotor_speed_limit'] and len(rotors['speed']) == 3

    # sim time: /clock relayed, and the server's time is the clock's
    clock_adv = client.channels['/clock']
    decode_clock = generate_dynamic(clock_adv['schemaName'], clock_adv['schema'])[
        clock_adv['schemaName']]
    clocks = {stamp_ns(decode_clock(d).clock) for _, d in client.messages['/clock']}
    # (the time goes out just before its /clock message: the last may not have been read yet)
    seen = [t for t in client.times if t <= max(clocks)]
    assert len(seen) > 20 and set(seen[-20:]) <= clocks
    assert client.times == sorted(client.times)

    # a topic that appears is advertised with its type; when its publisher goes, unadvertised
    late = node.create_publisher(String, '/bridge_test_late', 10)
    assert client.wait(lambda: '/bridge_test_late' in client.channels, 30, spin)
    assert client.channels['/bridge_test_late']['schemaName'] == 'std_msgs/msg/String'
    late_id = client.channels['/bridge_test_late']['id']
    node.destroy_publisher(late)
    assert client.wait(lambda: late_id in client.unadvertised, 30, spin)
    client.close()
    code, out = bridge.interrupt()
    assert code == 0, out


def test_bridge_port_in_use_is_one_clear_line_and_exit_2(processes):
    """The port taken by another program: a one-line error naming it, exit code 2."""
    holder = socket.socket()
    holder.bind(('0.0.0.0', 0))
    holder.listen()
    port = holder.getsockname()[1]
    try:
        bridge = processes('sphere_bridge', '-p', f'port:={port}')
        code = bridge.proc.wait(timeout=60)
        out = bridge.output().strip()
    finally:
        holder.close()
    assert code == 2, out
    errors = [line for line in out.splitlines() if line.startswith('sphere_bridge:')]
    assert len(errors) == 1 and str(port) in errors[0] and 'in use' in errors[0], out
    assert 'Traceback' not in out


def test_bridge_survives_garbage_disconnects_and_a_slow_client(context, executor, processes):
    """Bad clients do not stop the bridge, and a slow one does not hold up the others.

    Garbage, an unknown channel and a dropped connection leave it serving; a client that stops
    reading loses messages (reported on /diagnostics) while another keeps up.
    """
    bridge, port = start_bridge(processes, '-p', 'message_backlog:=16',
                                '-p', 'exclude_regex:=^/(rosout|parameter_events)$')
    node = rclpy.create_node('bridge_tester', context=context)
    executor.add_node(node)
    diags = []
    node.create_subscription(DiagnosticArray, '/diagnostics', diags.append, 50)
    big = node.create_publisher(String, '/bridge_test_big', 10)
    message = String(data='x' * 200_000)

    def publish_big():
        big.publish(message)
        executor.spin_once(timeout_sec=0.01)
    garbage_client(port)
    fast = FoxgloveClient(port)
    assert fast.wait(lambda: '/bridge_test_big' in fast.channels, 60, publish_big)
    fast.subscribe('/bridge_test_big')
    assert '/rosout' not in fast.channels and '/parameter_events' not in fast.channels
    slow = stalled_client(port, [fast.channels['/bridge_test_big']['id']])
    try:
        def reported():
            return int(bridge_status(diags)[2].get('slow_client_reports', 0)) > 0
        assert fast.wait(reported, 90, publish_big), (bridge_status(diags), bridge.output())
        before = len(fast.messages.get('/bridge_test_big', ()))
        assert fast.wait(lambda: len(fast.messages.get('/bridge_test_big', ())) > before + 20,
                         60, publish_big)
        level, message_text, values = bridge_status(diags)
        assert level == b'\x01' and 'slow clients lost messages' in message_text, message_text
        assert int(values['server_problems']) > 0     # the garbage and the unknown channel
        assert bridge.proc.poll() is None
    finally:
        slow.close()
        fast.close()
    # and the next client is served as the first was
    again = FoxgloveClient(port)
    assert again.server_info['op'] == 'serverInfo'
    assert again.wait(lambda: '/bridge_test_big' in again.channels, 30, publish_big)
    again.close()
    code, out = bridge.interrupt()
    assert code == 0, out


def test_a_late_client_gets_the_latched_robot_description(context, executor, processes):
    """robot_description (latched) reaches clients that subscribe after it was published.

    The bridge keeps a latched topic's latest messages and logs them again when a client
    subscribes, as a late ROS subscriber to a transient-local topic gets them; a volatile
    topic's old message is not sent again.
    """
    from sphere_common.urdf import robot_urdf
    from tests.conftest import load_robot
    bridge, port = start_bridge(processes)
    node = rclpy.create_node('latch_tester', context=context)
    executor.add_node(node)
    text = robot_urdf(load_robot('sphere'), ['rotor_1', 'rotor_2', 'rotor_3'])
    latched = node.create_publisher(String, '/robot_description', LATCHED)
    volatile = node.create_publisher(String, '/bridge_test_once', 10)
    latched.publish(String(data=text))
    volatile.publish(String(data='once'))

    def spin():
        executor.spin_once(timeout_sec=0)
    clients = []
    try:
        for k in range(2):
            client = FoxgloveClient(port)
            clients.append(client)
            assert client.wait(lambda: {'/robot_description', '/bridge_test_once'}
                               <= set(client.channels), 60, spin), sorted(client.channels)
            client.subscribe('/robot_description', '/bridge_test_once')
            assert client.wait(lambda: client.messages.get('/robot_description'), 30, spin), \
                bridge.output()[-2000:]
            data = client.messages['/robot_description'][-1][1]
            # CDR of std_msgs/String: header, length, the text and its NUL
            assert data[8:8 + len(text)].decode() == text
            client.wait(lambda: False, 1.0, spin)        # (a second to see nothing more)
            assert '/bridge_test_once' not in client.messages
    finally:
        for client in clients:
            client.close()
    code, out = bridge.interrupt()
    assert code == 0, out
