"""ros2msg schemas built from the installed .msg files decode real CDR in an independent reader.

A building block of the recorder (issue 6): messages serialised by rclpy are written to an MCAP
file with the schema from :mod:`sphere_log.schema` and read back by ``mcap-ros2-support``,
which decodes them from the schema text alone (a missing nested type makes it fail).
"""

import io

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from mcap.reader import make_reader
from mcap.writer import Writer
from mcap_ros2.decoder import DecoderFactory
from nav_msgs.msg import Odometry
import pytest
from rclpy.serialization import serialize_message
from visualization_msgs.msg import Marker, MarkerArray

from sphere_common.errors import BagError
from sphere_log.schema import definition, SEPARATOR


def sample_messages():
    odom = Odometry()
    odom.header.frame_id, odom.child_frame_id = 'odom', 'base_link'
    odom.header.stamp.sec, odom.header.stamp.nanosec = 12, 345
    odom.pose.pose.position.x, odom.pose.pose.orientation.w = 1.5, 1.0
    odom.pose.covariance[0] = 1e-9
    odom.twist.twist.angular.z = -0.25
    diag = DiagnosticArray(status=[DiagnosticStatus(level=DiagnosticStatus.WARN, name='n',
                                                    message='m', values=[KeyValue(key='k',
                                                                                  value='v')])])
    marker = MarkerArray(markers=[Marker(ns='ball', id=3, type=Marker.SPHERE)])
    return [('nav_msgs/msg/Odometry', odom), ('diagnostic_msgs/msg/DiagnosticArray', diag),
            ('visualization_msgs/msg/MarkerArray', marker)]


def test_schema_decodes_cdr_in_an_independent_reader():
    """Every message comes back field for field through mcap-ros2-support."""
    buf = io.BytesIO()
    writer = Writer(buf)
    writer.start(profile='ros2', library='sphere_log test')
    for k, (type_name, msg) in enumerate(sample_messages()):
        schema = writer.register_schema(name=type_name, encoding='ros2msg',
                                        data=definition(type_name).encode())
        channel = writer.register_channel(topic=f'/t{k}', message_encoding='cdr',
                                          schema_id=schema)
        writer.add_message(channel_id=channel, log_time=k, publish_time=k, data=bytes(
            serialize_message(msg)))
    writer.finish()
    buf.seek(0)
    reader = make_reader(buf, decoder_factories=[DecoderFactory()])
    decoded = {channel.topic: msg for _, channel, _, msg in reader.iter_decoded_messages()}
    odom = decoded['/t0']
    assert odom.header.frame_id == 'odom' and odom.child_frame_id == 'base_link'
    assert odom.header.stamp.nanosec == 345 and odom.pose.pose.position.x == 1.5
    assert odom.pose.covariance[0] == 1e-9 and odom.twist.twist.angular.z == -0.25
    assert decoded['/t1'].status[0].values[0].value == 'v'
    assert decoded['/t2'].markers[0].ns == 'ball' and decoded['/t2'].markers[0].id == 3


def test_schema_layout_and_errors():
    """Nested types appear once each after an 80-character separator; unknown types raise."""
    text = definition('nav_msgs/msg/Odometry')
    assert text.count('MSG: std_msgs/Header') == 1 and f'{SEPARATOR}\nMSG: ' in text
    assert text.count('MSG: builtin_interfaces/Time') == 1
    with pytest.raises(BagError, match='no definition'):
        definition('nav_msgs/msg/NoSuchType')
    with pytest.raises(BagError, match='not a message type'):
        definition('Odometry')


def test_qos_profile_round_trip():
    """Check that rclpy QoSProfile -> rosbag2 dict -> rclpy QoSProfile keeps every policy."""
    from rclpy.duration import Duration
    from rclpy.qos import DurabilityPolicy, HistoryPolicy, LivelinessPolicy, QoSProfile
    from rclpy.qos import ReliabilityPolicy
    from sphere_log import ros_conversions as conv
    from sphere_log.bag import qos
    p = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=7,
                   reliability=ReliabilityPolicy.BEST_EFFORT,
                   durability=DurabilityPolicy.TRANSIENT_LOCAL,
                   deadline=Duration(seconds=1, nanoseconds=5),
                   liveliness=LivelinessPolicy.MANUAL_BY_TOPIC)
    d = conv.profile_to_dict(p)
    assert d['reliability'] == 'best_effort' and d['durability'] == 'transient_local'
    assert d['deadline'] == {'sec': 1, 'nsec': 5} and d['liveliness'] == 'manual_by_topic'
    back = conv.dict_to_profile(qos.from_yaml(qos.to_yaml([d]))[0])
    for name in ('history', 'depth', 'reliability', 'durability', 'liveliness'):
        assert getattr(back, name) == getattr(p, name), name
    assert back.deadline.nanoseconds == p.deadline.nanoseconds
    assert conv.message_class('nav_msgs/msg/Odometry').__name__ == 'Odometry'
