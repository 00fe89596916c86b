"""The bag library without ROS: writer, splitting, metadata, recovery, reader, QoS, playback."""

import shutil

import pytest
import yaml

from sphere_common.errors import BagError
from sphere_log.bag import qos
from sphere_log.bag.reader import open_bag
from sphere_log.bag.recover import recover
from sphere_log.bag.writer import BagWriter, Topic
from sphere_log.playback import describe, parse_remaps, Schedule, select_topics

SCHEMA = 'float64[] data\n'
T0 = 1_700_000_000_000_000_000


def topic(name='/a', depth=10, durability='volatile'):
    return Topic(name, 'std_msgs/msg/Float64MultiArray', SCHEMA,
                 qos.to_yaml([qos.profile(depth=depth, durability=durability)]), 'RIHS01_x')


def payload(k):
    return bytes([k % 256]) * (16 + k % 7)


def test_write_read_back_and_metadata(tmp_path):
    w = BagWriter(tmp_path / 'b')
    w.add_topic(topic('/a'))
    w.add_topic(topic('/b', 1, 'transient_local'))
    for k in range(50):
        w.write('/a', payload(k), T0 + k * 1000, T0 + k * 1000 - 5)
    w.write_batch('/b', [(payload(k), T0 + k * 10, T0) for k in range(3)])
    info = w.close()['rosbag2_bagfile_information']
    assert info['message_count'] == 53 and info['version'] == 9
    assert info['starting_time']['nanoseconds_since_epoch'] == T0
    assert info['duration']['nanoseconds'] == 49 * 1000
    meta = {t['topic_metadata']['name']: t for t in info['topics_with_message_count']}
    assert meta['/b']['topic_metadata']['offered_qos_profiles'][0]['durability'] == \
        'transient_local'
    assert meta['/a']['message_count'] == 50
    on_disk = yaml.safe_load((tmp_path / 'b' / 'metadata.yaml').read_text())
    assert on_disk['rosbag2_bagfile_information'] == info
    bag = open_bag(tmp_path / 'b')
    msgs = list(bag.messages())
    assert [m.data for m in msgs if m.topic == '/a'] == [payload(k) for k in range(50)]
    assert [m.log_time_ns for m in msgs] == sorted(m.log_time_ns for m in msgs)
    assert bag.topics['/b'].qos_profiles[0]['depth'] == 1
    assert list(open_bag(tmp_path / 'b' / 'b_0.mcap').messages(T0 + 25_000, {'/a'}))[0].data \
        == payload(25)
    with pytest.raises(BagError, match='already exists'):
        BagWriter(tmp_path / 'b')
    with pytest.raises(BagError, match='not added'):
        BagWriter(tmp_path / 'c').write('/nope', b'x', 0, 0)


def test_split_by_size_and_duration(tmp_path):
    for name, kwargs in (('s', {'max_bag_size': 1200}), ('d', {'max_bag_duration_ns': 10_000})):
        w = BagWriter(tmp_path / name, **kwargs)
        w.add_topic(topic())
        for k in range(200):
            w.write('/a', payload(k), T0 + k * 1000, T0)
            if k % 20 == 0:
                w.flush()
        info = w.close()['rosbag2_bagfile_information']
        assert len(info['files']) > 3, name
        assert sum(f['message_count'] for f in info['files']) == 200
        assert [m.data for m in open_bag(tmp_path / name).messages()] == \
            [payload(k) for k in range(200)]


@pytest.mark.parametrize('cut', [0, 1, 7, 100, 1000])
def test_recover_a_killed_file_keeps_every_flushed_message(tmp_path, cut):
    """Complete a file as a killed recorder leaves it, in place.

    A flushed part, then a torn chunk: every message written before the last flush is kept.
    """
    w = BagWriter(tmp_path / 'k')
    w.add_topic(topic())
    for k in range(120):
        w.write('/a', payload(k), T0 + k, T0)
    w.flush()
    path = w.files[0]
    flushed = path.read_bytes()
    for k in range(120, 400):
        w.write('/a', payload(k), T0 + k, T0)
    w.flush()
    torn = path.read_bytes()[:len(flushed) + cut]   # the second chunk only partly on disk
    shutil.rmtree(tmp_path / 'k')
    (tmp_path / 'k').mkdir()
    path.write_bytes(torn)
    with pytest.raises(BagError):
        open_bag(tmp_path / 'k')
    repairs = recover(tmp_path / 'k')
    assert repairs[0].repaired and repairs[0].messages == 120
    assert [m.data for m in open_bag(tmp_path / 'k').messages()] == \
        [payload(k) for k in range(120)]
    assert recover(tmp_path / 'k')[0].repaired is False


def test_qos_yaml_round_trip_and_rules():
    p = qos.profile('keep_last', 5, 'best_effort', 'transient_local', 1_500_000_000)
    assert qos.from_yaml(qos.to_yaml([p])) == [p]
    assert p['deadline'] == {'sec': 1, 'nsec': 500_000_000}
    assert qos.duration_ns(qos.duration(qos.INFINITE_NS)) == qos.INFINITE_NS
    assert qos.from_yaml('') == []
    with pytest.raises(BagError):
        qos.from_yaml('- {history: sometimes}')
    reliable = qos.profile()
    latched = qos.profile(durability='transient_local')
    best = qos.profile(reliability='best_effort')
    assert qos.subscription_profile([reliable, best])['reliability'] == 'best_effort'
    assert qos.subscription_profile([latched])['durability'] == 'transient_local'
    assert qos.subscription_profile([latched, reliable])['durability'] == 'volatile'
    assert qos.replay_profile([qos.profile(depth=0, durability='transient_local')])['depth'] == 1
    assert qos.replay_profile([qos.profile(depth=0)])['depth'] == 10
    # /tf_static latched whatever was recorded, deep enough for all its messages
    for topic in ('/tf_static', '/ball1/tf_static'):
        static = qos.replay_profile([qos.profile(depth=0, reliability='best_effort')], topic,
                                    count=7)
        assert (static['durability'], static['reliability'], static['depth']) == \
            ('transient_local', 'reliable', 7)
    assert qos.replay_profile([], '/tf_static')['depth'] == 1
    assert qos.replay_profile([best], '/tf_statics', count=7)['durability'] == 'volatile'


def test_schedule_rate_and_pause():
    s = Schedule(1000, 2.0)
    s.start(50)
    assert s.wall_due(1000 + 200) == 150            # rate 2: 200 ns of bag time in 100 ns
    assert s.bag_now(150) == 1200
    s.pause(150)
    assert s.bag_now(400) == 1200                  # frozen while paused
    s.resume(450)
    assert s.wall_due(1200) == 450 and s.wall_due(1400) == 550
    with pytest.raises(BagError):
        Schedule(0, 0.0)


def test_topic_selection_remaps_and_info(tmp_path):
    w = BagWriter(tmp_path / 'i')
    for name in ('/odom', '/clock', '/x'):
        w.add_topic(topic(name))
        w.write(name, b'\x00' * 8, T0, T0)
    w.close()
    bag = open_bag(tmp_path / 'i')
    assert select_topics(bag, [], [], clock=True) == ['/odom', '/x']
    assert select_topics(bag, ['odom', '/clock'], ['/clock'], clock=False) == ['/odom']
    with pytest.raises(BagError, match='no topic /y'):
        select_topics(bag, ['/y'], [], clock=False)
    assert parse_remaps(['odom:=/a/odom']) == {'/odom': '/a/odom'}
    with pytest.raises(BagError):
        parse_remaps(['odom=/a'])
    text = describe(bag)
    assert 'Messages:          3' in text and 'Topic: /x | Type: std_msgs/msg/Float64' in text
