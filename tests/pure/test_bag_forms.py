"""The bag reader takes every form rosbag2 has written (bags made in tests/pure/bag_forms.py)."""

import pytest

from sphere_common.errors import BagError
from sphere_log.bag import qos
from sphere_log.bag.reader import open_bag
from sphere_log.playback import describe
from tests.pure.bag_forms import CANONICAL, HUMBLE_QOS, JAZZY_QOS, talker_bag

FORMS = {
    'humble v5': {'form': 'humble', 'version': 5},
    'iron v8': {'form': 'iron', 'version': 8},
    'jazzy v9': {'form': 'jazzy', 'version': 9},
    'v4, no files list': {'form': 'humble', 'version': 4},
    'no metadata.yaml': {'form': 'humble', 'metadata': False},
    'qos only in metadata.yaml': {'form': 'humble', 'version': 5, 'qos_in_channel': False},
    'split in two files and an empty one': {'form': 'iron', 'version': 8, 'split': True,
                                            'empty_file': True},
    'with an uninstalled type': {'form': 'humble', 'version': 5, 'foreign': True},
}


@pytest.mark.parametrize('name', sorted(FORMS))
def test_every_form_opens_with_counts_and_qos(name, tmp_path):
    """Counts per topic, the time span, and QoS in our canonical form, whatever the form."""
    bag_dir = tmp_path / 'talker'
    counts = talker_bag(bag_dir, **FORMS[name])
    bag = open_bag(bag_dir)
    assert {t: e.count for t, e in bag.topics.items()} == counts
    assert bag.message_count == sum(counts.values())
    assert bag.duration_ns == 1_900_000_001 if 'uninstalled' in name else 1_900_000_000
    assert bag.topics['/chatter'].qos_profiles == [CANONICAL]
    assert bag.topics['/status'].qos_profiles[0]['durability'] == 'transient_local'
    assert qos.replay_profile(bag.topics['/status'].qos_profiles)['durability'] == \
        'transient_local'
    text = describe(bag)
    assert f'Messages:          {sum(counts.values())}' in text
    assert 'Topic: /chatter | Type: std_msgs/msg/String | Count: 20' in text
    if FORMS[name].get('version', 0) >= 8:
        assert f'ROS Distro:        {FORMS[name]["form"]}' in text


def test_single_mcap_file_opens(tmp_path):
    """A lone .mcap of a bag opens by itself."""
    talker_bag(tmp_path / 'one', form='humble')
    bag = open_bag(tmp_path / 'one' / 'one_0.mcap')
    assert bag.topics['/chatter'].count == 20 and bag.distro == ''


def test_humble_and_jazzy_profiles_normalise_alike():
    """Integer enums with Humble's infinite and strings with Jazzy's give the same profile.

    A missing key gets the ROS default; an empty list is no profile.
    """
    assert qos.normalise(HUMBLE_QOS[0]) == qos.normalise(JAZZY_QOS[0]) == CANONICAL
    assert qos.normalise({'reliability': 2})['reliability'] == 'best_effort'
    assert qos.normalise({'liveliness': 2})['liveliness'] == 'manual_by_topic'
    assert qos.normalise({'deadline': {'sec': 1, 'nsec': 5}})['deadline'] == \
        {'sec': 1, 'nsec': 5}
    assert qos.from_yaml('[]') == [] and qos.from_yaml('') == [] and qos.from_yaml([]) == []


@pytest.mark.parametrize('field, value, words', [
    ('history', 7, 'history 7'), ('reliability', 'sometimes', "'sometimes'"),
    ('deadline', {'sec': -1, 'nsec': 0}, 'deadline'), ('depth', 'deep', 'depth'),
])
def test_unknown_values_name_file_topic_and_field(field, value, words, tmp_path):
    """A value no rosbag2 writes: BagError naming the file, the topic and the field."""
    import yaml
    from tests.pure import bag_forms
    bad = [dict(bag_forms.HUMBLE_QOS[0], **{field: value})]
    original = bag_forms.qos_text
    bag_forms.qos_text = lambda form, latched=False: yaml.safe_dump(bad)
    try:
        talker_bag(tmp_path / 'bad', form='humble')
    finally:
        bag_forms.qos_text = original
    with pytest.raises(BagError) as err:
        open_bag(tmp_path / 'bad')
    text = str(err.value)
    assert 'bad_0.mcap' in text and 'topic /' in text and words in text, text
