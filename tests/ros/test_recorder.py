"""sphere_recorder and sphere_replay as processes; bags read back by rosbags and mcap-ros2."""

import itertools
import os
from pathlib import Path
import signal
import subprocess
import time

from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import PoseStamped
from mcap.reader import make_reader
from mcap_ros2.decoder import DecoderFactory
from nav_msgs.msg import Odometry, Path as PathMsg
import numpy as np
import pytest
import rclpy
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
from rosbags.highlevel import AnyReader
from rosbags.typesys import get_typestore, Stores
from std_msgs.msg import Float64MultiArray
from std_srvs.srv import Trigger
import yaml

from tests.ros.conftest import BIN, ROOT, spin_until

LATCHED = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE,
                     durability=DurabilityPolicy.TRANSIENT_LOCAL)
TYPESTORE = get_typestore(Stores.ROS2_JAZZY)


_NAMES = itertools.count()


def recorder(processes, bag, topics=None, *params, name=None):
    """Start a recorder with a node name of its own (``.name``).

    (A name no earlier test used: a recorder of an earlier test that is still in the graph, or
    killed and in it until its lease runs out, is then neither mistaken for this one on
    /diagnostics nor counted as this one's subscription.)
    """
    name = name or f'recorder_{os.getpid()}_{next(_NAMES)}'
    args = ['-p', f'output:={bag}', '-r', f'__node:={name}']
    if topics is not None:
        args += ['-p', f'topics:=[{",".join(topics)}]']
    for p in params:
        args += ['-p', p]
    proc = processes('sphere_recorder', *args, params=())
    proc.name = name
    return proc


def odom(k):
    m = Odometry()
    m.header.frame_id = 'odom'
    m.child_frame_id = 'base_link'
    m.header.stamp.sec, m.header.stamp.nanosec = k // 100, (k % 100) * 10_000_000
    m.pose.pose.position.x = 0.01 * k
    m.pose.pose.position.y = np.sin(0.1 * k)
    m.twist.twist.angular.z = -0.5 * k
    return m


def a_path(n=4):
    msg = PathMsg()
    msg.header.frame_id = 'odom'
    for k in range(n):
        p = PoseStamped()
        p.header.frame_id = 'odom'
        p.pose.position.x, p.pose.position.y = float(k), float(k * k)
        msg.poses.append(p)
    return msg


def read_rosbags(bag):
    """Return topic -> list of (log time, decoded message), and connections, read by rosbags."""
    out, conns = {}, {}
    with AnyReader([Path(bag)], default_typestore=TYPESTORE) as reader:
        for c in reader.connections:
            conns[c.topic] = c
        for c, t, raw in reader.messages():
            out.setdefault(c.topic, []).append((t, reader.deserialize(raw, c.msgtype)))
    return out, conns


def read_mcap_ros2(files):
    out = {}
    for f in files:
        with open(f, 'rb') as handle:
            reader = make_reader(handle, decoder_factories=[DecoderFactory()])
            for schema, channel, message, decoded in reader.iter_decoded_messages(
                    log_time_order=True):
                out.setdefault(channel.topic, []).append((schema.name, message, decoded))
    return out


class Probe:
    """A test node that publishes and watches /diagnostics."""

    def __init__(self, context, executor, name='probe'):
        self.node = rclpy.create_node(name, context=context)
        executor.add_node(self.node)
        self.executor = executor
        self.diags = []
        self.node.create_subscription(DiagnosticArray, '/diagnostics', self.diags.append, 100)

    def status(self, name='sphere_recorder'):
        for d in reversed(self.diags):
            for s in d.status:
                if s.name.endswith(name):
                    return s
        return None

    def value(self, key, name='sphere_recorder'):
        s = self.status(name)
        if s is None:
            return None
        for kv in s.values:
            if kv.key == key:
                return kv.value
        return None

    def recorded(self, topic, name='sphere_recorder'):
        text = self.value(topic, name)
        return int(text.split()[0]) if text and text[0].isdigit() else 0

    def subscribed(self, node_name, *topics, publishers=(), timeout=60.0):
        """Wait until node ``node_name`` subscribes to each topic, and each publisher matched it.

        The graph must list a subscription of that node on every topic (of ``topics`` and of
        the ``publishers``), and every publisher must have matched as many subscriptions as the
        graph lists on its topic: ``get_subscription_count() > 0`` alone can count a subscriber
        of an earlier test and let messages go out before this node listens.
        """
        def listed(topic):
            return [i.node_name for i in self.node.get_subscriptions_info_by_topic(topic)]

        every = [*topics, *(p.topic_name for p in publishers)]

        def ready():
            return all(node_name in listed(t) for t in every) and all(
                p.get_subscription_count() >= len(listed(p.topic_name)) for p in publishers)
        return self.spin(ready, timeout)

    def spin(self, predicate, timeout=120.0):
        return spin_until(self.executor, predicate, timeout)

    def destroy(self):
        self.node.destroy_node()


def publish_paced(probe, pub, messages, period):
    t_next = time.monotonic()
    for m in messages:
        pub.publish(m)
        t_next += period
        while time.monotonic() < t_next:
            probe.executor.spin_once(timeout_sec=max(0.0, min(0.002, t_next - time.monotonic())))


def replay_matched(probe, replay, topic, node_name):
    """Whether the replay reports ``node_name`` among the subscribers of ``topic``, all matched.

    (Its /diagnostics value ``TOPIC subscribers``: "N matched; node, node".)
    """
    count, _, nodes = (probe.value(f'{topic} subscribers', replay) or '').partition(' matched; ')
    listed = nodes.split(', ') if nodes else []
    return node_name in listed and count.isdigit() and int(count) >= len(listed)


def call_trigger(probe, service, timeout=30.0):
    """Call a std_srvs/Trigger service and return its response."""
    client = probe.node.create_client(Trigger, service)
    assert client.wait_for_service(timeout_sec=timeout), service
    future = client.call_async(Trigger.Request())
    assert probe.spin(future.done, timeout), service
    return future.result()


def test_record_and_read_back_with_two_readers(context, executor, processes, tmp_path):
    bag = tmp_path / 'run'
    probe = Probe(context, executor)
    path_pub = probe.node.create_publisher(PathMsg, 'planned_path', LATCHED)
    odom_pub = probe.node.create_publisher(Odometry, 'odom', 1000)   # keeps every sample
    cmd_pub = probe.node.create_publisher(Float64MultiArray, 'rotor_speed_controller/commands',
                                          10)
    path_pub.publish(a_path())
    rec = recorder(processes, bag, ['/odom', '/planned_path',
                                    '/rotor_speed_controller/commands'])
    try:
        assert probe.subscribed(rec.name, '/planned_path', publishers=(odom_pub, cmd_pub))
        sent = [odom(k) for k in range(200)]
        publish_paced(probe, odom_pub, sent, 0.002)
        for k in range(20):
            cmd_pub.publish(Float64MultiArray(data=[float(k), -1.0, 2.5]))
        assert probe.spin(lambda: probe.recorded('/odom', rec.name) == 200
                          and probe.recorded('/rotor_speed_controller/commands', rec.name) == 20)
        assert probe.status(rec.name).level == b'\x00'
        code, out = rec.interrupt()
        assert code == 0, out
    finally:
        probe.destroy()
    info = yaml.safe_load((bag / 'metadata.yaml').read_text())['rosbag2_bagfile_information']
    assert info['version'] == 9 and info['storage_identifier'] == 'mcap'
    assert info['message_count'] == 221
    # rosbags reads the directory through metadata.yaml as a rosbag2 bag
    got, conns = read_rosbags(bag)
    assert conns['/odom'].msgtype == 'nav_msgs/msg/Odometry'
    assert [m.pose.pose.position.x for _, m in got['/odom']] == \
        [m.pose.pose.position.x for m in sent]
    assert [m.twist.twist.angular.z for _, m in got['/odom']] == \
        [m.twist.twist.angular.z for m in sent]
    assert got['/odom'][7][1].child_frame_id == 'base_link'
    assert [list(m.data) for _, m in got['/rotor_speed_controller/commands']] == \
        [[float(k), -1.0, 2.5] for k in range(20)]
    latched_qos = conns['/planned_path'].ext.offered_qos_profiles[0]
    assert latched_qos.durability.name == 'TRANSIENT_LOCAL'
    assert latched_qos.reliability.name == 'RELIABLE'
    assert conns['/odom'].ext.offered_qos_profiles[0].durability.name == 'VOLATILE'
    # mcap-ros2-support decodes every message from the embedded schemas
    files = [bag / f for f in info['relative_file_paths']]
    dec = read_mcap_ros2(files)
    assert len(dec['/odom']) == 200
    assert dec['/odom'][0][0] == 'nav_msgs/msg/Odometry'
    assert [d.pose.pose.position.y for _, _, d in dec['/odom']] == \
        [m.pose.pose.position.y for m in sent]
    assert [p.pose.position.y for p in dec['/planned_path'][0][2].poses] == [0.0, 1.0, 4.0, 9.0]
    # log time is the receive time, publish time the sender's; both increase
    stamps = [(m.log_time, m.publish_time) for _, m, _ in dec['/odom']]
    assert all(b[0] >= a[0] for a, b in zip(stamps, stamps[1:]))
    assert all(0 <= lt - pt < 5e9 for lt, pt in stamps)
    with open(files[0], 'rb') as handle:
        summary = make_reader(handle).get_summary()
    assert summary.statistics.message_count == 221
    assert {c.compression for c in summary.chunk_indexes} == {'zstd'}
    schema = next(s for s in summary.schemas.values() if s.name == 'nav_msgs/msg/Odometry')
    assert schema.encoding == 'ros2msg'
    assert b'MSG: geometry_msgs/PoseWithCovariance' in schema.data


def test_replay_rerecords_the_same_messages_with_timing_and_latching(
        context, executor, processes, tmp_path):
    """Record, replay, record again: same messages, same relative timing, latched stays latched."""
    first, second = tmp_path / 'first', tmp_path / 'second'
    probe = Probe(context, executor)
    path_pub = probe.node.create_publisher(PathMsg, 'planned_path', LATCHED)
    odom_pub = probe.node.create_publisher(Odometry, 'odom', 1000)   # keeps every sample
    path_pub.publish(a_path(3))
    rec = recorder(processes, first, ['/odom', '/planned_path'])
    assert probe.subscribed(rec.name, '/planned_path', publishers=(odom_pub,))
    sent = [odom(k) for k in range(150)]
    period = np.where(np.arange(150) % 10 == 0, 0.03, 0.005)   # uneven timing
    t_next = time.monotonic()
    for m, dt in zip(sent, period):
        odom_pub.publish(m)
        t_next += dt
        while time.monotonic() < t_next:
            executor.spin_once(timeout_sec=0.001)
    assert probe.spin(lambda: probe.recorded('/odom', rec.name) == 150)
    assert rec.interrupt()[0] == 0
    probe.node.destroy_publisher(odom_pub)
    probe.node.destroy_publisher(path_pub)

    rec2 = recorder(processes, second, ['/odom', '/planned_path'])
    replay = f'replay_{os.getpid()}'
    play = processes('sphere_replay', '-r', f'__node:={replay}', params=(),
                     extra=[str(first), '--start-paused'])
    late = []
    try:
        # started paused: nothing is played until the replay's own report shows the recorder
        # subscribed to its publishers and matched (the recorder subscribes to a topic once it
        # has seen its publisher; a recorder that came too late would miss messages)
        assert probe.spin(lambda: replay_matched(probe, replay, '/odom', rec2.name)
                          and replay_matched(probe, replay, '/planned_path', rec2.name), 60), \
            (probe.status(replay), play.output())
        assert probe.status(replay).message == 'paused'
        assert probe.value('published', replay) == '0'
        assert probe.recorded('/odom', rec2.name) == 0
        assert call_trigger(probe, f'/{replay}/resume').message == 'playing'
        # a subscriber that joins after the path was replayed still gets it (latched)
        assert probe.spin(lambda: probe.recorded('/odom', rec2.name) > 50
                          or play.proc.poll() is not None, 30)
        probe.node.create_subscription(PathMsg, 'planned_path', late.append, LATCHED)
        assert probe.spin(lambda: late, 10)
        assert play.proc.wait(30) == 0, play.output()
        assert probe.spin(lambda: probe.recorded('/odom', rec2.name) == 150)
        assert rec2.interrupt()[0] == 0
    finally:
        probe.destroy()
    assert [p.pose.position.y for p in late[0].poses] == [0.0, 1.0, 4.0]
    a, _ = read_rosbags(first)
    b, conns = read_rosbags(second)
    assert [m.pose.pose.position.x for _, m in b['/odom']] == \
        [m.pose.pose.position.x for _, m in a['/odom']]
    assert len(b['/planned_path']) == 1
    assert conns['/planned_path'].ext.offered_qos_profiles[0].durability.name == \
        'TRANSIENT_LOCAL'
    # (when each message goes out is the replay's schedule, tested on a fake clock in
    # tests/pure/test_bag.py: wall-clock intervals here would measure the machine's load)
    ta = np.array([t for t, _ in a['/odom']], dtype=np.int64)
    tb = np.array([t for t, _ in b['/odom']], dtype=np.int64)
    assert np.all(np.diff(ta) > 0) and np.all(np.diff(tb) > 0)


def test_sigkill_then_recover_keeps_every_flushed_message(context, executor, processes,
                                                          tmp_path):
    bag = tmp_path / 'killed'
    probe = Probe(context, executor)
    pub = probe.node.create_publisher(Odometry, 'odom', 1000)   # keeps every sample
    rec = recorder(processes, bag, ['/odom'], 'flush_interval:=0.2')
    try:
        assert probe.subscribed(rec.name, publishers=(pub,))
        publish_paced(probe, pub, [odom(k) for k in range(100)], 0.002)
        assert probe.spin(lambda: probe.recorded('/odom', rec.name) == 100)
        # the first flush puts a chunk of those 100 on disk
        mcap_file = next(bag.glob('*.mcap'))
        assert probe.spin(lambda: mcap_file.stat().st_size > 2000, 30)
        publish_paced(probe, pub, [odom(k) for k in range(100, 150)], 0.001)
        rec.proc.send_signal(signal.SIGKILL)
        rec.proc.wait(10)
    finally:
        probe.destroy()
    assert not (bag / 'metadata.yaml').exists()
    with pytest.raises(FileNotFoundError, match='metadata'):
        read_rosbags(bag)       # (rosbag2 readers need metadata.yaml: recovery writes it)
    done = subprocess.run([str(BIN / 'sphere_recorder'), '--recover', str(bag)], cwd=ROOT,
                          capture_output=True, text=True, timeout=60)
    assert done.returncode == 0, done.stderr
    assert 'repaired' in done.stdout
    got, _ = read_rosbags(bag)
    xs = [m.pose.pose.position.x for _, m in got['/odom']]
    assert xs[:100] == [odom(k).pose.pose.position.x for k in range(100)]
    assert len(xs) <= 150
    # recovering a complete bag changes nothing
    again = subprocess.run([str(BIN / 'sphere_recorder'), '--recover', str(bag)], cwd=ROOT,
                           capture_output=True, text=True, timeout=60)
    assert again.returncode == 0 and 'complete' in again.stdout


def test_split_by_size_and_duration(context, executor, processes, tmp_path):
    probe = Probe(context, executor)
    pub = probe.node.create_publisher(Odometry, 'odom', 1000)   # keeps every sample
    by_size = recorder(processes, tmp_path / 'size', ['/odom'], 'max_bag_size:=30000',
                       name='rec_size')
    by_time = recorder(processes, tmp_path / 'time', ['/odom'], 'max_bag_duration:=0.5',
                       name='rec_time')
    try:
        assert probe.subscribed('rec_size', publishers=(pub,))
        assert probe.subscribed('rec_time', publishers=(pub,))
        publish_paced(probe, pub, [odom(k) for k in range(400)], 0.005)
        assert probe.spin(lambda: probe.recorded('/odom', 'rec_size') == 400
                          and probe.recorded('/odom', 'rec_time') == 400)
        assert by_size.interrupt()[0] == 0 and by_time.interrupt()[0] == 0
    finally:
        probe.destroy()
    for name, min_files in (('size', 3), ('time', 3)):
        info = yaml.safe_load((tmp_path / name / 'metadata.yaml').read_text())
        info = info['rosbag2_bagfile_information']
        assert len(info['files']) >= min_files, (name, info['files'])
        assert sum(f['message_count'] for f in info['files']) == 400
        got, _ = read_rosbags(tmp_path / name)
        assert [m.pose.pose.position.x for _, m in got['/odom']] == \
            [odom(k).pose.pose.position.x for k in range(400)]
    sizes = [p.stat().st_size for p in (tmp_path / 'size').glob('*.mcap')]
    assert max(sizes) < 30000 + 20000


def test_unwritable_output_is_reported_and_node_stays_up(context, executor, processes,
                                                         tmp_path):
    blocker = tmp_path / 'a_file'
    blocker.write_text('not a directory')
    probe = Probe(context, executor)
    rec = recorder(processes, blocker / 'bag')
    try:
        assert probe.spin(lambda: probe.status(rec.name) is not None
                          and probe.status(rec.name).level == b'\x02')
        assert 'cannot create bag directory' in probe.status(rec.name).message
        # a second error report (1 Hz) shows the node still running after the error
        assert probe.spin(lambda: sum(1 for d in probe.diags for st in d.status
                                      if st.name.endswith(rec.name)
                                      and st.level == b'\x02') >= 2, 30)
        assert rec.proc.poll() is None, 'the recorder must keep running'
        code, out = rec.interrupt()
        assert code == 0 and 'cannot create bag directory' in out
    finally:
        probe.destroy()


def test_all_topics_include_exclude_and_late_topics(context, executor, processes, tmp_path):
    bag = tmp_path / 'all'
    probe = Probe(context, executor)
    early = probe.node.create_publisher(Odometry, 'early', 10)
    skipped = probe.node.create_publisher(Odometry, 'skip_me', 10)
    rec = recorder(processes, bag, None, 'exclude_regex:=^/skip|^/rosout|^/parameter_events')
    try:
        assert probe.subscribed(rec.name, publishers=(early,))
        early.publish(odom(1))
        skipped.publish(odom(2))
        assert probe.spin(lambda: probe.recorded('/early', rec.name) == 1, 30)
        late = probe.node.create_publisher(Odometry, 'late/odom', 10)
        assert probe.subscribed(rec.name, publishers=(late,))
        late.publish(odom(3))
        assert probe.spin(lambda: probe.recorded('/late/odom', rec.name) == 1)
        assert skipped.get_subscription_count() == 0
        assert rec.interrupt()[0] == 0
    finally:
        probe.destroy()
    got, _ = read_rosbags(bag)
    assert '/skip_me' not in got and '/rosout' not in got
    assert got['/early'][0][1].pose.pose.position.x == odom(1).pose.pose.position.x
    assert got['/late/odom'][0][1].pose.pose.position.x == odom(3).pose.pose.position.x


def test_burst_at_10khz_is_counted_with_drops_reported(context, executor, processes,
                                                       tmp_path):
    """10,000 messages as fast as 10 kHz.

    What is recorded plus what is reported dropped is what was sent (sequence gaps of the single
    publisher).
    """
    bag = tmp_path / 'burst'
    probe = Probe(context, executor)
    pub = probe.node.create_publisher(Float64MultiArray, 'burst', 10)
    rec = recorder(processes, bag, ['/burst'])
    try:
        assert probe.subscribed(rec.name, publishers=(pub,))
        t_next = time.monotonic()
        for k in range(10000):
            pub.publish(Float64MultiArray(data=[float(k)]))
            t_next += 1e-4
            while time.monotonic() < t_next:
                pass

        def accounted():        # recorded + dropped, as the recorder reports them
            text = probe.value('/burst', rec.name) or ''
            try:
                return int(text.split()[0]) + int(text.split(',')[2].split()[0])
            except (ValueError, IndexError):
                return 0
        assert probe.spin(lambda: accounted() == 10000, 60), probe.value('/burst', rec.name)
        text = probe.value('/burst', rec.name)
        assert rec.interrupt()[0] == 0
    finally:
        probe.destroy()
    recorded = int(text.split()[0])
    dropped = int(text.split(',')[2].split()[0])
    got, _ = read_rosbags(bag)
    values = [m.data[0] for _, m in got['/burst']]
    assert len(values) == recorded
    assert values == sorted(values)
    assert recorded + dropped == 10000, (recorded, dropped)
    print(f'10 kHz burst: {recorded} recorded, {dropped} dropped')


def test_replay_options_and_info(context, executor, processes, tmp_path):
    """--info; --topics/--exclude/--remap.

    --rate halves the duration; --clock publishes bag time and never replays a recorded /clock;
    --start skips ahead.
    """
    from rosgraph_msgs.msg import Clock
    from sphere_log.bag.writer import BagWriter, Topic
    from sphere_log.bag import qos
    from sphere_log.schema import definition
    from rclpy.serialization import serialize_message
    bag = tmp_path / 'made'
    writer = BagWriter(bag)
    default = qos.to_yaml([qos.profile()])
    for name, typ in (('/odom', 'nav_msgs/msg/Odometry'), ('/clock', 'rosgraph_msgs/msg/Clock'),
                      ('/other', 'std_msgs/msg/Float64MultiArray')):
        writer.add_topic(Topic(name, typ, definition(typ), default))
    t0 = 1_700_000_000_000_000_000
    for k in range(40):
        t = t0 + k * 25_000_000                    # 1 s of bag time at 40 Hz
        writer.write('/odom', serialize_message(odom(k)), t, t)
        writer.write('/other', serialize_message(Float64MultiArray(data=[k])), t, t)
        c = Clock()
        c.clock.sec = 99
        writer.write('/clock', serialize_message(c), t, t)
    writer.close()
    info = subprocess.run([str(BIN / 'sphere_replay'), '--info', str(bag)], cwd=ROOT,
                          capture_output=True, text=True, timeout=60)
    assert info.returncode == 0
    assert 'Messages:          120' in info.stdout
    assert 'Topic: /odom | Type: nav_msgs/msg/Odometry | Count: 40' in info.stdout
    assert 'Duration:          0.975000000s' in info.stdout

    probe = Probe(context, executor)
    got, clocks, other = [], [], []
    probe.node.create_subscription(Odometry, 'renamed', lambda m: got.append(time.monotonic()),
                                   10)
    probe.node.create_subscription(Float64MultiArray, 'other', other.append, 10)
    probe.node.create_subscription(Clock, '/clock', clocks.append, 10)
    play = processes('sphere_replay', params=(), extra=[
        str(bag), '--rate', '2', '--clock', '--exclude', '/other', '--remap',
        '/odom:=/renamed', '--start', '0.5', '--delay', '1.5'])
    try:
        assert probe.spin(lambda: play.proc.poll() is not None, 30)
        assert play.proc.returncode == 0, play.output()
        assert probe.spin(lambda: len(got) >= 20, 30), len(got)
    finally:
        probe.destroy()
    assert len(got) == 20                           # from 0.5 s on
    assert not other
    assert clocks and all(c.clock.sec != 99 for c in clocks)
    stamps = [c.clock.sec * 10 ** 9 + c.clock.nanosec for c in clocks]
    assert stamps == sorted(stamps) and stamps[0] >= t0 + 500_000_000 - 1
    bad = subprocess.run([str(BIN / 'sphere_replay'), str(tmp_path / 'nothing')], cwd=ROOT,
                         capture_output=True, text=True, timeout=60)
    assert bad.returncode != 0 and 'no bag at' in bad.stderr


def test_running_recorder_receives_every_replayed_message(context, executor, processes,
                                                          tmp_path):
    """A recorder already subscribed to /odom before a replay starts.

    Every message of the bag reaches it (the replay, started paused, plays once it reports this
    recorder's subscription matched, and waits for the acknowledgements before it exits).
    """
    from sphere_log.bag import qos
    from sphere_log.bag.writer import BagWriter, Topic
    from sphere_log.schema import definition
    from rclpy.serialization import serialize_message
    bag, out = tmp_path / 'source', tmp_path / 'rerecorded'
    writer = BagWriter(bag)
    # depth 1000: the replay publishes with the recorded depth (keep last), so with the default 10
    # a recorder starved for 0.1 s on a loaded machine could miss samples the writer overwrote;
    # this test is about matching and acknowledgement, not about that
    writer.add_topic(Topic('/odom', 'nav_msgs/msg/Odometry', definition('nav_msgs/msg/Odometry'),
                           qos.to_yaml([qos.profile(depth=1000)])))
    t0 = 1_700_000_000_000_000_000
    for k in range(200):
        t = t0 + k * 10_000_000                    # 2 s at 100 Hz
        writer.write('/odom', serialize_message(odom(k)), t, t)
    writer.close()

    probe = Probe(context, executor)
    # the recorder subscribes to /odom once it has seen a publisher of it
    first = probe.node.create_publisher(Odometry, 'odom', 10)
    rec = recorder(processes, out, ['/odom'])
    assert probe.subscribed(rec.name, publishers=(first,)), rec.output()
    probe.node.destroy_publisher(first)
    # started paused, resumed once the replay itself reports this recorder's subscription
    # matched: a subscription of an earlier test's recorder, killed but still in the graph
    # until its lease runs out, would otherwise count as the match and the first messages go
    # out before this recorder listens (seen on a loaded machine: 193 of 200)
    replay = f'replay_{os.getpid()}_running'
    play = processes('sphere_replay', '-r', f'__node:={replay}', params=(),
                     extra=[str(bag), '--start-paused'])
    try:
        assert probe.spin(lambda: replay_matched(probe, replay, '/odom', rec.name), 60), \
            (probe.status(replay), play.output())
        assert call_trigger(probe, f'/{replay}/resume').message == 'playing'
        assert probe.spin(lambda: play.proc.poll() is not None, 60), play.output()
        assert play.proc.returncode == 0, play.output()
        assert probe.spin(lambda: probe.recorded('/odom', rec.name) >= 200, 30), \
            (probe.recorded('/odom', rec.name), play.output())
        assert rec.interrupt()[0] == 0
    finally:
        probe.destroy()
    recorded, _ = read_rosbags(out)
    assert [m.pose.pose.position.x for _, m in recorded['/odom']] == \
        [0.01 * k for k in range(200)]
