"""Bags in Humble, Iron and Jazzy form (made by tests/pure/bag_forms.py).

--info reads them, replay delivers every message to subscribers that were there first, types that
are not installed are skipped with one warning, sphere_plot draws from them.
"""

import subprocess

from nav_msgs.msg import Odometry
import numpy as np
import pytest
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
from rclpy.serialization import serialize_message
from std_msgs.msg import String

from sphere_log.schema import definition
from tests.pure.bag_forms import T0, talker_bag, write_mcap, write_metadata
from tests.ros.conftest import BIN, ROOT
from tests.ros.test_recorder import Probe

FORMS = {
    'humble v5': {'form': 'humble', 'version': 5},
    'iron v8, no metadata.yaml': {'form': 'iron', 'version': 8, 'metadata': False},
    'jazzy v9 split': {'form': 'jazzy', 'version': 9, 'split': True, 'empty_file': True},
}


def run(*args):
    return subprocess.run([str(BIN / args[0]), *args[1:]], cwd=ROOT, capture_output=True,
                          text=True, timeout=120)


@pytest.mark.parametrize('name', sorted(FORMS))
def test_info_reads_every_form(name, tmp_path):
    """Check sphere_replay --info: exit 0, the message count and each topic's count.

    No types are needed, not even for a topic of an uninstalled type.
    """
    counts = talker_bag(tmp_path / 'talker', foreign=True, **FORMS[name])
    info = run('sphere_replay', '--info', str(tmp_path / 'talker'))
    assert info.returncode == 0, info.stderr
    assert f'Messages:          {sum(counts.values())}' in info.stdout
    assert 'Topic: /bar | Type: foo_msgs/msg/Bar | Count: 20' in info.stdout
    one = run('sphere_replay', '--info', str(sorted((tmp_path / 'talker').glob('*.mcap'))[0]))
    assert one.returncode == 0, one.stderr


@pytest.mark.parametrize('name', sorted(FORMS))
def test_replay_delivers_every_message_and_skips_unknown_types(name, context, executor,
                                                               processes, tmp_path):
    """Subscribers first, then the replay.

    All 20 /chatter messages in order, the latched /status, one warning naming the skipped /bar
    (foo_msgs/msg/Bar), exit 0.
    """
    talker_bag(tmp_path / 'talker', foreign=True, **FORMS[name])
    probe = Probe(context, executor)
    chatter, status = [], []
    probe.node.create_subscription(String, '/chatter', chatter.append, QoSProfile(
        depth=100, reliability=ReliabilityPolicy.RELIABLE))
    probe.node.create_subscription(String, '/status', status.append, QoSProfile(
        depth=1, reliability=ReliabilityPolicy.RELIABLE,
        durability=DurabilityPolicy.TRANSIENT_LOCAL))
    play = processes('sphere_replay', params=(), extra=[str(tmp_path / 'talker'),
                                                        '--rate', '4'])
    try:
        assert probe.spin(lambda: play.proc.poll() is not None, 90), play.output()
        assert play.proc.returncode == 0, play.output()
        assert probe.spin(lambda: len(chatter) == 20 and status, 30), (len(chatter), status)
    finally:
        probe.destroy()
    assert [m.data for m in chatter] == [f'hello {k}' for k in range(20)]
    assert status[0].data == 'ready'
    out = play.output()
    assert out.count('skipping 1 topic(s)') == 1 and '/bar (foo_msgs/msg/Bar)' in out, out


def test_nothing_playable_exits_non_zero(tmp_path):
    """A bag whose every type is missing here: a clear error and a non-zero exit."""
    talker_bag(tmp_path / 'foreign', form='humble', only_foreign=True)
    out = run('sphere_replay', str(tmp_path / 'foreign'), '--wait-for-subscribers', '0')
    assert out.returncode != 0
    assert 'nothing to play' in out.stderr and 'foo_msgs/msg/Bar' in out.stderr, out.stderr


def test_plot_from_a_humble_bag(tmp_path):
    """sphere_plot --bag draws the path from a Humble-form bag of odometry."""
    bag = tmp_path / 'odom_bag'
    bag.mkdir()
    topics = {'/odom': ('nav_msgs/msg/Odometry', definition('nav_msgs/msg/Odometry').encode(),
                        False)}
    messages = []
    for k in range(50):
        m = Odometry()
        m.header.frame_id, m.child_frame_id = 'odom', 'base_link'
        t = T0 + k * 20_000_000
        m.header.stamp.sec, m.header.stamp.nanosec = divmod(t, 1_000_000_000)
        m.pose.pose.position.x, m.pose.pose.position.y = 0.01 * k, np.sin(0.1 * k)
        m.pose.pose.orientation.w = 1.0
        messages.append(('/odom', t, serialize_message(m)))
    write_mcap(bag / 'odom_bag_0.mcap', 'humble', topics, messages)
    write_metadata(bag, 'humble', 5, topics, ['odom_bag_0.mcap'], {'/odom': 50}, T0,
                   messages[-1][1])
    out = run('sphere_plot', '--bag', str(bag), '--kind', 'path', '--out',
              str(tmp_path / 'path.png'))
    assert out.returncode == 0, out.stderr
    assert (tmp_path / 'path.png').stat().st_size > 1000


def test_jazzy_service_event_topic_plays(context, executor, processes, tmp_path):
    """A Jazzy bag with a service-event topic (std_srvs/srv/Trigger_Event) replays it."""
    from std_srvs.srv import Trigger
    bag = tmp_path / 'events'
    bag.mkdir()
    topics = {'/trigger/_service_event': ('std_srvs/srv/Trigger_Event',
                                          b'# service event\n', False)}
    messages = []
    for k in range(5):
        event = Trigger.Event()
        event.info.sequence_number = k
        messages.append(('/trigger/_service_event', T0 + k * 10_000_000,
                         serialize_message(event)))
    write_mcap(bag / 'events_0.mcap', 'jazzy', topics, messages)
    write_metadata(bag, 'jazzy', 9, topics, ['events_0.mcap'],
                   {'/trigger/_service_event': 5}, T0, messages[-1][1], 'list')
    probe = Probe(context, executor)
    got = []
    probe.node.create_subscription(Trigger.Event, '/trigger/_service_event', got.append,
                                   QoSProfile(depth=10,
                                              reliability=ReliabilityPolicy.RELIABLE))
    play = processes('sphere_replay', params=(), extra=[str(bag)])
    try:
        assert probe.spin(lambda: play.proc.poll() is not None, 60), play.output()
        assert play.proc.returncode == 0, play.output()
        assert probe.spin(lambda: len(got) == 5, 30), len(got)
    finally:
        probe.destroy()
    assert [e.info.sequence_number for e in got] == list(range(5))
