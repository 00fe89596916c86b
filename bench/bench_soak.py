"""A planner that runs all day: its memory over 1,000 goals back to back.

``sphere_sim`` (real_time_factor 4) and ``sphere_planner`` (closed loop, sim time) as
processes with config/sphere.yaml, as the README starts them; this script sends random goals
from the ball's position, each as soon as the previous one ended, through the follow_path action
(:class:`sphere_control.client.SphereCommander`) and, every fifth, on the goal_path topic.
Every tenth goal requires a random final orientation (uniform on SO(3), on a 0.6-1 m path
with a corner, long enough for any orientation), the others are 5-20 cm with a free one. The
planner's and the simulator's resident memory (VmRSS) is read every 25 goals; the growth per
goal is the least-squares slope after the first 100 (warm-up: compiled specialisations, caches
filling to their bounds).

``--goals N`` (default 1000). Writes bench/results/soak.json. Run alone.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path
import sys
import time

import numpy as np

from sphere_harness.processes import isolated_domain, start_node, stop_processes

ROOT = Path(__file__).resolve().parent.parent
#: Goals before the slope is fitted, and between two memory readings.
WARM_UP, EVERY = 100, 25


def rss_kib(pid: int) -> int:
    """Resident memory of a process [KiB] (Linux /proc)."""
    for line in Path(f'/proc/{pid}/status').read_text().splitlines():
        if line.startswith('VmRSS:'):
            return int(line.split()[1])
    raise RuntimeError(f'no VmRSS for {pid}')


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument('--goals', type=int, default=1000)
    args = parser.parse_args(argv)
    with isolated_domain():
        return run(args.goals)


def run(goals: int) -> int:
    import rclpy
    from nav_msgs.msg import Odometry, Path as PathMsg
    from rclpy.qos import QoSProfile, ReliabilityPolicy
    from sphere_interfaces.msg import GoalStatus
    from rclpy.qos import DurabilityPolicy
    from sphere_control.client import SphereCommander, StatusFollower, TaskResult
    from sphere_control.ros_conversions import goal_to_msg
    procs = [start_node('sphere_sim', '-p', 'real_time_factor:=4.0'),
             start_node('sphere_planner', '-p', 'use_sim_time:=true')]
    rclpy.init()
    node = rclpy.create_node('soak')
    odoms, reports = [], []
    reliable = QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE)

    def latest(msg: Odometry) -> None:
        odoms[:] = [msg]
    node.create_subscription(Odometry, 'odom', latest, reliable)
    node.create_subscription(GoalStatus, 'sphere_planner/goal_status', reports.append,
                             QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE,
                                        durability=DurabilityPolicy.TRANSIENT_LOCAL))
    topic = node.create_publisher(PathMsg, 'goal_path',
                                  QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE))
    commander = SphereCommander(node)
    rng = np.random.default_rng(2026)
    samples, states = [], {}
    start = time.monotonic()
    try:
        assert commander.wait_until_ready(60), 'no follow_path action server'
        assert commander.spin_until(lambda: bool(odoms) and bool(reports), 60), 'no odometry'
        for k in range(goals):
            p = odoms[-1].pose.pose.position
            here = np.array([p.x, p.y])
            required = k % 10 == 0
            # free goals: 5-20 cm; required orientations (uniform on SO(3)): 0.6-1 m with a
            # corner, long enough to reach any orientation; towards the origin on average
            length = rng.uniform(0.6, 1.0) if required else rng.uniform(0.05, 0.2)
            heading = np.arctan2(-here[1], -here[0]) + rng.uniform(-2.0, 2.0)
            corner = here + 0.5 * length * np.array([np.cos(heading), np.sin(heading)])
            heading += rng.uniform(-1.5, 1.5)
            there = corner + 0.5 * length * np.array([np.cos(heading), np.sin(heading)])
            points = np.array([here, corner, there])
            quat = rng.normal(size=4)
            quat /= np.linalg.norm(quat)
            if k % 5 == 4:      # on the topic, followed by its id in goal_status
                msg = goal_to_msg(points, 'odom')
                msg.header.stamp.sec, msg.header.stamp.nanosec = 10_000 + k, 7
                follower = StatusFollower((10_000 + k, 7), 'odom')
                topic.publish(msg)

                def ended() -> bool:
                    while reports:
                        follower.update(reports.pop(0))
                    return follower.end is not None
                commander.spin_until(ended, 300)
                state = follower.end.state if follower.end is not None else 'timeout'
            else:
                reports.clear()
                commander.follow_path(points, orientation=quat, orientation_required=required)
                result = commander.wait_for_result(300)
                state = commander.result.state if result != TaskResult.UNKNOWN else 'timeout'
            states[state] = states.get(state, 0) + 1
            if k % EVERY == 0 or k == goals - 1:
                samples.append({'goal': k + 1, 'planner_rss_kib': rss_kib(procs[1].pid),
                                'sim_rss_kib': rss_kib(procs[0].pid),
                                'wall_s': time.monotonic() - start})
                print(samples[-1], states, flush=True)
    finally:
        commander.destroy()
        node.destroy_node()
        rclpy.try_shutdown()
        stop_processes(procs)
    fit = [s for s in samples if s['goal'] > WARM_UP] or samples
    x = np.array([s['goal'] for s in fit], dtype=float)
    slope = {}
    for key in ('planner_rss_kib', 'sim_rss_kib'):
        y = np.array([s[key] for s in fit], dtype=float)
        slope[key] = float(np.polyfit(x, y, 1)[0]) if len(x) > 1 else float('nan')
    out = {'benchmark': 'soak', 'goals': goals, 'states': states, 'samples': samples,
           'planner_kib_per_goal': slope['planner_rss_kib'],
           'sim_kib_per_goal': slope['sim_rss_kib'], 'warm_up_goals': WARM_UP,
           'wall_s': time.monotonic() - start}
    (ROOT / 'bench/results').mkdir(exist_ok=True)
    (ROOT / 'bench/results/soak.json').write_text(json.dumps(out, indent=2) + '\n')
    print(markdown(out))
    return 0


def markdown(data: dict) -> str:
    """Return the docs' table of a soak.json."""
    first = next(s for s in data['samples'] if s['goal'] > data['warm_up_goals'])
    last = data['samples'][-1]
    states = ', '.join(f'{n} {s}' for s, n in sorted(data['states'].items()))
    return '\n'.join([
        f"{data['goals']:,} goals back to back ({states}; {data['wall_s'] / 60:.1f} min):",
        '',
        '| process | RSS after goal ' + f"{first['goal']} [MiB] | after goal {last['goal']} "
        '[MiB] | growth per goal after the first ' + f"{data['warm_up_goals']} [KiB] |",
        '|---|---:|---:|---:|',
        f"| sphere_planner | {first['planner_rss_kib'] / 1024:.1f} | "
        f"{last['planner_rss_kib'] / 1024:.1f} | {data['planner_kib_per_goal']:.1f} |",
        f"| sphere_sim | {first['sim_rss_kib'] / 1024:.1f} | {last['sim_rss_kib'] / 1024:.1f} "
        f"| {data['sim_kib_per_goal']:.1f} |"])


if __name__ == '__main__':
    sys.exit(main())
