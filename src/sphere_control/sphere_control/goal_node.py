"""``sphere_goal``: send one goal path (from a CSV file or a preset); optionally follow it.

Without ``--wait`` the path is published on ``goal_path`` and the program exits once a
subscriber has it. With ``--wait`` the goal goes through the planner's action
``<planner>/follow_path`` (sphere_interfaces/action/FollowPath) when it is there, else on the
topic, followed on ``<planner>/goal_status`` by the id the planner gave it (found by the goal's
header stamp, which is unique to this run); the program prints the result and exits 0 only if
the goal succeeded. Ctrl-C while waiting cancels the goal (the ball is brought to rest).
"""

from __future__ import annotations

import argparse
import math
import os
import sys
import time
from typing import Sequence

from nav_msgs.msg import Path
import numpy as np
import rclpy
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
from rclpy.signals import SignalHandlerOptions
from rclpy.utilities import remove_ros_args

from sphere_common.errors import SphereError
from sphere_common.node_main import check_domain_id
from sphere_common.rotations import parse_quaternion
from sphere_control.cli.plan import read_path_csv
from sphere_control.client import SphereCommander, StatusFollower, TaskResult
from sphere_control.goals import preset_path, PRESETS
from sphere_control.ros_conversions import goal_to_msg

DESCRIPTION = """\
Send one nav_msgs/Path goal to sphere_planner from a CSV of waypoints (header x,y) or from a
preset. Without --wait: publish it on goal_path (reliable, volatile, like Nav2's planner) and
exit. With --wait: send it through the planner's follow_path action (or the topic when there is
no action server), follow it to its end, print the result; exit code 0 only on success."""

#: Exit codes of --wait.
EXIT_SUCCEEDED, EXIT_FAILED, EXIT_ERROR, EXIT_INTERRUPTED = 0, 3, 1, 130


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog='sphere_goal', description=DESCRIPTION)
    source = parser.add_mutually_exclusive_group(required=True)
    source.add_argument('--preset', choices=PRESETS)
    source.add_argument('--csv', help='waypoints CSV with columns x,y [m]')
    parser.add_argument('--radius', type=float, default=0.15,
                        help='ball radius for the paper presets [m]')
    parser.add_argument('--scale', type=float, default=1.0, help='length scale of the preset')
    parser.add_argument('--seed', type=int, default=0, help='seed of the random preset')
    parser.add_argument('--frame', default='odom', help='frame_id of the path')
    parser.add_argument('--offset', default='0,0', help='x,y added to every point [m]')
    parser.add_argument('--orientation', default='1,0,0,0',
                        help='w,x,y,z of the last pose (the required final orientation)')
    parser.add_argument('--require-orientation', action='store_true',
                        help='with the action: the orientation of the last pose is required '
                        '(on the topic, the final_orientation parameter of the planner decides)')
    parser.add_argument('--wait', action='store_true',
                        help='follow the goal to its end and print the result; exit 0 only '
                        'on success')
    parser.add_argument('--topic', action='store_true',
                        help='with --wait: use goal_path and goal_status even if the action '
                        'is there')
    parser.add_argument('--planner', default='sphere_planner',
                        help='name of the planner node (relative to the namespace)')
    parser.add_argument('--timeout', type=float, default=0.0,
                        help='with --wait: give up (and cancel) after this long [s]; 0: never')
    parser.add_argument('--connect-timeout', type=float, default=10.0,
                        help='how long to wait for the planner to be there [s]')
    return parser


def make_path(points, frame: str, quat=(1.0, 0.0, 0.0, 0.0)) -> Path:
    """Return a nav_msgs/Path goal (:func:`sphere_control.ros_conversions.goal_to_msg`)."""
    return goal_to_msg(points, frame, quat)


def describe(state: str, message: str, position_error: float,
             orientation_error: float) -> str:
    """One line about an ended goal: its state, its message and the errors it does not state."""
    text = f'{state}: {message}' if message else state
    if math.isfinite(position_error) and 'mm from the goal' not in message:
        text += f'; position error {position_error * 1e3:.2f} mm'
    if math.isfinite(orientation_error) and 'deg off the required' not in message:
        text += f'; orientation error {math.degrees(orientation_error):.3f} deg'
    return text


class StatusPrinter:
    """Prints a goal's state and status message each time they change (from goal_status)."""

    def __init__(self) -> None:
        self.goal_id = 0
        self.last: tuple[str, str] | None = None

    def __call__(self, report) -> None:
        if not self.goal_id or report.goal_id != self.goal_id or not report.active:
            return
        now = (report.state, report.message)
        if now != self.last:
            self.last = now
            print(f'sphere_goal: goal {report.goal_id} {report.state}: {report.message}')


class Client:
    """The ROS side of sphere_goal."""

    def __init__(self, node, args: argparse.Namespace) -> None:
        self.node, self.args = node, args
        self.deadline = math.inf if args.timeout <= 0 else time.monotonic() + args.timeout

    def spin_until(self, predicate, deadline: float) -> bool:
        while not predicate() and time.monotonic() < deadline:
            rclpy.spin_once(self.node, timeout_sec=0.05)
        return bool(predicate())

    def publish(self, msg: Path, wait: bool) -> int:
        """On goal_path; with ``wait``, follow the goal on goal_status by its stamp."""
        from sphere_interfaces.msg import GoalStatus
        node, args = self.node, self.args
        reports: list = []
        if wait:
            node.create_subscription(
                GoalStatus, f'{args.planner}/goal_status', reports.append,
                QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE,
                           durability=DurabilityPolicy.TRANSIENT_LOCAL))
        pub = node.create_publisher(Path, 'goal_path',
                                    QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE))
        connect = time.monotonic() + args.connect_timeout
        if not self.spin_until(lambda: pub.get_subscription_count() > 0, connect):
            print('sphere_goal: error: nobody subscribes to goal_path', file=sys.stderr)
            return EXIT_ERROR
        if wait and not self.spin_until(lambda: bool(reports), connect):
            print(f'sphere_goal: error: no report on {args.planner}/goal_status',
                  file=sys.stderr)
            return EXIT_ERROR
        msg.header.stamp = node.get_clock().now().to_msg()
        pub.publish(msg)
        if not wait:
            self.spin_until(lambda: False, time.monotonic() + 0.5)
            print(f'sphere_goal: published {len(msg.poses)} poses on {pub.topic_name}')
            return EXIT_SUCCEEDED
        follow = StatusFollower((msg.header.stamp.sec, msg.header.stamp.nanosec),
                                msg.header.frame_id)
        printer = StatusPrinter()

        def ended():
            while reports:
                report = reports.pop(0)
                follow.update(report)
                if follow.goal_id and not printer.goal_id:
                    printer.goal_id = follow.goal_id
                    print(f'sphere_goal: goal {follow.goal_id} (topic)')
                printer(report)
            return follow.end is not None

        try:
            self.spin_until(ended, self.deadline)
        except KeyboardInterrupt:
            self.cancel_topic(msg.header.frame_id)
            print('sphere_goal: interrupted: goal cancelled', file=sys.stderr)
            return EXIT_INTERRUPTED
        r = follow.end
        if r is None:
            self.cancel_topic(msg.header.frame_id)
            print('sphere_goal: error: timed out; goal cancelled', file=sys.stderr)
            return EXIT_FAILED
        if r.goal_id != follow.goal_id:
            print(f'sphere_goal: goal {follow.goal_id} ended: superseded by goal {r.goal_id}')
            return EXIT_FAILED
        print(f'sphere_goal: goal {r.goal_id} ' + describe(r.state, r.message, math.nan, math.nan))
        return EXIT_SUCCEEDED if r.state == 'succeeded' else EXIT_FAILED

    def cancel_topic(self, frame: str) -> None:
        pub = self.node.create_publisher(
            Path, 'goal_path', QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE))
        empty = Path()
        empty.header.frame_id = frame
        pub.publish(empty)
        self.spin_until(lambda: False, time.monotonic() + 0.5)

    def send_action(self, commander: SphereCommander, msg: Path) -> int:
        """Through the follow_path action: its state as it changes, then the result."""
        from sphere_interfaces.msg import GoalStatus
        printer = StatusPrinter()
        self.node.create_subscription(
            GoalStatus, f'{self.args.planner}/goal_status', printer,
            QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE,
                       durability=DurabilityPolicy.TRANSIENT_LOCAL))

        def on_feedback(feedback) -> None:
            if not printer.goal_id:
                printer.goal_id = feedback.goal_id
                print(f'sphere_goal: goal {feedback.goal_id} (action)')
        commander.on_feedback = on_feedback
        try:
            if not commander.follow_path(msg, orientation_required=self.args.require_orientation,
                                         timeout=self.args.connect_timeout):
                if commander.handle is None:
                    print('sphere_goal: error: the planner did not answer the goal request',
                          file=sys.stderr)
                    return EXIT_ERROR
                print('sphere_goal: goal refused by the action server', file=sys.stderr)
                return EXIT_FAILED
            timeout = None if math.isinf(self.deadline) else self.deadline - time.monotonic()
            if commander.wait_for_result(timeout) == TaskResult.UNKNOWN:
                commander.cancel_task()
                print('sphere_goal: error: timed out; goal cancelled', file=sys.stderr)
                return EXIT_FAILED
        except KeyboardInterrupt:
            commander.cancel_task()
            print('sphere_goal: interrupted: goal cancelled', file=sys.stderr)
            return EXIT_INTERRUPTED
        r = commander.result
        text = describe(r.state, r.message, r.position_error, r.orientation_error)
        print(f'sphere_goal: goal {r.goal_id} {text}')
        ok = commander.get_result() == TaskResult.SUCCEEDED and r.state == 'succeeded'
        return EXIT_SUCCEEDED if ok else EXIT_FAILED


def main(argv: Sequence[str] | None = None) -> int:
    args_all = list(sys.argv if argv is None else argv)
    args = build_parser().parse_args(remove_ros_args(args_all)[1:])
    try:
        pts = read_path_csv(args.csv) if args.csv else preset_path(
            args.preset, args.radius, args.scale, args.seed)
        dx, dy = (float(v) for v in args.offset.split(','))
        pts = np.asarray(pts) + [dx, dy]
        quat = parse_quaternion([float(v) for v in args.orientation.split(',')],
                                '--orientation')
        check_domain_id(os.environ)
    except (SphereError, ValueError) as exc:
        print(f'sphere_goal: error: {exc}', file=sys.stderr)
        return EXIT_ERROR
    # Ctrl-C stays a KeyboardInterrupt (the goal is cancelled before the context goes)
    rclpy.init(args=args_all, signal_handler_options=SignalHandlerOptions.NO)
    node = rclpy.create_node('sphere_goal')
    try:
        client = Client(node, args)
        msg = make_path(pts, args.frame, quat)
        if args.wait and not args.topic:
            commander = SphereCommander(node, args.planner)
            if commander.wait_until_ready(min(args.connect_timeout, 3.0)):
                return client.send_action(commander, msg)
            print('sphere_goal: no follow_path action server: using goal_path and '
                  'goal_status', file=sys.stderr)
        return client.publish(msg, args.wait)
    except KeyboardInterrupt:
        return EXIT_INTERRUPTED
    finally:
        node.destroy_node()
        rclpy.try_shutdown()
