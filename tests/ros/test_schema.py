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


def test_service_and_action_types_have_schemas_an_independent_reader_decodes(tmp_path):
    """The messages services and actions generate are recordable, as rosbag2 records them.

    The planner's action feedback (FollowPath_FeedbackMessage), its goal request and result
    response, and a service event: a bag of them written by our writer with our schemas,
    read back field for field by rosbags (mcap-ros2-support refuses any type name with an
    underscore, so it cannot read these from anyone's bag; rosbags knows no srv types, so the
    service event's schema is checked against rclpy's own field list, recursively).
    """
    from rosbags.highlevel import AnyReader
    from rosbags.typesys import get_typestore, Stores
    from sphere_interfaces.action import FollowPath
    from std_srvs.srv import Trigger
    from sphere_log import ros_conversions as conv
    from sphere_log.bag import qos
    from sphere_log.bag.writer import BagWriter, Topic
    feedback = FollowPath.Impl.FeedbackMessage()
    feedback.goal_id.uuid = list(range(16))
    feedback.feedback.goal_id, feedback.feedback.state = 7, 'executing'
    feedback.feedback.progress, feedback.feedback.tracking_error = 0.25, 1e-3
    request = FollowPath.Impl.SendGoalService.Request()
    request.goal.orientation_required = True
    request.goal.path.header.frame_id = 'odom'
    response = FollowPath.Impl.GetResultService.Response(status=4)
    response.result.state, response.result.position_error = 'succeeded', 2e-5
    event = Trigger.Event()
    event.info.event_type, event.response = 2, [Trigger.Response(success=True, message='ok')]
    samples = [('sphere_interfaces/action/FollowPath_FeedbackMessage', feedback),
               ('sphere_interfaces/action/FollowPath_SendGoal_Request', request),
               ('sphere_interfaces/action/FollowPath_GetResult_Response', response),
               ('std_srvs/srv/Trigger_Event', event)]
    for type_name, msg in samples:
        _same_fields(definition(type_name), type(msg))
    writer = BagWriter(tmp_path / 'interfaces')
    for k, (type_name, msg) in enumerate(samples[:3]):
        assert conv.message_class(type_name) is type(msg)
        writer.add_topic(Topic(f'/t{k}', type_name, definition(type_name),
                               qos.to_yaml([qos.profile()])))
        writer.write(f'/t{k}', serialize_message(msg), k + 1, k + 1)
    writer.close()
    got = {}
    with AnyReader([tmp_path / 'interfaces'],
                   default_typestore=get_typestore(Stores.ROS2_JAZZY)) as reader:
        for c, _, raw in reader.messages():
            got[c.topic] = reader.deserialize(raw, c.msgtype)
    fb = got['/t0']
    assert list(fb.goal_id.uuid) == list(range(16)) and fb.feedback.goal_id == 7
    assert fb.feedback.state == 'executing' and fb.feedback.progress == 0.25
    assert got['/t1'].goal.orientation_required and got['/t1'].goal.path.header.frame_id == \
        'odom'
    assert got['/t2'].status == 4 and got['/t2'].result.state == 'succeeded'
    assert got['/t2'].result.position_error == 2e-5
    assert conv.message_class('std_srvs/srv/Trigger_Event') is Trigger.Event
    with pytest.raises(BagError, match='not a message type'):
        definition('sphere_interfaces/action/FollowPath')


def _same_fields(schema, cls):
    """Check that a ros2msg schema states each field of rclpy's class ``cls``, recursively."""
    import importlib
    sections = schema.split(SEPARATOR + '\n')
    texts = {'': sections[0]}
    for part in sections[1:]:
        header, body = part.split('\n', 1)
        texts[header[len('MSG: '):]] = body

    def fields(text):
        out = []
        for line in text.splitlines():
            line = line.split('#', 1)[0].strip()
            if not line:
                continue
            typ = line.split()[0]
            if '=' not in line[len(typ):]:          # (not a constant NAME=value)
                out.append((line.split()[1], typ))
        return out

    def check(text, cls):
        ours = fields(text)
        theirs = list(cls.get_fields_and_field_types().items())
        assert [n for n, _ in ours] == [n for n, _ in theirs], (cls, ours, theirs)
        for (name, typ), (_, rtyp) in zip(ours, theirs):
            base = typ.split('[')[0].split('<=')[0]
            nested = rtyp.split('<')[-1].rstrip('>').split(',')[0] \
                if rtyp.startswith('sequence<') else rtyp
            if '/' not in nested:
                continue
            pkg, leaf = nested.split('/')
            kind = 'msg' if pkg != cls.__module__.split('.')[0] or '_' not in leaf else \
                cls.__module__.split('.')[1]
            key = f'{pkg}/{leaf}' if kind == 'msg' else f'{pkg}/{kind}/{leaf}'
            assert base.split('/')[-1] == leaf, (name, typ, rtyp)
            module = importlib.import_module(f'{pkg}.{kind}')
            sub = getattr(module, leaf, None)
            if sub is None:
                sub = getattr(importlib.import_module(
                    getattr(module, leaf.split('_')[0]).__module__), leaf)
            check(texts[key], sub)
    check(texts[''], cls)
