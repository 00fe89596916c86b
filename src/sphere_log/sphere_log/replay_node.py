"""ROS node ``sphere_replay``: play a bag back with its original timing and QoS.

Thin: publishers, the playback thread, /clock and the terminal; reading the bag is the pure
:mod:`sphere_log.bag.reader` and the timing the pure :class:`sphere_log.playback.Schedule`.
"""

from __future__ import annotations

import argparse
import itertools
import os
import queue
import select
import sys
import threading
import time
from typing import Any, Sequence

from diagnostic_msgs.msg import DiagnosticArray
from rclpy.duration import Duration
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
from rosgraph_msgs.msg import Clock
from std_srvs.srv import Trigger

from sphere_common import ros_diagnostics
from sphere_common.errors import BagError
from sphere_common.node_main import help_parser, run_node
from sphere_common.ros_params import declare_table
from sphere_log import ros_conversions as conv
from sphere_log.bag import qos
from sphere_log.bag.reader import Bag, open_bag
from sphere_log.log_params import REPLAY_TABLE
from sphere_log.playback import describe, parse_remaps, Schedule, select_topics

DESCRIPTION = """\
Play a bag directory or a single .mcap file (ours, or one written by ros2 bag record -s mcap)
with its original timing scaled by --rate, from --start seconds in, once or --loop, restoring
each topic's recorded QoS (a latched topic stays latched). Messages are published raw.

  sphere_replay BAG [--rate R] [--start SECONDS] [--delay SECONDS] [--loop] [--clock]
                [--wait-for-subscribers SECONDS] [--start-paused]
                [--topics T ...] [--exclude T ...] [--remap FROM:=TO ...] [--ros-args ...]
  sphere_replay BAG --info        what ros2 bag info would print

When it ends (or is stopped) it prints a summary: messages and topics played, the bag time
they span, the wall time that took and how late the latest message went out.

With --clock, /clock is published from bag time (and a recorded /clock is not replayed).
Pause and resume: the space bar on a terminal, or the services ~/pause, ~/resume and
~/toggle_pause (std_srvs/Trigger); a one-line progress display runs on a terminal. With
--start-paused nothing is published until resumed: start it, start the recorders and other
listeners, see on /diagnostics (TOPIC subscribers: matched count and the nodes the graph lists)
that the replay's publishers matched them, then resume."""


#: Shortest time the replay gives discovery to show the subscriptions that exist [s]: a
#: participant that missed the new one's first announcements is found at its own next
#: periodic announcement (every 3 s with Fast DDS's defaults), so a little over one period.
DISCOVERY_GRACE = 3.2
#: How long the subscriptions in the graph must stay the same before playing [s].
GRAPH_SETTLE = 0.3
#: Longest wait at the end for reliable subscribers to acknowledge what was played [s].
ACK_WAIT = 5.0


class ReplayNode(Node):
    """Publishes a bag's messages on a background thread; ends when done (unless looping)."""

    def __init__(self, cli: argparse.Namespace | None = None, **kwargs: Any) -> None:
        super().__init__('sphere_replay', **kwargs)
        self.values = declare_table(self, REPLAY_TABLE)
        v = dict(self.values)
        if cli is not None:
            for key, attr in (('bag', 'bag'), ('rate', 'rate'), ('start_offset', 'start'),
                              ('delay', 'delay'), ('wait_for_subscribers', 'wait_for_subscribers'),
                              ('topics', 'topics'), ('exclude_topics', 'exclude'),
                              ('remap', 'remap')):
                if getattr(cli, attr) not in (None, []):
                    v[key] = getattr(cli, attr)
            v['loop'] = v['loop'] or cli.loop
            v['start_paused'] = v['start_paused'] or cli.start_paused
            v['clock'] = v['clock'] or cli.clock
        if not v['bag']:
            raise BagError('no bag given: sphere_replay BAG or -p bag:=BAG')
        if not v['rate'] > 0:
            raise BagError(f'--rate must be positive, got {v["rate"]}')
        self.settings = v
        self.bag: Bag = open_bag(v['bag'])
        selected = select_topics(self.bag, v['topics'], v['exclude_topics'], v['clock'])
        classes, missing = {}, []
        for name in selected:
            try:
                classes[name] = conv.message_class(self.bag.topics[name].type_name)
            except BagError:
                missing.append(f'{name} ({self.bag.topics[name].type_name or "no type"})')
        if missing:
            self.get_logger().warning(f'skipping {len(missing)} topic(s) whose types are not '
                                      f'installed here: {", ".join(missing)}')
        if selected and not classes:
            raise BagError(f'nothing to play in {self.bag.path}: no topic has a type '
                           f'installed here ({", ".join(missing)})')
        self.topics = [name for name in selected if name in classes]
        remaps = parse_remaps(v['remap'])
        self.publishers_by_topic = {}
        for name in self.topics:
            entry = self.bag.topics[name]
            profile = qos.replay_profile(entry.qos_profiles, name, entry.count)
            fallback = qos.unknown_policies(entry.qos_profiles)
            if fallback:
                self.get_logger().warning(f'{name}: recorded QoS {", ".join(fallback)} unknown; '
                                          'the ROS default is used')
            out_name = remaps.get(name, name)
            self.publishers_by_topic[name] = self.create_publisher(
                classes[name], out_name, conv.dict_to_profile(profile))
        self.clock_pub = None
        if v['clock']:
            self.clock_pub = self.create_publisher(
                Clock, '/clock', QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE,
                                            durability=DurabilityPolicy.VOLATILE))
        self.diag_pub = self.create_publisher(DiagnosticArray, '/diagnostics', 10)
        self.schedule = Schedule(self.bag.start_ns + int(v['start_offset'] * 1e9), v['rate'])
        self.paused = threading.Event()
        self.pause_lock = threading.Lock()     # (the services' thread and the player's)
        if v['start_paused']:
            self.paused.set()
        self.stop = threading.Event()
        self.finished = False
        self.published = 0
        #: wall times (steady, ns) of the first and the last publication, and the largest delay
        #: of one past its due time [ns], for the closing summary
        self.first_wall_ns: int | None = None
        self.last_wall_ns = 0
        self.latest_ns = 0
        self.first_bag_ns = 0
        self.bag_time_ns = self.schedule.bag_start_ns
        self.error = ''
        for name, cb in (('pause', self._pause), ('resume', self._resume),
                         ('toggle_pause', self._toggle)):
            self.create_service(Trigger, f'~/{name}', cb)
        self.create_timer(1.0, self.report)
        self.tty = sys.stdin.isatty() and sys.stderr.isatty()
        sys.setswitchinterval(0.0005)   # the player thread must not wait 5 ms for the GIL
        self.thread = threading.Thread(target=self._play, daemon=True)
        self._wait_start = time.monotonic()
        self._graph: dict[str, int] | None = None
        self._graph_changed = self._wait_start
        if v['wait_for_subscribers'] > 0:
            self.wait_timer = self.create_timer(0.01, self._check_subscribers)
        else:
            self.thread.start()
        self.get_logger().info(f'playing {len(self.topics)} topics of {self.bag.path} at rate '
                               f'{v["rate"]:g}')

    # -- services --------------------------------------------------------------------------
    def _set_paused(self, paused: bool) -> None:
        with self.pause_lock:
            if paused and not self.paused.is_set():
                self.schedule.pause(time.monotonic_ns())
                self.paused.set()
            elif not paused and self.paused.is_set():
                self.schedule.resume(time.monotonic_ns())
                self.paused.clear()

    def _pause(self, request, response):
        self._set_paused(True)
        response.success, response.message = True, 'paused'
        return response

    def _resume(self, request, response):
        self._set_paused(False)
        response.success, response.message = True, 'playing'
        return response

    def _toggle(self, request, response):
        self._set_paused(not self.paused.is_set())
        response.success = True
        response.message = 'paused' if self.paused.is_set() else 'playing'
        return response

    # -- playback thread -------------------------------------------------------------------
    def _publish_clock(self, bag_ns: int) -> None:
        if self.clock_pub is not None:
            msg = Clock()
            msg.clock.sec, msg.clock.nanosec = divmod(bag_ns, 1_000_000_000)
            self.clock_pub.publish(msg)

    def _wait_until(self, bag_ns: int) -> bool:
        """Sleep until bag time bag_ns is due (publishing /clock meanwhile); False if stopped."""
        clock_step = int(1e9 / self.settings['clock_rate_hz'])
        while not self.stop.is_set():
            self._poll_keys()
            now = time.monotonic_ns()
            if self.paused.is_set():
                time.sleep(0.02)
                continue
            due = self.schedule.wall_due(bag_ns)
            current = self.schedule.bag_now(now)
            if due <= now:
                return True
            if self.clock_pub is not None and current - self.bag_time_ns >= clock_step:
                self.bag_time_ns = current
                self._publish_clock(current)
            wait = (due - now) / 1e9
            if self.clock_pub is not None:
                wait = min(wait, clock_step / self.settings['rate'] / 1e9)
            time.sleep(min(wait, 0.05))
        return False

    def _prefetch(self, out: queue.Queue) -> None:
        """Read the bag ahead of the player (reading a chunk would stall the timing)."""
        try:
            for msg in self.bag.messages(self.schedule.bag_start_ns, set(self.topics)):
                while not self.stop.is_set():
                    try:
                        out.put(msg, timeout=0.1)
                        break
                    except queue.Full:
                        continue
                if self.stop.is_set():
                    return
        except BagError as exc:
            out.put(exc)
        out.put(None)

    def _messages(self):
        q: queue.Queue = queue.Queue(maxsize=20000)
        reader = threading.Thread(target=self._prefetch, args=(q,), daemon=True)
        reader.start()
        while True:
            item = q.get()
            if item is None:
                return
            if isinstance(item, BagError):
                raise item
            yield item

    def _check_subscribers(self) -> None:
        """Executor thread, every 10 ms until playing.

        Start the player once every subscription on a replayed topic has matched (or the wait is
        over).

        A subscription the graph already shows but whose publisher has not matched yet would
        miss the first messages. Discovery of the participants that exist has no end signal,
        so the graph is watched for DISCOVERY_GRACE at least (measured from the node's start)
        and until it has not changed for
        GRAPH_SETTLE, with every subscription in it matched. (Graph queries run here, not on
        the player thread: they need the node, which the executor holds while it waits.)
        """
        limit = float(self.settings['wait_for_subscribers'])
        now = time.monotonic()
        graph = {name: self.count_subscribers(pub.topic_name)
                 for name, pub in self.publishers_by_topic.items()}
        if graph != self._graph:
            self._graph, self._graph_changed = graph, now
        waiting = sorted(name for name, pub in self.publishers_by_topic.items()
                         if pub.get_subscription_count() < graph[name])
        elapsed = now - self._wait_start
        ready = not waiting and elapsed >= min(limit, DISCOVERY_GRACE) \
            and now - self._graph_changed >= min(limit, GRAPH_SETTLE)
        if not ready and elapsed < limit:
            return
        if waiting:
            self.get_logger().warning(f'playing after {limit:g} s although subscriptions on '
                                      f'{", ".join(waiting)} have not matched (incompatible '
                                      'QoS?)')
        self.wait_timer.cancel()
        self.thread.start()

    def _play(self) -> None:
        try:
            if self.stop.wait(self.settings['delay']):
                return
            while not self.stop.is_set():
                messages = self._messages()
                first = next(messages, None)   # the first chunk is read before the clock starts
                with self.pause_lock:
                    start = time.monotonic_ns()
                    self.schedule.start(start)
                    if self.paused.is_set():     # (started paused, or paused while waiting)
                        self.schedule.pause(start)
                for msg in itertools.chain([first] if first else [], messages):
                    if not self._wait_until(msg.log_time_ns):
                        return
                    self.bag_time_ns = msg.log_time_ns
                    self._publish_clock(msg.log_time_ns)
                    self.publishers_by_topic[msg.topic].publish(msg.data)
                    self._count(msg.log_time_ns)
                    self._progress()
                if not self.settings['loop']:
                    self._wait_for_acks()
                    break
                self.stop.wait(0.01)    # a bag of one instant must not loop hot
        except BagError as exc:
            self.error = str(exc)
            self.get_logger().error(f'replay stopped: {exc}')
        finally:
            if self.tty:
                sys.stderr.write('\n')
            self.finished = not self.settings['loop'] or bool(self.error)

    def _count(self, bag_ns: int) -> None:
        """Count one publication for the summary (player thread)."""
        now = time.monotonic_ns()
        if self.first_wall_ns is None:
            self.first_wall_ns, self.first_bag_ns = now, bag_ns
        self.last_wall_ns = now
        self.latest_ns = max(self.latest_ns, now - self.schedule.wall_due(bag_ns))
        self.published += 1

    def summary(self) -> str:
        """Return the closing line: what was played, over how long, how late at worst."""
        if self.first_wall_ns is None:
            return (f'sphere_replay: published nothing of {self.bag.path}'
                    + (f' ({self.error})' if self.error else ''))
        bag_span = (self.bag_time_ns - self.first_bag_ns) / 1e9
        wall_span = (self.last_wall_ns - self.first_wall_ns) / 1e9
        return (f'sphere_replay: published {self.published} messages on {len(self.topics)} '
                f'topics of {self.bag.path}: {bag_span:.3f} s of bag time in {wall_span:.3f} s '
                f'(rate {self.settings["rate"]:g}), at most '
                f'{self.latest_ns / 1e6:.1f} ms behind schedule'
                + (f'; stopped: {self.error}' if self.error else ''))

    def _wait_for_acks(self) -> None:
        """Let every reliable subscriber acknowledge the last messages before the process ends.

        Bounded by ACK_WAIT; else they would be lost with the publishers.
        """
        deadline = time.monotonic() + ACK_WAIT
        for name, pub in self.publishers_by_topic.items():
            left = deadline - time.monotonic()
            if left <= 0 or self.stop.is_set():
                break
            if not pub.wait_for_all_acked(Duration(nanoseconds=int(left * 1e9))):
                self.get_logger().warning(f'{name}: not every subscriber acknowledged the '
                                          f'last messages within {ACK_WAIT:g} s')

    def _progress(self) -> None:
        if not self.tty:
            return
        state = 'PAUSED ' if self.paused.is_set() else 'RUNNING'
        t = (self.bag_time_ns - self.bag.start_ns) / 1e9
        sys.stderr.write(f'\r[{state}] bag time {t:10.3f} / {self.bag.duration_ns / 1e9:.3f} s'
                         f'  messages {self.published}  (space: pause/resume) ')
        sys.stderr.flush()

    def _poll_keys(self) -> None:
        if not self.tty:
            return
        try:
            ready, _, _ = select.select([sys.stdin], [], [], 0)
        except (OSError, ValueError):
            return
        if ready:
            key = os.read(sys.stdin.fileno(), 1)
            if key == b' ':
                self._set_paused(not self.paused.is_set())
                self._progress()

    def report(self) -> None:
        level = 'error' if self.error else 'ok'
        message = self.error or ('paused' if self.paused.is_set() else
                                 'done' if self.finished else 'playing')
        values = {'bag': str(self.bag.path), 'published': self.published,
                  'bag_time': (self.bag_time_ns - self.bag.start_ns) / 1e9,
                  'rate': self.settings['rate'], 'topics': ', '.join(self.topics)}
        for name, pub in self.publishers_by_topic.items():
            # who listens, as this node's graph lists them, and how many its publisher matched
            # (a recorder started late shows here before it may be resumed into)
            nodes = sorted(i.node_name for i in self.get_subscriptions_info_by_topic(
                pub.topic_name))
            values[f'{name} subscribers'] = (f'{pub.get_subscription_count()} matched; '
                                             + ', '.join(nodes))
        status = ros_diagnostics.status(self.get_fully_qualified_name(), level, message, values)
        self.diag_pub.publish(ros_diagnostics.array(self.get_clock().now().to_msg(), [status]))

    def on_shutdown(self) -> None:
        self.stop.set()
        if self.thread.is_alive():
            self.thread.join(timeout=2.0)
        print(self.summary(), flush=True)


def build_parser() -> argparse.ArgumentParser:
    parser = help_parser('sphere_replay', DESCRIPTION, REPLAY_TABLE)
    parser.add_argument('bag', nargs='?', help='bag directory or .mcap file')
    parser.add_argument('--info', action='store_true',
                        help='describe the bag as ros2 bag info does and exit')
    parser.add_argument('--rate', type=float, help='playback rate (default 1)')
    parser.add_argument('--start', type=float, help='start this many seconds into the bag')
    parser.add_argument('--delay', type=float, help='wait this long before playing [s] '
                        '(lets recorders and other late joiners discover the publishers)')
    parser.add_argument('--wait-for-subscribers', type=float, metavar='SECONDS',
                        help='watch the graph up to this long (at least 3.2 s) until every '
                        'subscription on a replayed topic has matched (default 5, 0: play at '
                        'once)')
    parser.add_argument('--loop', action='store_true', help='play again when done')
    parser.add_argument('--start-paused', action='store_true',
                        help='start paused: play on ~/resume (or the space key)')
    parser.add_argument('--clock', action='store_true', help='publish /clock from bag time')
    parser.add_argument('--topics', nargs='+', default=[], help='play only these topics')
    parser.add_argument('--exclude', nargs='+', default=[], help='never play these topics')
    parser.add_argument('--remap', nargs='+', default=[], metavar='FROM:=TO',
                        help='publish topic FROM as TO')
    return parser


def _cbreak():
    """Put a terminal's stdin in cbreak mode (keys without Enter); returns a restore fn."""
    if not sys.stdin.isatty():
        return lambda: None
    import termios
    import tty
    fd = sys.stdin.fileno()
    old = termios.tcgetattr(fd)
    tty.setcbreak(fd)
    return lambda: termios.tcsetattr(fd, termios.TCSADRAIN, old)


def main(args: Sequence[str] | None = None) -> int:
    argv = list(sys.argv if args is None else args)
    # Our arguments are those before --ros-args: FROM:=TO there is a replay remap, not rcl's
    # (deprecated) global remap, so rcl only gets what follows --ros-args.
    cut = argv.index('--ros-args') if '--ros-args' in argv else len(argv)
    parser = build_parser()
    cli = parser.parse_args(argv[1:cut])
    argv = argv[:1] + argv[cut:]
    if cli.info:
        if not cli.bag:
            parser.error('--info needs a bag: sphere_replay BAG --info')
        try:
            print(describe(open_bag(cli.bag)))
        except BagError as exc:
            print(f'sphere_replay: error: {exc}', file=sys.stderr)
            return 1
        return 0
    restore = _cbreak() if sys.stderr.isatty() else (lambda: None)
    try:
        return run_node(lambda: ReplayNode(cli), 'sphere_replay', DESCRIPTION, REPLAY_TABLE,
                        argv, parser=parser)
    finally:
        restore()
