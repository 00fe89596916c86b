"""The planner over ROS: goal-to-first-command latency, command jitter, highest real-time factor.

1. Latency: ``sphere_planner`` with a fake robot at rest (this script publishes /clock and
   odom); a figure-eight goal of N poses is published and the wall time to the first non-zero
   rotor command is measured (planning, sampling, the 1 kHz JointTrajectory and DDS included).
2. Jitter: ``sphere_sim`` (real time) and ``sphere_planner`` on sim time; the sim time at which
   each streamed command arrives here, against the 10 ms command period.
3. Real-time factor: the same pair in trajectory mode at increasing ``real_time_factor``; the
   final position error on a 0.3 m polyline with a corner (target 1e-6 of the path length) and
   the factor the simulator achieved.

Writes bench/results/pipeline.json. Run alone: the machine's load changes the figures.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import time
from pathlib import Path

import domain_coordinator
import numpy as np

ROOT = Path(__file__).resolve().parent.parent
BIN = Path(sys.executable).parent
sys.path.insert(0, str(ROOT))

from bench.common import stop_processes  # noqa: E402


def start(exe: str, *args: str) -> subprocess.Popen:
    return subprocess.Popen([str(BIN / exe), '--ros-args', '--params-file',
                             str(ROOT / 'config/sphere.yaml'), *args], cwd=ROOT,
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)


def main() -> int:
    with domain_coordinator.domain_id() as domain:
        os.environ['ROS_DOMAIN_ID'] = str(domain)
        os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
        os.environ.pop('ROS_LOCALHOST_ONLY', None)
        import rclpy
        from builtin_interfaces.msg import Time
        from diagnostic_msgs.msg import DiagnosticArray
        from nav_msgs.msg import Odometry, Path as PathMsg
        from rclpy.executors import SingleThreadedExecutor
        from rclpy.qos import QoSProfile, ReliabilityPolicy
        from rosgraph_msgs.msg import Clock
        from std_msgs.msg import Float64MultiArray

        from sphere_control.goal_node import make_path

        rclpy.init()
        node = rclpy.create_node('bench_pipeline')
        ex = SingleThreadedExecutor()
        ex.add_node(node)
        reliable = QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE)
        state = {'clock': 0.0, 'fake': False, 'cmds': [], 'odom': None, 'diag': {}}

        def spin(seconds: float, until=None) -> bool:
            end = time.monotonic() + seconds
            while time.monotonic() < end:
                ex.spin_once(timeout_sec=0.002)
                if until is not None and until():
                    return True
            return until is None

        clock_pub = node.create_publisher(Clock, '/clock', 10)
        odom_pub = node.create_publisher(Odometry, 'odom', reliable)
        goal_pub = node.create_publisher(PathMsg, 'goal_path', QoSProfile(
            depth=1, reliability=ReliabilityPolicy.RELIABLE))
        fake_t = [0.0]

        def fake_tick() -> None:
            if not state['fake']:
                return
            fake_t[0] += 0.005
            sec = int(fake_t[0])
            stamp = Time(sec=sec, nanosec=int((fake_t[0] - sec) * 1e9))
            clock_pub.publish(Clock(clock=stamp))
            msg = Odometry()
            msg.header.stamp, msg.header.frame_id = stamp, 'odom'
            msg.pose.pose.orientation.w = 1.0
            odom_pub.publish(msg)

        def on_clock(m: Clock) -> None:
            state['clock'] = m.clock.sec + 1e-9 * m.clock.nanosec

        def on_cmd(m: Float64MultiArray) -> None:
            state['cmds'].append((time.monotonic(), state['clock'], list(m.data)))

        def on_diag(m: DiagnosticArray) -> None:
            for s in m.status:
                state['diag'][s.name] = (s.message, {k.key: k.value for k in s.values})

        node.create_timer(0.005, fake_tick)
        node.create_subscription(Clock, '/clock', on_clock, QoSProfile(
            depth=10, reliability=ReliabilityPolicy.BEST_EFFORT))
        node.create_subscription(Float64MultiArray, 'rotor_speed_controller/commands', on_cmd,
                                 1000)
        node.create_subscription(Odometry, 'odom', lambda m: state.__setitem__('odom', m),
                                 reliable)
        node.create_subscription(DiagnosticArray, '/diagnostics', on_diag, 100)

        def planner_state() -> str:
            return state['diag'].get('/sphere_planner', ('', {}))[1].get('state', '')

        # 1. latency against path size
        latency = []
        state['fake'] = True
        planner = start('sphere_planner', '-p', 'use_sim_time:=true', '-p', 'odom_timeout:=0.0',
                        '-p', 'mode:=open_loop')
        spin(60, lambda: goal_pub.get_subscription_count() > 0)
        spin(1.0)
        for n in (10, 100, 1000, 10000, 100000):
            times = []
            for _ in range(3):
                u = np.linspace(0, 2 * np.pi, n)
                pts = np.stack([0.5 * np.sin(u), 0.25 * np.sin(2 * u)], 1)
                state['cmds'].clear()
                msg = make_path(pts, 'odom')
                t0 = time.monotonic()
                goal_pub.publish(msg)
                ok = spin(120, lambda: any(any(c[2]) for c in state['cmds']))
                first = next(c[0] for c in state['cmds'] if any(c[2])) if ok else float('nan')
                times.append(first - t0)
                goal_pub.publish(make_path([], 'odom'))   # cancel, ramp down
                spin(15, lambda: planner_state() in ('rejected', 'idle') and
                     state['cmds'] and not any(state['cmds'][-1][2]))
                spin(0.5)
            latency.append({'waypoints': n, 'latency_s': float(np.median(times))})
            print(latency[-1], flush=True)
        stop_processes([planner])
        state['fake'] = False

        # 2. jitter on sim time and 3. real-time factor
        goal = np.array([[0.0, 0.0], [0.2, 0.0], [0.3, 0.1]])
        length = 0.2 + float(np.hypot(0.1, 0.1))
        runs = []
        for rtf, source in ((1.0, 'stream'), (1.0, 'trajectory'), (2.0, 'trajectory'),
                            (4.0, 'trajectory'), (8.0, 'trajectory'), (16.0, 'trajectory')):
            state['cmds'].clear()
            state['odom'] = None
            state['diag'].clear()
            procs = [start('sphere_sim', '-p', f'real_time_factor:={rtf}', '-p',
                           f'speed_source:={source}'),
                     start('sphere_planner', '-p', 'use_sim_time:=true', '-p',
                           'mode:=open_loop')]
            spin(60, lambda: goal_pub.get_subscription_count() > 0 and state['odom'] is not None)
            spin(1.0)
            goal_pub.publish(make_path(goal, 'odom'))
            spin(120, lambda: planner_state() == 'executing')
            spin(300, lambda: planner_state() in ('succeeded', 'aborted', 'rejected'))
            spin(1.0)
            p = state['odom'].pose.pose.position
            err = float(np.hypot(p.x - goal[-1, 0], p.y - goal[-1, 1]))
            sim_diag = state['diag'].get('/sphere_sim', ('', {}))[1]
            achieved = float(sim_diag.get('achieved_real_time_factor', 'nan'))
            arrivals = np.array([c[1] for c in state['cmds'] if any(c[2])])
            gaps = np.diff(arrivals) if arrivals.size > 2 else np.array([np.nan])
            runs.append({'real_time_factor': rtf, 'source': source, 'state': planner_state(),
                         'final_error_m': err, 'relative_error': err / length,
                         'achieved_real_time_factor': achieved,
                         'command_gap_median_s': float(np.median(gaps)),
                         'command_gap_p99_s': float(np.percentile(gaps, 99)),
                         'command_gap_max_s': float(np.max(gaps))})
            print(runs[-1], flush=True)
            stop_processes(procs)
        node.destroy_node()
        rclpy.try_shutdown()
    ok = [r['real_time_factor'] for r in runs
          if r['source'] == 'trajectory' and r['relative_error'] < 1e-6]
    out = {'benchmark': 'pipeline', 'latency': latency, 'runs': runs,
           'highest_rtf_meeting_1e-6': max(ok) if ok else None}
    (ROOT / 'bench/results').mkdir(exist_ok=True)
    (ROOT / 'bench/results/pipeline.json').write_text(json.dumps(out, indent=2) + '\n')
    return 0


def markdown(data: dict) -> str:
    """README tables of a pipeline.json."""
    lines = ['| goal poses | goal to first command [ms] |', '|---:|---:|']
    lines += [f"| {r['waypoints']:,} | {1e3 * r['latency_s']:.0f} |" for r in data['latency']]
    lines += ['', '| real_time_factor asked | achieved | commands | final error [m] | '
              'relative | command gap median / p99 / max [ms sim time] |',
              '|---:|---:|---|---:|---:|---|']
    for r in data['runs']:
        lines.append(f"| {r['real_time_factor']:g} | {r['achieved_real_time_factor']:.2f} | "
                     f"{r['source']} | {r['final_error_m']:.2e} | {r['relative_error']:.1e} | "
                     f"{1e3 * r['command_gap_median_s']:.1f} / "
                     f"{1e3 * r['command_gap_p99_s']:.1f} / "
                     f"{1e3 * r['command_gap_max_s']:.1f} |")
    best = data['highest_rtf_meeting_1e-6']
    lines += ['', 'Highest real_time_factor meeting 1e-6 of the path length (trajectory '
              f'mode): {best}']
    return '\n'.join(lines)


if __name__ == '__main__':
    sys.exit(main())
