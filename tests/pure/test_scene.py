"""The live view's pure parts: the scene, the relay's time and counts, the layout file."""

import json
import logging
from pathlib import Path
import struct
import subprocess
import sys

import numpy as np
import pytest

from sphere_common.cdr import clock_ns
from sphere_common.errors import ParameterError
from sphere_common.rotations import quat_to_matrix
from sphere_log.topic_filter import TopicFilter
from sphere_viz import layout, scene, typed
from sphere_viz.channels import PLOTS
from sphere_viz.client_health import ClientHealth
from sphere_viz.relay import log_times, RelayCounts

ROOT = Path(__file__).resolve().parents[2]
RNG = np.random.default_rng(14)
AXES = ((0.816496580927726, 0.0, 0.5773502691896258),
        (-0.408248290463863, 0.7071067811865476, 0.5773502691896258),
        (-0.408248290463863, -0.7071067811865476, 0.5773502691896258))
LOOK = scene.RobotLook(0.15, AXES, 550.0, 24.0)


def _q(d):
    return np.array([d['w'], d['x'], d['y'], d['z']])


def _v(d):
    return np.array([d['x'], d['y'], d['z']])


@pytest.mark.parametrize('n', [*RNG.normal(size=(20, 3)), (-1.0, 0.0, 0.0), (1.0, 0.0, 0.0),
                               (-1.0, 1e-12, 0.0)])
def test_x_to_turns_x_onto_the_direction(n):
    n = np.asarray(n, dtype=float)
    q = scene.x_to(n)
    assert abs(np.linalg.norm(q) - 1.0) < 1e-12
    np.testing.assert_allclose(quat_to_matrix(q) @ [1.0, 0.0, 0.0], n / np.linalg.norm(n),
                               atol=1e-9)


def test_transform_is_the_odometry_and_the_ball_turns_with_it():
    s = scene.LiveScene(LOOK)
    assert s.transform() is None and s.ball() is None and s.tracking() is None
    q = RNG.normal(size=4)
    q /= np.linalg.norm(q)
    s.on_odometry(12_345_678_901, (0.25, -0.5, 0.15), q, 'odom', 'base_link')
    tf = s.transform()
    assert tf['timestamp'] == {'sec': 12, 'nsec': 345_678_901}
    assert (tf['parent_frame_id'], tf['child_frame_id']) == ('odom', 'base_link')
    np.testing.assert_array_equal(_v(tf['translation']), [0.25, -0.5, 0.15])
    np.testing.assert_array_equal(_q(tf['rotation']), q)       # unchanged, to the last digit
    ball = s.ball()['entities'][0]
    assert ball['frame_id'] == 'base_link' and ball['frame_locked']
    # body axes e1, e2, e3 drawn from the centre along x, y, z of base_link
    for k, arrow in enumerate(ball['arrows']):
        np.testing.assert_allclose(quat_to_matrix(_q(arrow['pose']['orientation']))[:, 0],
                                   np.eye(3)[k], atol=1e-12)
    # a quaternion that is not unit is normalised; NaN odometry is ignored
    s.on_odometry(2, (0.0, 0.0, 0.15), 2.0 * q, 'odom', 'base_link')
    np.testing.assert_allclose(_q(s.transform()['rotation']), q, atol=1e-15)
    s.on_odometry(3, (np.nan, 0.0, 0.15), q, 'odom', 'base_link')
    assert s.transform()['timestamp'] == {'sec': 0, 'nsec': 2}


def test_speed_bars_point_along_the_rotor_axes_and_scale_with_the_limit():
    s = scene.LiveScene(LOOK)
    s.on_odometry(1, (0.0, 0.0, 0.15), (1.0, 0.0, 0.0, 0.0), 'odom', 'base_link')
    speeds = np.array([275.0, -550.0, 2000.0])
    s.on_rotor_speeds(speeds)
    cubes = s.ball()['entities'][0]['cubes']
    for cube, w, n in zip(cubes, speeds, np.array(AXES)):
        direction = np.sign(w) * n
        np.testing.assert_allclose(quat_to_matrix(_q(cube['pose']['orientation']))[:, 0],
                                   direction, atol=1e-12)
        length = min(abs(w) / 550.0, 1.2) * 0.9 * 0.15      # clipped past 120 % of the limit
        assert cube['size']['x'] == pytest.approx(length, rel=1e-12)
        np.testing.assert_allclose(_v(cube['pose']['position']), direction * length / 2,
                                   atol=1e-15)
    assert cubes[0]['color']['r'] == pytest.approx(1.0) and cubes[1]['color']['g'] == 0.0
    rotors = s.rotors()
    assert rotors['fraction_of_limit'] == pytest.approx([0.5, 1.0, 2000 / 550])
    assert rotors['speed_limit'] == 550.0 and rotors['negative_voltage_limit'] == -24.0


def test_tracking_error_against_the_timed_plan_and_the_path():
    """A plan along x at 0.1 m/s from t = 10 s; the ball 3 mm to the side and 5 mm behind."""
    s = scene.LiveScene(LOOK)
    t = np.linspace(0.0, 10.0, 101)
    xy = np.column_stack([0.1 * t, np.zeros_like(t)])
    s.on_plan(xy, 10.0 + t, 'odom')
    s.on_odometry(14_000_000_000, (0.4 - 0.005, 0.003, 0.15), (1, 0, 0, 0), 'odom', 'base_link')
    out = s.tracking()
    assert out['error'] == pytest.approx(np.hypot(0.005, 0.003), rel=1e-12)
    assert out['cross_track'] == pytest.approx(0.003, rel=1e-12)
    assert out['distance_to_goal'] == pytest.approx(np.hypot(1.0 - 0.395, 0.003), rel=1e-12)
    # before the plan's start: its first pose; poses without times: no time-based error
    s.on_odometry(5_000_000_000, (0.0, 0.002, 0.15), (1, 0, 0, 0), 'odom', 'base_link')
    assert s.tracking()['error'] == pytest.approx(0.002, rel=1e-12)
    s.on_plan(xy, None, 'odom')
    assert s.tracking()['error'] is None and s.tracking()['cross_track'] == pytest.approx(0.002)
    json.dumps(s.tracking(), allow_nan=False)       # JSON without NaN: the app reads it


def trace_points(updates):
    """Return the trace a viewer holds after these floor updates (deletions applied)."""
    chunks = {}
    for update in updates:
        for d in update['deletions']:
            chunks.pop(d['id'], None)
        for e in update['entities']:
            if e['id'].startswith('trace/'):
                chunks[e['id']] = [(p['x'], p['y'], p['z']) for p in e['lines'][0]['points']]
    out = []
    for name in sorted(chunks, key=lambda n: int(n.split('/')[1])):
        out += chunks[name][1:] if out and out[-1] == chunks[name][0] else chunks[name]
    return out


def test_trace_keeps_spaced_points_and_the_floor_draws_it_with_the_plan():
    s = scene.LiveScene(LOOK, trace_length=50, trace_spacing=0.01)
    assert s.floor() is None
    for k in range(200):
        s.on_odometry(k, (0.001 * k, 0.0, 0.15), (1, 0, 0, 0), 'odom', 'base_link')
    assert 18 <= len(s.trace) <= 20 and s.trace[1][0] - s.trace[0][0] >= 0.01 - 1e-12
    for k in range(200, 2000):
        s.on_odometry(k, (0.001 * k, 0.0, 0.15), (1, 0, 0, 0), 'odom', 'base_link')
    xs = np.array(s.trace)[:, 0]
    assert len(xs) == 50 and xs[-1] > 1.98 and np.all(np.diff(xs) >= 0.01 - 1e-12)
    s.on_plan(np.array([[0.0, 0.0], [1.0, 0.0], [1.0, np.nan], [2.0, 1.0]]), None, 'map')
    entities = {e['id']: e for e in s.floor()['entities']}
    assert entities['planned_path']['frame_id'] == 'map'
    assert len(entities['planned_path']['lines'][0]['points']) == 3     # the NaN pose dropped
    assert trace_points([s.floor()]) == list(s.trace)
    assert not s.floor_changed


def test_floor_updates_send_only_what_grew_and_delete_what_fell_out():
    """A viewer that takes every update (and one that takes a full one) holds the trace."""
    s = scene.LiveScene(LOOK, trace_length=3 * scene.TRACE_CHUNK + 17, trace_spacing=0.001)
    s.on_plan(np.array([[0.0, 0.0], [5.0, 0.0]]), None, 'odom')
    updates = []
    for k in range(12 * scene.TRACE_CHUNK):
        s.on_odometry(k, (0.002 * k, 0.01 * np.sin(k), 0.15), (1, 0, 0, 0), 'odom', 'base_link')
        if k % 37 == 0:
            update = s.floor(full=False)
            updates.append(update)
            # an update carries at most the chunk that grew and one new one, the plan once
            assert len([e for e in update['entities'] if e['id'].startswith('trace/')]) <= 2
            assert ('planned_path' in {e['id'] for e in update['entities']}) == (k == 0)
    updates.append(s.floor(full=False) or {'deletions': [], 'entities': []})
    # the viewer holds the kept trace, and of the oldest chunk what has fallen out of it since
    held, kept = trace_points(updates), list(s.trace)
    assert held[-len(kept):] == kept and len(held) - len(kept) < scene.TRACE_CHUNK
    held = trace_points([s.floor(full=True)])
    assert held[-len(kept):] == kept and len(held) - len(kept) < scene.TRACE_CHUNK
    deleted = {d['id'] for u in updates for d in u['deletions']}
    assert len(deleted) >= 8 and all(d.startswith('trace/') for d in deleted)


@pytest.mark.parametrize('sec, nsec', [(0, 0), (12, 999_999_999), (2**31 - 1, 5)])
def test_clock_from_cdr_both_byte_orders(sec, nsec):
    little = b'\x00\x01\x00\x00' + struct.pack('<iI', sec, nsec)
    big = b'\x00\x00\x00\x00' + struct.pack('>iI', sec, nsec)
    assert clock_ns(little) == clock_ns(big) == sec * 10**9 + nsec


def test_clock_from_cdr_rejects_what_is_not_a_clock():
    assert clock_ns(b'\x00\x01\x00\x00\x01') is None
    assert clock_ns(b'\x07\x01\x00\x00' + struct.pack('<iI', 1, 2)) is None
    assert clock_ns(b'\x00\x01\x00\x00' + struct.pack('<iI', 1, 10**9)) is None
    assert clock_ns(b'\x00\x01\x00\x00' + struct.pack('<iI', -1, 0)) is None


def test_message_times_and_drop_counts():
    batch = [(b'a', 100, 90, 1), (b'b', 0, 95, 2), (b'c', 120, 110, 5)]
    assert log_times(batch, None) == [100, 95, 120]
    assert log_times(batch, 7_000) == [7_000] * 3
    counts = RelayCounts()
    counts.count(batch, single_publisher=True)
    assert (counts.messages, counts.drops.drops) == (3, 2)
    counts.count([(b'd', 1, 1, 9)], single_publisher=False)    # several publishers: no gaps
    assert (counts.messages, counts.drops.drops) == (4, 2)


def test_client_health_counts_what_the_server_logs():
    health = ClientHealth()
    logger = logging.getLogger('foxglove.test_client_health')
    health.attach(logger.name)
    try:
        logger.info('Registered client 127.0.0.1:5000')
        logger.info('Registered client 127.0.0.1:5001')
        logger.info('outbox for client 127.0.0.1:5001 full')
        logger.info('outbox for client 127.0.0.1:5001 full')
        logger.warning('Client 127.0.0.1:5000 attempted to subscribe to unknown channel: 9')
        logger.info('Unregistered client 127.0.0.1:5000')
        logger.debug('ignored')
    finally:
        health.detach(logger.name)
    snap = health.snapshot()
    assert snap['clients_connected'] == 1 and snap['connections_total'] == 2
    assert snap['slow_client_reports'] == 2 and snap['slow_clients'] == '127.0.0.1:5001'
    assert snap['server_problems'] == 1 and 'unknown channel' in snap['last_server_problem']


def test_topic_filter():
    everything = TopicFilter.from_values([], '', '')
    assert everything.selected('/odom') and everything.selected('/rosout')
    listed = TopicFilter.from_values(['odom', '/clock'], '', '^/clock$')
    assert listed.selected('/odom') and not listed.selected('/clock')
    assert not listed.selected('/joint_states')
    regex = TopicFilter.from_values([], '^/sphere', '')
    assert regex.selected('/sphere/x') and not regex.selected('/odom')
    with pytest.raises(ParameterError, match='include_regex'):
        TopicFilter.from_values([], '(', '')


def test_layout_file_is_the_generated_one_and_names_real_topics():
    """docs/foxglove_layout.json is what sphere_viz.layout writes with the SDK's layouts API.

    Every panel is in the split tree; the plots name only the bridge's channels and the
    stack's topics; the 3D panel shows the ball and the floor.
    """
    import json
    assert (ROOT / 'docs/foxglove_layout.json').read_text() == layout.text()
    data = json.loads(layout.text())
    assert data['version'] == 1
    panels = []

    def walk(node):
        if node['type'] == 'panel':
            panels.append(node)
        else:
            assert node['type'] == 'split' and node['items']
            for item in node['items']:
                assert item['proportion'] > 0
                walk(item['content'])
    walk(data['content'])
    kinds = sorted(p['panelType'] for p in panels)
    assert kinds == ['DiagnosticsSummary', 'Plot', 'Plot', 'Plot', 'RawMessages', 'ThreeDee'], \
        kinds
    stack_topics = {'/joint_states', layout.VOLTAGE_TOPIC, '/odom', '/diagnostics'}
    for panel in panels:
        for series in panel['config'].get('paths', []):
            topic = series['value'].split('.')[0]
            assert topic in PLOTS or topic in typed.TYPED or topic in stack_topics, topic
    three_d = next(p for p in panels if p['panelType'] == 'ThreeDee')
    assert set(three_d['config']['topics']) >= {scene.BALL_TOPIC, scene.FLOOR_TOPIC}
    assert three_d['config']['followTf'] == 'base_link'


CHILD = """
import json, os, sys, threading
from sphere_viz.priority import lower_priority
def state(tid):
    return [os.sched_getscheduler(tid), os.getpriority(os.PRIO_PROCESS, tid)]
def listed():
    # a thread just joined may still be listed for a moment, then vanish
    out = []
    for t in os.listdir('/proc/self/task'):
        try:
            out.append(state(int(t)))
        except ProcessLookupError:
            pass
    return out
before = state(0)
ready, done = threading.Event(), threading.Event()
old = threading.Thread(target=lambda: (ready.set(), done.wait()), daemon=True)
old.start()
ready.wait()
count = lower_priority(sys.argv[1])
new = []
later = threading.Thread(target=lambda: new.append(state(0)))
later.start()
later.join()
try:
    states = listed() + new
finally:
    done.set()
old.join()
print(json.dumps({'before': before, 'count': count, 'states': states}))
"""


def test_lower_priority_sets_every_thread_and_new_threads_inherit_it():
    """In a child process: every running thread set, and a thread started afterwards too."""
    out = subprocess.run([sys.executable, '-c', CHILD, 'low'], capture_output=True, text=True,
                         timeout=120)
    assert out.returncode == 0, out.stderr
    data = json.loads(out.stdout)
    policy, nice = data['before']
    assert data['count'] >= 2
    assert all(state == [policy, min(19, nice + 10)] for state in data['states']), data


def test_lower_priority_refuses_an_unknown_mode():
    from sphere_viz.priority import lower_priority
    with pytest.raises(ValueError, match='low or normal'):
        lower_priority('idle')
    assert lower_priority('normal') == 0


def test_subscriptions_come_from_the_sdk_server_listener():
    """A real SDK server on a free port with the bridge's listener, and a WebSocket client.

    Subscribing to two channels and closing the connection: the listener's counts follow
    (the server calls on_unsubscribe for every subscription of a client that goes).
    """
    import foxglove
    from sphere_harness.foxglove_client import FoxgloveClient
    from sphere_viz.client_health import SubscriptionListener
    listener = SubscriptionListener()
    context = foxglove.Context()
    channels = [foxglove.Channel(topic, context=context, message_encoding='json')
                for topic in ('/a', '/b', '/c')]
    server = foxglove.start_server(port=0, context=context, server_listener=listener)
    try:
        client = FoxgloveClient(server.port)
        assert client.wait(lambda: {'/a', '/b', '/c'} <= set(client.channels), 30)
        client.subscribe('/a', '/b')
        assert client.wait(lambda: listener.snapshot()['subscriptions'] == 2, 30)
        assert listener.snapshot() == {'clients_subscribed': 1, 'subscriptions': 2}
        client.close()
        assert FoxgloveClient(server.port).wait(
            lambda: listener.snapshot()['subscriptions'] == 0, 30), listener.snapshot()
        assert listener.snapshot() == {'clients_subscribed': 0, 'subscriptions': 0}
    finally:
        server.stop()
        for channel in channels:
            channel.close()


def test_a_topic_that_comes_back_counts_once_whatever_order_the_server_reports():
    """The listener keeps channels, not topics: the old channel's late unsubscribe is its own.

    (Seen on CI: the bridge's count stayed one short after the test client subscribed to a
    re-advertised /odom before the server reported the old /odom channel's unsubscribe.)
    """
    from types import SimpleNamespace as NS
    from sphere_viz.client_health import SubscriptionListener
    listener = SubscriptionListener()
    client = NS(id=7)
    old, new, other = NS(id=1, topic='/odom'), NS(id=2, topic='/odom'), NS(id=3, topic='/tf')
    listener.on_subscribe(client, old)
    listener.on_subscribe(client, other)
    listener.on_subscribe(client, new)      # the client follows the re-advertised topic ...
    listener.on_unsubscribe(client, old)    # ... before the server drops the old channel
    assert listener.snapshot() == {'clients_subscribed': 1, 'subscriptions': 2}
    listener.on_unsubscribe(client, new)
    listener.on_unsubscribe(client, other)
    assert listener.snapshot() == {'clients_subscribed': 0, 'subscriptions': 0}


def test_the_test_client_follows_a_topic_that_goes_and_comes_back():
    """As a viewer does: a subscribed topic unadvertised and advertised again is read again.

    (A bridge started beside the previous test's simulator may advertise its /odom, then
    unadvertise it when that publisher goes and advertise the new simulator's.)
    """
    import foxglove
    from sphere_harness.foxglove_client import FoxgloveClient
    from sphere_viz.client_health import SubscriptionListener
    listener = SubscriptionListener()
    context = foxglove.Context()
    server = foxglove.start_server(port=0, context=context, server_listener=listener)
    first = foxglove.Channel('/odom', context=context, message_encoding='json')
    try:
        client = FoxgloveClient(server.port)
        assert client.wait(lambda: '/odom' in client.channels, 30)
        old_id = client.channels['/odom']['id']
        client.subscribe('/odom')
        assert client.wait(lambda: (first.log(b'{"n": 1}'), client.messages.get('/odom'))[1],
                           30)
        first.close()
        assert client.wait(lambda: old_id in client.unadvertised, 30)
        second = foxglove.Channel('/odom', context=context, message_encoding='json')
        try:
            assert client.wait(lambda: (second.log(b'{"n": 2}'), client.json_messages(
                '/odom')[-1]['n'] == 2)[1], 30)
            assert client.channels['/odom']['id'] != old_id
            assert client.wait(lambda: listener.snapshot()['subscriptions'] == 1, 30), \
                listener.snapshot()
            assert not [s for s in client.statuses if s.get('level', 0) >= 2], client.statuses
        finally:
            second.close()
    finally:
        server.stop()


def test_typed_messages_decode_back_to_the_scene_by_the_sdks_schemas():
    """Scene dict -> the SDK's typed message -> protobuf bytes -> Google's decoder -> the dict.

    The decoder is built from the FileDescriptorSet the SDK ships for the channel's schema (what
    a client gets in the advertisement); every field the scene sets comes back to the last
    digit, and the channel types are the SDK's.
    """
    from foxglove.channels import FrameTransformChannel, SceneUpdateChannel
    from sphere_harness.foxglove_client import protobuf_decoder

    s = scene.LiveScene(LOOK, trace_length=600, trace_spacing=0.001)
    q = RNG.normal(size=4)
    q /= np.linalg.norm(q)
    s.on_plan(RNG.normal(size=(40, 2)), np.linspace(0.0, 3.0, 40), 'odom')
    s.on_rotor_speeds([50.0, -20.0, 5.0])
    updates = []
    for k in range(1000):     # long enough that chunks fall out: deletions in an update
        s.on_odometry(10**9 + k * 10**7, (0.002 * k, 0.0, 0.15), q, 'odom', 'base_link')
        updates.append(s.floor(full=False))
    floor = next(u for u in updates if u is not None and u['deletions'])
    messages = {scene.TRANSFORM_TOPIC: s.transform(), scene.BALL_TOPIC: s.ball(),
                scene.FLOOR_TOPIC: s.floor(full=True)}
    assert typed.TYPED[scene.TRANSFORM_TOPIC][0] is FrameTransformChannel
    assert typed.TYPED[scene.BALL_TOPIC][0] is SceneUpdateChannel
    for topic, d in [*messages.items(), (scene.FLOOR_TOPIC, floor)]:
        message = typed.TYPED[topic][1](d)
        schema = type(message).get_schema()
        decoded = protobuf_decoder(schema.name, schema.data)(message.encode())
        assert _subset(d, decoded), (topic, d, decoded)


def _subset(want, got):
    """Every key of ``want`` in ``got`` with an equal value (``got`` may have more keys)."""
    if isinstance(want, dict):
        return isinstance(got, dict) and all(k in got and _subset(v, got[k])
                                             for k, v in want.items())
    if isinstance(want, list):
        return isinstance(got, list) and len(want) == len(got) and all(
            _subset(a, b) for a, b in zip(want, got))
    return want == got


def test_the_rviz_view_shows_the_simulators_frames_and_model():
    """docs/sphere.rviz: fixed frame odom, the tf tree, the model on the latched description."""
    import yaml
    from sphere_sim.sim_params import SIM_TABLE
    defaults = {spec.name: spec.default for spec in SIM_TABLE}
    view = yaml.safe_load((ROOT / 'docs/sphere.rviz').read_text())['Visualization Manager']
    assert view['Global Options']['Fixed Frame'] == defaults['odom_frame']
    assert view['Views']['Current']['Target Frame'] == defaults['base_frame']
    displays = {d['Class']: d for d in view['Displays']}
    model = displays['rviz_default_plugins/RobotModel']
    assert model['Description Source'] == 'Topic'
    assert model['Description Topic']['Value'] == '/robot_description'
    assert model['Description Topic']['Durability Policy'] == 'Transient Local'
    assert displays['rviz_default_plugins/TF']['Enabled']
    assert displays['rviz_default_plugins/Path']['Topic']['Durability Policy'] == 'Transient Local'
