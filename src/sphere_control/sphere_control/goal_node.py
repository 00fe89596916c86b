"""``sphere_goal``: publish one goal path (from a CSV file or a preset) and exit."""

from __future__ import annotations

import argparse
import sys
import time
from typing import Sequence

import rclpy
from geometry_msgs.msg import PoseStamped
from nav_msgs.msg import Path
from rclpy.qos import QoSProfile, ReliabilityPolicy
from rclpy.utilities import remove_ros_args

from sphere_common.errors import SphereError
from sphere_control.cli.plan import read_path_csv
from sphere_control.goals import preset_path, PRESETS

DESCRIPTION = """\
Publish one nav_msgs/Path on goal_path (reliable, volatile, like Nav2's planner) from a CSV of
waypoints (header x,y) or from a preset, wait until a subscriber has it, and exit."""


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
    parser.add_argument('--wait', type=float, default=10.0,
                        help='how long to wait for a subscriber [s]')
    return parser


def make_path(points, frame: str) -> Path:
    msg = Path()
    msg.header.frame_id = frame
    for x, y in points:
        pose = PoseStamped()
        pose.header.frame_id = frame
        pose.pose.position.x, pose.pose.position.y = float(x), float(y)
        pose.pose.orientation.w = 1.0
        msg.poses.append(pose)
    return msg


def main(argv: Sequence[str] | None = None) -> int:
    args_all = list(sys.argv if argv is None else argv)
    args = build_parser().parse_args(remove_ros_args(args_all)[1:])
    try:
        pts = read_path_csv(args.csv) if args.csv else preset_path(
            args.preset, args.radius, args.scale, args.seed)
        dx, dy = (float(v) for v in args.offset.split(','))
        pts = pts + [dx, dy]
    except (SphereError, ValueError) as exc:
        print(f'sphere_goal: error: {exc}', file=sys.stderr)
        return 1
    rclpy.init(args=args_all)
    node = rclpy.create_node('sphere_goal')
    try:
        pub = node.create_publisher(Path, 'goal_path',
                                    QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE))
        deadline = time.monotonic() + args.wait
        while pub.get_subscription_count() == 0 and time.monotonic() < deadline:
            rclpy.spin_once(node, timeout_sec=0.05)
        if pub.get_subscription_count() == 0:
            print('sphere_goal: error: nobody subscribes to goal_path', file=sys.stderr)
            return 1
        msg = make_path(pts, args.frame)
        msg.header.stamp = node.get_clock().now().to_msg()
        pub.publish(msg)
        end = time.monotonic() + 0.5
        while time.monotonic() < end:
            rclpy.spin_once(node, timeout_sec=0.05)
        print(f'sphere_goal: published {len(pts)} poses on {pub.topic_name}')
        return 0
    finally:
        node.destroy_node()
        rclpy.try_shutdown()
