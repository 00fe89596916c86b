"""ROS node ``sphere_recorder``: record topics into a rosbag2-compatible MCAP bag.

Thin: topic discovery, raw subscriptions and diagnostics here; the bag itself (MCAP, splitting,
metadata.yaml, recovery) is the pure :mod:`sphere_log.bag`.

Receiving: the executor would cost tens of microseconds per message, so the recorded topics'
subscriptions are not given to it. A reader thread runs :class:`sphere_log.receiving.ReceiveLoop`
(pure, tested on fakes) with this node's rcl wait set and batch take (raw bytes), writing in
batches; the executor thread flushes the open chunk every ``flush_interval`` and keeps
discovery, diagnostics and parameters. The writer is shared under a lock; while a flush holds
it, the reader keeps taking.
"""

from __future__ import annotations

import argparse
from dataclasses import dataclass, field
from pathlib import Path
import sys
import threading
import time
from typing import Any, Sequence

from diagnostic_msgs.msg import DiagnosticArray
from rclpy.node import Node

from sphere_common import ros_diagnostics
from sphere_common.errors import BagError
from sphere_common.node_main import help_parser, run_node
from sphere_common.ros_params import declare_table
from sphere_log import ros_conversions as conv
from sphere_log.bag import qos
from sphere_log.bag.recover import recover
from sphere_log.bag.writer import BagWriter, Topic
from sphere_log.log_params import RECORDER_TABLE
from sphere_log.receiving import bag_items, DropCounter, ReceiveLoop, Taken
from sphere_log.ros_raw import RawReader, RECEIVE_PATH
from sphere_log.schema import definition
from sphere_log.topic_filter import TopicFilter

DESCRIPTION = """\
Record topics into a rosbag2-compatible bag directory (MCAP, profile ros2, cdr messages,
ros2msg schemas with every nested type, offered_qos_profiles from the actual publishers,
Statistics, zstd chunks, metadata.yaml version 9) that ros2 bag, rosbags and Foxglove open.

  sphere_recorder --ros-args -p output:=BAG_DIR -p topics:=[/odom,/joint_states]
  sphere_recorder --recover BAG_DIR     complete the bag of a killed recording in place

Topics: the list given, or all when it is empty, plus those matching include_regex, minus
those matching exclude_regex; topics that appear later are picked up. Messages are recorded
raw (no deserialisation) with a QoS compatible with every publisher. Log time = receive time
(system clock), publish time = the sender's timestamp. Every flush_interval the open chunk is
written out: a SIGKILL loses at most that much, and --recover completes the files; SIGINT and
SIGTERM close the bag properly. Errors (unwritable path, disk full) go to the log and to
/diagnostics; the node keeps running and what was written stays readable."""


@dataclass
class Recorded:
    """A topic being recorded."""

    name: str
    type_name: str
    msg_class: Any
    handle: Any             #: the rcl subscription, drained by the reader thread
    single_publisher: bool
    drops: DropCounter = field(default_factory=DropCounter)


class RecorderNode(Node):
    """Discovers topics, subscribes raw, writes them to a :class:`BagWriter`."""

    def __init__(self, **kwargs: Any) -> None:
        super().__init__('sphere_recorder', **kwargs)
        self.values = declare_table(self, RECORDER_TABLE)
        self.add_post_set_parameters_callback(self.on_parameters_set)
        v = self.values
        self.filter = TopicFilter.from_values(v['topics'], v['include_regex'],
                                              v['exclude_regex'])
        self.recorded: dict[str, Recorded] = {}
        self.skipped: dict[str, str] = {}
        self.error = ''
        self.error_logged = False
        self.lock = threading.Lock()
        self.stop = threading.Event()
        self.writer: BagWriter | None = None
        self.diag_pub = self.create_publisher(DiagnosticArray, '/diagnostics', 10)
        self.raw = RawReader(self, self.stop, self.fail)
        if not v['output']:
            v['output'] = time.strftime('sphere_bag_%Y_%m_%d-%H_%M_%S')
        try:
            self.writer = BagWriter(v['output'], v['max_bag_size'],
                                    int(v['max_bag_duration'] * 1e9))
            self.get_logger().info(f'recording to {self.writer.directory}')
        except BagError as exc:
            self.fail(str(exc))
        self.create_timer(v['discovery_interval'], self.discover)
        self.create_timer(v['flush_interval'], self.flush)
        self.create_timer(1.0, self.report)
        self.discover()
        self.receive = ReceiveLoop(self.lock, self._sources, self.raw.wait, self.raw.take,
                                   self.on_messages, lambda rec: rec.name, self.stop)
        self.reader = threading.Thread(target=self.receive.run, daemon=True)
        self.reader.start()

    def fail(self, message: str) -> None:
        """Stop writing, keep running, say why (once in the log, always on /diagnostics)."""
        if not self.error:
            self.error = message
        self.report()

    def discover(self) -> None:
        if self.writer is None or self.error:
            return
        for name, types in self.get_topic_names_and_types():
            if name in self.recorded or not self.filter.selected(name):
                continue
            publishers = self.get_publishers_info_by_topic(name)
            if not publishers:
                continue   # its QoS is not known yet; look again later
            type_name = types[0]
            try:
                cls = conv.message_class(type_name)
                offered = [conv.profile_to_dict(p.qos_profile) for p in publishers]
                topic = Topic(name, type_name, definition(type_name), qos.to_yaml(offered),
                              str(publishers[0].topic_type_hash))
                with self.lock:
                    self.writer.add_topic(topic)
            except BagError as exc:
                if self.skipped.get(name) != str(exc):
                    self.get_logger().warning(f'not recording {name}: {exc}')
                self.skipped[name] = str(exc)
                continue
            sub_qos = conv.dict_to_profile(qos.subscription_profile(
                offered, self.values['queue_depth']))
            handle = self.raw.subscribe(name, cls, sub_qos)
            with self.lock:
                self.recorded[name] = Recorded(name, type_name, cls, handle,
                                               len(publishers) == 1)
            self.skipped.pop(name, None)
            self.get_logger().info(f'recording {name} ({type_name})')

    def _sources(self) -> tuple[Recorded, ...]:
        """Return the subscriptions the reader thread reads now (none while nothing is written)."""
        if self.writer is None or self.error:
            return ()
        with self.lock:
            return tuple(self.recorded.values())

    def on_messages(self, rec: Recorded, batch: list[Taken]) -> None:
        """Count sequence gaps (drops) and write, the lock held (:mod:`sphere_log.receiving`)."""
        if self.error:
            return
        if rec.single_publisher:
            rec.drops.count(item[3] for item in batch)
        try:
            self.writer.write_batch(rec.name, bag_items(batch, time.time_ns()))  # type: ignore
        except BagError as exc:
            self.error = f'recording stopped: {exc}'   # reported by the executor thread

    def flush(self) -> None:
        """End the open chunk and hand it to the OS (executor thread, every flush_interval)."""
        if self.writer is None or self.error:
            return
        try:
            with self.lock:
                self.writer.flush()
        except BagError as exc:
            self.fail(f'recording stopped: {exc}')

    def report(self) -> None:
        if self.error and not self.error_logged:
            self.error_logged = True
            self.get_logger().error(self.error)
        w = self.writer
        values: dict[str, Any] = {'output': self.values['output'],
                                  'topics': len(self.recorded),
                                  'receive_path': RECEIVE_PATH}
        with self.lock:
            self._report_values(w, values)
        if self.error:
            level, message = 'error', self.error
        else:
            level = 'ok'
            message = f'recording {len(self.recorded)} topics'
        status = ros_diagnostics.status(self.get_fully_qualified_name(), level, message, values)
        self.diag_pub.publish(ros_diagnostics.array(self.get_clock().now().to_msg(), [status]))

    def _report_values(self, w: BagWriter | None, values: dict[str, Any]) -> None:
        if w is not None:
            values['files'] = len(w.files)
            values['messages'] = sum(s.messages for s in w.stats.values())
            values['bytes'] = sum(s.size_bytes for s in w.stats.values())
            for name, rec in self.recorded.items():
                s = w.stats[name]
                values[name] = (f'{s.messages} messages, {s.size_bytes} bytes, '
                                f'{rec.drops.drops} dropped')
        for name, why in self.skipped.items():
            values[name] = f'not recorded: {why}'

    def on_parameters_set(self, params) -> None:
        """Apply new splitting limits to the file being written, from the next message on."""
        with self.lock:
            if self.writer is None:
                return
            for p in params:
                if p.name == 'max_bag_size':
                    self.writer.max_bag_size = int(p.value)
                elif p.name == 'max_bag_duration':
                    self.writer.max_bag_duration_ns = int(p.value * 1e9)

    def on_shutdown(self) -> None:
        """SIGINT/SIGTERM: take what has arrived, close the bag (summary, metadata.yaml)."""
        self.stop.set()
        self.reader.join(timeout=5.0)
        if self.writer is None:
            return
        for rec in tuple(self.recorded.values()):
            batch = self.raw.take(rec)
            if batch and not self.error:
                with self.lock:
                    self.on_messages(rec, batch)
            rec.handle.destroy_when_not_in_use()
        try:
            with self.lock:
                info = self.writer.close()
            count = info['rosbag2_bagfile_information']['message_count']
            self.get_logger().info(f'closed {self.writer.directory}: {count} messages')
        except BagError as exc:
            self.get_logger().error(f'could not close the bag: {exc}; run sphere_recorder '
                                    f'--recover {self.writer.directory}')


def build_parser() -> argparse.ArgumentParser:
    parser = help_parser('sphere_recorder', DESCRIPTION, RECORDER_TABLE)
    parser.add_argument('--recover', metavar='BAG_DIR',
                        help='complete the bag of a killed recording in place and exit')
    return parser


def recover_main(directory: str) -> int:
    try:
        repairs = recover(Path(directory))
    except BagError as exc:
        print(f'sphere_recorder: error: {exc}', file=sys.stderr)
        return 1
    for r in repairs:
        state = f'repaired ({r.note})' if r.repaired else 'complete'
        print(f'{r.path.name}: {state}, {r.messages} messages')
    print(f'wrote {Path(directory) / "metadata.yaml"}')
    return 0


def main(args: Sequence[str] | None = None) -> int:
    from rclpy.utilities import remove_ros_args
    argv = list(sys.argv if args is None else args)
    parser = build_parser()
    parsed = parser.parse_args(remove_ros_args(argv)[1:])
    if parsed.recover:
        return recover_main(parsed.recover)
    return run_node(RecorderNode, 'sphere_recorder', DESCRIPTION, RECORDER_TABLE, argv,
                    parser=parser)
