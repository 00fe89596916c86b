"""ROS node ``sphere_bridge``: the live view, a Foxglove WebSocket server beside the stack.

Thin: topic discovery, raw subscriptions, the server and diagnostics here; the scene is the pure
:mod:`sphere_viz.scene`, the counts :mod:`sphere_viz.relay` and :mod:`sphere_viz.client_health`.

Relay: every selected ROS topic becomes a Foxglove channel (encoding ``cdr``, a ``ros2msg``
schema with every nested definition, the recorder's schema builder), fed with the raw bytes of a
subscription read by the recorder's receive path (a reader thread, rcl wait set and batch take,
no deserialisation). Topics are advertised when they appear and unadvertised when their last
publisher goes. ``/clock`` is relayed and sets the server's time (the app follows sim time).

Scene: the raw messages of ``odom``, ``planned_path``, ``joint_states`` and
``rotor_voltage_controller/commands`` (read by the same reader thread, relayed or not) are
deserialised and feed :class:`sphere_viz.scene.LiveScene`; timers send the ball, its transform
and the plot channels at ``scene_rate_hz`` and the floor (trace, plan) at ``floor_rate_hz`` when
it changed. The ball, its frame and the floor go out on the SDK's typed channels
(``FrameTransformChannel``, ``SceneUpdateChannel``: protobuf with the SDK's schemas, converted
by :mod:`sphere_viz.typed`); the two plot channels are JSON.

The server never waits for a client: a slow one loses its oldest messages (counted on
/diagnostics), one that disconnects or sends garbage is the SDK's to drop.
"""

from __future__ import annotations

from collections import deque
from dataclasses import dataclass, field
import json
import sys
import threading
from typing import Any, Sequence

from diagnostic_msgs.msg import DiagnosticArray
import foxglove
from foxglove import Channel, Schema
from foxglove.websocket import Capability
from nav_msgs.msg import Odometry, Path
import rclpy.clock
from rclpy.node import Node
from rclpy.serialization import deserialize_message
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray

from sphere_common import ros_diagnostics
from sphere_common.cdr import clock_ns
from sphere_common.errors import BagError, SphereError
from sphere_common.node_main import run_node
from sphere_common.robot import robot_from_flat
from sphere_common.ros_params import declare_table
from sphere_log import ros_conversions as log_conv
from sphere_log.bag import qos
from sphere_log.receiving import ReceiveLoop, Taken
from sphere_log.ros_raw import RawReader, RECEIVE_PATH
from sphere_log.schema import definition
from sphere_log.topic_filter import TopicFilter
from sphere_viz import ros_conversions as conv
from sphere_viz import scene
from sphere_viz.channels import PLOTS
from sphere_viz.client_health import ClientHealth, SubscriptionListener
from sphere_viz.priority import lower_priority
from sphere_viz.relay import CLOCK_TOPIC, log_times, RelayCounts
from sphere_viz.typed import TYPED
from sphere_viz.viz_params import BRIDGE_TABLE, NODE_NAME

#: How often the messages of latched topics go out again to clients that subscribed [s].
RESEND_PERIOD = 0.05

DESCRIPTION = """\
Live view in Foxglove: a WebSocket server (foxglove-sdk) that relays ROS topics raw (cdr,
ros2msg schemas) and draws the ball, its body axes, its rotors' speeds, the contact trace and
the planned path as a 3D scene (foxglove.SceneUpdate in base_link, foxglove.FrameTransform
odom -> base_link), with plot channels of the tracking error and the rotors.

  sphere_bridge --ros-args --params-file config/sphere.yaml -p port:=8765
  then in the Foxglove app: Open connection -> ws://localhost:8765 (layout:
  docs/foxglove_layout.json)

Topics: the list given, or all when it is empty, plus those matching include_regex, minus
those matching exclude_regex; topics that appear later are advertised, topics whose last
publisher went away unadvertised. A port in use is an error (exit 2). A slow client loses its
oldest messages and never slows the bridge; its reports are counted on /diagnostics. A
latched topic (robot_description, tf_static) reaches a client that subscribes late. The
bridge runs at a low CPU priority (priority, nice 10 on every thread): when the machine is busy,
the nodes it shows get the CPU first."""


@dataclass
class Relayed:
    """A ROS topic being relayed (``channel`` None: read for the time only, /clock)."""

    name: str
    type_name: str
    msg_class: Any
    handle: Any
    channel: Any
    single_publisher: bool
    counts: RelayCounts = field(default_factory=RelayCounts)
    #: a latched topic's (every publisher transient local) latest messages and their log
    #: times, logged again when a client subscribes (as a late ROS subscriber gets them);
    #: None: not latched
    latched: deque | None = None


class BridgeNode(Node):
    """Foxglove server, raw relay of ROS topics, and the live scene."""

    def __init__(self, **kwargs: Any) -> None:
        super().__init__(NODE_NAME, **kwargs)
        self.values = declare_table(self, BRIDGE_TABLE)
        v = self.values
        # the view yields the CPU to the control loop, never the reverse (every thread now,
        # the middleware's included; the server's and the reader's inherit it)
        lower_priority(v['priority'])
        robot = robot_from_flat(v)
        self.filter = TopicFilter.from_values(v['topics'], v['include_regex'],
                                              v['exclude_regex'])
        self.scene = scene.LiveScene(scene.RobotLook(
            robot.radius, robot.rotor_axes, robot.rotor_speed_limit, robot.voltage_limit),
            v['trace_length'])
        self.health = ClientHealth()
        self.health.attach()
        # (a subscription, on the server's thread, only notes the topic; the latched messages
        # go out again from a timer, under the lock the relay logs with)
        self.resend: set[str] = set()
        self.resend_lock = threading.Lock()
        self.listener = SubscriptionListener(self._note_subscription)
        self.context_fg = foxglove.Context()
        try:
            self.server = foxglove.start_server(
                name='sphere_bridge', host=v['address'], port=v['port'],
                capabilities=[Capability.Time], supported_encodings=['cdr', 'json'],
                context=self.context_fg, message_backlog_size=v['message_backlog'],
                server_listener=self.listener)
        except RuntimeError as exc:
            self.health.detach()
            reason = str(exc).replace('FoxgloveError: ', '')
            raise SphereError(f'cannot listen on {v["address"]}:{v["port"]}: {reason}') \
                from exc
        self.port = self.server.port
        self.get_logger().info(f'Foxglove WebSocket server on ws://{v["address"]}:{self.port} '
                               f'(open it in the app as ws://localhost:{self.port})')
        # the scene on the SDK's typed channels (protobuf, the SDK's schemas); the plots on
        # JSON channels of this project's types
        self.derived: dict[str, Any] = {}
        self.convert: dict[str, Any] = {}
        for topic, (channel_type, convert) in TYPED.items():
            self.derived[topic] = channel_type(topic, context=self.context_fg)
            self.convert[topic] = convert
        for topic, (name, schema) in PLOTS.items():
            self.derived[topic] = Channel(
                topic, context=self.context_fg, message_encoding='json',
                schema=Schema(name=name, encoding='jsonschema',
                              data=json.dumps(schema).encode()))
        self.lock = threading.Lock()
        self.stop = threading.Event()
        self.relayed: dict[str, Relayed] = {}
        self.retired: list[Relayed] = []
        self.skipped: dict[str, str] = {}
        self.problem = ''
        self.sim_ns: int | None = None
        self.floor_ticks = 0
        self.diag_pub = self.create_publisher(DiagnosticArray, '/diagnostics', 10)
        # The scene's inputs come from the raw relay stream (one subscription per topic, no
        # executor callback): resolved name -> (type, class, handler, every message or the last)
        self.scene_lock = threading.Lock()
        self.scene_inputs = {
            self.resolve_topic_name(name): (typ, cls, handler, every)
            for name, typ, cls, handler, every in (
                ('odom', 'nav_msgs/msg/Odometry', Odometry, self.on_odom, True),
                ('planned_path', 'nav_msgs/msg/Path', Path, self.on_path, False),
                ('joint_states', 'sensor_msgs/msg/JointState', JointState, self.on_joints,
                 False),
                ('rotor_voltage_controller/commands', 'std_msgs/msg/Float64MultiArray',
                 Float64MultiArray, self.on_voltages, False))}
        self.raw = RawReader(self, self.stop, self.fail)
        # steady-clock timers: with use_sim_time and no /clock (yet) the view still runs
        steady = rclpy.clock.Clock(clock_type=rclpy.clock.ClockType.STEADY_TIME)
        self.create_timer(v['discovery_interval'], self.discover, clock=steady)
        self.create_timer(1.0 / v['scene_rate_hz'], self.publish_scene, clock=steady)
        self.create_timer(1.0 / v['floor_rate_hz'], self.publish_floor, clock=steady)
        self.create_timer(1.0, self.report, clock=steady)
        self.create_timer(RESEND_PERIOD, self.resend_latched, clock=steady)
        self.discover()
        self.receive = ReceiveLoop(self.lock, self._sources, self.raw.wait, self.raw.take,
                                   self.on_messages, lambda rec: rec.name, self.stop,
                                   min_period=v['batch_period'])
        self.reader = threading.Thread(target=self.receive.run, daemon=True)
        self.reader.start()

    def fail(self, message: str) -> None:
        """Say what went wrong (log, /diagnostics) and keep running."""
        if message != self.problem:
            self.get_logger().error(message)
        self.problem = message

    # -- relay ---------------------------------------------------------------------------------
    def discover(self) -> None:
        """Advertise new topics, unadvertise those without publishers (executor thread)."""
        for rec in self.retired:
            rec.handle.destroy_when_not_in_use()
        self.retired = []
        present = dict(self.get_topic_names_and_types())
        for name in list(self.relayed):
            publishers = self.count_publishers(name) if name in present else 0
            rec = self.relayed[name]
            if publishers == 1 and not rec.single_publisher:
                rec.counts.drops.last = None    # a new run of sequence numbers
            rec.single_publisher = publishers == 1   # gaps count with one publisher only
            if publishers == 0:
                with self.lock:
                    rec = self.relayed.pop(name)
                if rec.channel is not None:
                    rec.channel.close()
                self.retired.append(rec)   # destroyed next round: the reader may be waiting
                self.get_logger().info(f'{name} has no publisher: unadvertised')
        for name, types in present.items():
            wanted = self.filter.selected(name)
            if name in self.relayed or not (wanted or name == CLOCK_TOPIC
                                            or name in self.scene_inputs):
                continue
            publishers = self.get_publishers_info_by_topic(name)
            if not publishers:
                continue
            try:
                self._relay(name, types[0], publishers, wanted)
            except (BagError, RuntimeError) as exc:
                if self.skipped.get(name) != str(exc):
                    self.get_logger().warning(f'not relaying {name}: {exc}')
                self.skipped[name] = str(exc)

    def _relay(self, name: str, type_name: str, publishers: Sequence[Any], wanted: bool) -> None:
        cls = log_conv.message_class(type_name)
        channel = None
        if wanted:
            channel = Channel(name, context=self.context_fg, message_encoding='cdr',
                              schema=Schema(name=type_name, encoding='ros2msg',
                                            data=definition(type_name).encode()))
        offered = [log_conv.profile_to_dict(p.qos_profile) for p in publishers]
        wanted_qos = qos.subscription_profile(offered, self.values['queue_depth'])
        profile = log_conv.dict_to_profile(wanted_qos)
        latched = None
        if wanted_qos['durability'] == 'transient_local':
            latched = deque(maxlen=sum(max(1, int(p['depth'])) for p in offered))
        handle = self.raw.subscribe(name, cls, profile)
        with self.lock:
            self.relayed[name] = Relayed(name, type_name, cls, handle, channel,
                                         len(publishers) == 1, latched=latched)
        self.skipped.pop(name, None)
        self.get_logger().info(f'relaying {name} ({type_name})' if wanted
                               else f'reading {name} for the time or the scene')

    def _sources(self) -> tuple[Relayed, ...]:
        with self.lock:
            return tuple(self.relayed.values())

    def on_messages(self, rec: Relayed, batch: list[Taken]) -> None:
        """Pass a batch on to the viewers (reader thread, the lock held)."""
        try:
            self._relay_batch(rec, batch)
        except Exception as exc:  # the reader thread must outlive any one bad batch
            self.fail(f'could not relay {rec.name}: {exc}')

    def _relay_batch(self, rec: Relayed, batch: list[Taken]) -> None:
        rec.counts.count(batch, rec.single_publisher)
        if rec.name == CLOCK_TOPIC:
            t = clock_ns(batch[-1][0])
            if t is not None:
                self.sim_ns = t
                self.server.broadcast_time(t)
        scene_input = self.scene_inputs.get(rec.name)
        if scene_input is not None and scene_input[0] == rec.type_name:
            self._update_scene(scene_input, batch)
        if rec.channel is None:
            return
        for (data, _, _, _), t_ns in zip(batch, log_times(batch, self.sim_ns)):
            rec.channel.log(data, log_time=t_ns)
            if rec.latched is not None:
                rec.latched.append((data, t_ns))

    def _note_subscription(self, topic: str) -> None:
        with self.resend_lock:
            self.resend.add(topic)

    def resend_latched(self) -> None:
        """Log a latched topic's latest messages again for the client that just subscribed.

        (The SDK's server has no per-client send; the clients already subscribed get them once
        more, as a latched ROS topic's new subscription does not disturb the old ones either.)
        """
        with self.resend_lock:
            topics, self.resend = self.resend, set()
        for topic in topics:
            with self.lock:
                rec = self.relayed.get(topic)
                if rec is None or rec.channel is None or not rec.latched:
                    continue
                for data, t_ns in rec.latched:
                    rec.channel.log(data, log_time=t_ns)

    # -- scene ---------------------------------------------------------------------------------
    def _update_scene(self, scene_input: tuple, batch: list[Taken]) -> None:
        _, cls, handler, every = scene_input
        try:
            messages = [deserialize_message(item[0], cls) for item in
                        (batch if every else batch[-1:])]
        except Exception as exc:  # bytes that do not deserialize: say so, keep relaying
            self.fail(f'cannot read {cls.__name__} for the scene: {exc}')
            return
        with self.scene_lock:
            for msg in messages:
                handler(msg)

    def on_odom(self, msg: Odometry) -> None:
        self.scene.on_odometry(*conv.odometry(msg))

    def on_path(self, msg: Path) -> None:
        xy, times, frame = conv.planned_path(msg)
        self.scene.on_plan(xy, times, frame)

    def on_joints(self, msg: JointState) -> None:
        self.scene.on_rotor_speeds(conv.joint_speeds(msg))

    def on_voltages(self, msg: Float64MultiArray) -> None:
        self.scene.on_voltages(conv.command_values(msg))

    def _send(self, topic: str, message: dict | None) -> None:
        if message is not None:
            convert = self.convert.get(topic)
            self.derived[topic].log(message if convert is None else convert(message),
                                    log_time=_ns(message))

    def publish_scene(self) -> None:
        """Send the ball, its transform and the plot channels (built only for a listener)."""
        s = self.scene
        build = ((scene.TRANSFORM_TOPIC, s.transform), (scene.BALL_TOPIC, s.ball),
                 (scene.TRACKING_TOPIC, s.tracking), (scene.ROTORS_TOPIC, s.rotors))
        wanted = [(topic, make) for topic, make in build if self.derived[topic].has_sinks()]
        if not wanted:
            return
        with self.scene_lock:
            messages = [(topic, make()) for topic, make in wanted]
        for topic, message in messages:
            self._send(topic, message)

    def publish_floor(self) -> None:
        # what changed at floor_rate_hz; all of it every tenth time, for a client that
        # subscribed since
        channel = self.derived[scene.FLOOR_TOPIC]
        self.floor_ticks += 1
        full = self.floor_ticks % 10 == 1
        if channel.has_sinks() and (self.scene.floor_changed or full):
            with self.scene_lock:
                message = self.scene.floor(full)
            self._send(scene.FLOOR_TOPIC, message)

    # -- health --------------------------------------------------------------------------------
    def report(self) -> None:
        """1 Hz: the server, its clients and every relayed topic on /diagnostics."""
        values: dict[str, Any] = {'url': f'ws://localhost:{self.port}',
                                  'receive_path': RECEIVE_PATH}
        values.update(self.health.snapshot())
        values.update(self.listener.snapshot())
        with self.lock:
            relayed = list(self.relayed.values())
        values['topics_relayed'] = sum(rec.channel is not None for rec in relayed)
        values['messages_relayed'] = sum(rec.counts.messages for rec in relayed)
        drops = sum(rec.counts.drops.drops for rec in relayed)
        values['ros_messages_dropped'] = drops
        for rec in relayed:
            if rec.channel is not None:
                values[rec.name] = (f'{rec.counts.messages} messages, '
                                    f'{rec.counts.drops.drops} dropped before the bridge')
        for name, why in self.skipped.items():
            values[name] = f'not relayed: {why}'
        level, message = 'ok', (f'serving {values["clients_connected"]} clients on port '
                                f'{self.port}, {values["topics_relayed"]} topics')
        # (a topic whose type has no schema here is listed with the reason but is no warning:
        # the others are served as usual)
        message += f'; {len(self.skipped)} topics not relayed' if self.skipped else ''
        if values['slow_client_reports'] or drops:
            level = 'warn'
            message += (f'; slow clients lost messages ({values["slow_client_reports"]} '
                        f'reports)' if values['slow_client_reports'] else '')
            message += f'; {drops} ROS messages dropped' if drops else ''
        if self.problem:
            level, message = 'error', self.problem
        status = ros_diagnostics.status(self.get_fully_qualified_name(), level, message, values)
        self.diag_pub.publish(ros_diagnostics.array(self.get_clock().now().to_msg(), [status]))

    def on_shutdown(self) -> None:
        """Stop reading, unadvertise everything, stop the server."""
        self.stop.set()
        self.reader.join(timeout=5.0)
        with self.lock:
            relayed, self.relayed = list(self.relayed.values()), {}
        for rec in relayed + self.retired:
            if rec.channel is not None:
                rec.channel.close()
            rec.handle.destroy_when_not_in_use()
        self.retired = []
        self.server.stop()
        self.health.detach()


def _ns(message: dict) -> int:
    t = message.get('timestamp')
    if t is None:
        entities = message.get('entities') or [{}]
        t = entities[0].get('timestamp', {'sec': 0, 'nsec': 0})
    return int(t['sec']) * 1_000_000_000 + int(t['nsec'])


def main(args: Sequence[str] | None = None) -> int:
    return run_node(BridgeNode, 'sphere_bridge', DESCRIPTION, BRIDGE_TABLE,
                    list(sys.argv if args is None else args))
