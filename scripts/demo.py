"""``make demo``: the stack's main job, end to end, in about a minute.

1. Offline: plan the paper's two examples (Sec. 5.1, 5.2), draw Figures 3 and 4, simulate the
   slalom with the full dynamics and draw the tracking and health plot.
2. Over ROS: start ``sphere_recorder``, ``sphere_bridge`` (the Foxglove live view; its URL is
   printed, nothing waits for a viewer), ``sphere_sim`` and ``sphere_planner`` as processes with
   config/sphere.yaml (isolated DDS domain, sim time), publish a preset goal, wait for
   ``succeeded``, print a summary and shut everything down (also on Ctrl-C). The run is
   recorded into an MCAP bag (``demo_output/<preset>_bag``), described as ``ros2 bag info``
   would, and drawn from the bag into a one-page summary (``run_summary.png``).
"""

from __future__ import annotations

import argparse
import os
from pathlib import Path
import shutil
import socket
import subprocess
import sys
import time

import domain_coordinator
import numpy as np

from sphere_harness.processes import stop_processes

ROOT = Path(__file__).resolve().parent.parent
BIN = Path(sys.executable).parent


def run(cmd: list[str]) -> None:
    """Run a tool; stop the demo with its message if it fails."""
    print('$', ' '.join(Path(c).name if k == 0 else c for k, c in enumerate(cmd)), flush=True)
    done = subprocess.run(cmd, cwd=ROOT, capture_output=True, text=True)
    if done.returncode != 0:
        raise SystemExit(f'demo: {Path(cmd[0]).name} failed: {done.stderr.strip()}')


def free_port(preferred: int) -> int:
    """Return ``preferred`` if nothing listens on it, else a free port the system picks."""
    for port in (preferred, 0):
        with socket.socket() as s:
            try:
                s.bind(('0.0.0.0', port))
            except OSError:
                continue
            return s.getsockname()[1]
    raise SystemExit('demo: no free TCP port for the live view')


def offline(out: Path) -> None:
    for name, fig in (('circle', 3), ('slalom', 4)):
        plan = out / f'{name}_plan.csv'
        run([str(BIN / 'sphere_plan'), '--params', 'config/paper.yaml', '--example', name,
             '--dt', '0.001', '--out', str(plan)])
        run([str(BIN / 'sphere_plot'), '--plan', str(plan), '--kind', 'momentum',
             '--title', f'Sec. 5 {name}: K(t) (cf. Fig. {fig} of the paper) and the path',
             '--out', str(out / f'figure{fig}_{name}.png')])
    plan = out / 'slalom_plan.csv'
    run([str(BIN / 'sphere_simulate'), '--params', 'config/paper.yaml', '--plan', str(plan),
         '--out', str(out / 'slalom_run.csv'), '--rtol', '1e-10'])
    run([str(BIN / 'sphere_plot'), '--plan', str(plan), '--run', str(out / 'slalom_run.csv'),
         '--kind', 'tracking', '--title', 'slalom: plan against the full dynamics',
         '--out', str(out / 'slalom_tracking.png')])
    p = np.genfromtxt(plan, delimiter=',', names=True, dtype=None, encoding=None)
    r = np.genfromtxt(out / 'slalom_run.csv', delimiter=',', names=True)
    err = np.hypot(p['x'] - r['x'], p['y'] - r['y']).max()
    print(f'offline: slalom simulated with the full dynamics stays within {err:.2e} R of the '
          f'plan; |M| <= {np.sqrt(r["M_x"]**2 + r["M_y"]**2 + r["M_z"]**2).max():.1e}')


def online(out: Path, preset: str, timeout: float, source: str, hold: float) -> None:
    import rclpy
    from diagnostic_msgs.msg import DiagnosticArray
    from nav_msgs.msg import Odometry
    from rclpy.context import Context
    from rclpy.executors import SingleThreadedExecutor
    from std_msgs.msg import Float64MultiArray

    from sphere_common.params_file import load_node_params
    from sphere_control.goals import preset_path
    from sphere_control.goal_node import make_path

    params = ['--params-file', str(ROOT / 'config/sphere.yaml')]
    # streamed commands: the planner's closed loop (its default); the timed plan: open loop
    mode = 'closed_loop' if source == 'stream' else 'open_loop'
    bag = out / f'{preset}_bag'
    if bag.exists():
        shutil.rmtree(bag)
        print(f'removed the previous demo recording {bag.name}')
    recorder = subprocess.Popen([str(BIN / 'sphere_recorder'), '--ros-args', '-p',
                                 f'output:={bag}', '-p',
                                 'exclude_regex:=^/(rosout|parameter_events)$'], cwd=ROOT,
                                stdout=subprocess.DEVNULL, stderr=subprocess.STDOUT)
    time.sleep(0.5)
    port = free_port(8765)
    bridge = subprocess.Popen([str(BIN / 'sphere_bridge'), '--ros-args', *params, '-p',
                               f'port:={port}'], cwd=ROOT, stdout=subprocess.DEVNULL,
                              stderr=subprocess.STDOUT)
    print(f'live view: sphere_bridge on port {port}: in the Foxglove app, Open connection -> '
          f'ws://localhost:{port} (layout: docs/foxglove_layout.json), or open '
          f'https://app.foxglove.dev/?ds=foxglove-websocket&ds.url=ws://localhost:{port}',
          flush=True)
    procs = [subprocess.Popen([str(BIN / 'sphere_sim'), '--ros-args', *params,
                               '-p', f'speed_source:={source}'], cwd=ROOT,
                              stdout=subprocess.DEVNULL, stderr=subprocess.STDOUT),
             subprocess.Popen([str(BIN / 'sphere_planner'), '--ros-args', *params,
                               '-p', 'use_sim_time:=true', '-p', f'mode:={mode}'], cwd=ROOT,
                              stdout=subprocess.DEVNULL, stderr=subprocess.STDOUT)]
    print(f'started sphere_sim (following the {source} commands) and sphere_planner '
          f'({mode.replace("_", " ")}, config/sphere.yaml, sim time)')
    print(f'recording every topic (but /rosout, /parameter_events) into {bag}')
    ctx = Context()
    rclpy.init(context=ctx)
    node = rclpy.create_node('sphere_demo', context=ctx)
    ex = SingleThreadedExecutor(context=ctx)
    ex.add_node(node)
    seen: dict = {'state': None, 'odom': None, 'w': 0.0, 'u': 0.0, 'message': '',
                  'planned': None, 'duration': float('nan')}

    def on_diag(msg: DiagnosticArray) -> None:
        for st in msg.status:
            if st.name.endswith('sphere_bridge'):
                seen['viewers'] = {k.key: k.value for k in st.values}.get(
                    'connections_total', '0')
            if st.name.endswith('sphere_planner'):
                kv = {k.key: k.value for k in st.values}
                seen['state'], seen['message'] = kv.get('state'), st.message
                if float(kv.get('plan_duration', 0.0)) > 0:
                    seen['duration'] = float(kv['plan_duration'])

    node.create_subscription(DiagnosticArray, '/diagnostics', on_diag, 50)
    node.create_subscription(Odometry, 'odom', lambda m: seen.__setitem__('odom', m), 10)
    node.create_subscription(Float64MultiArray, 'rotor_speed_controller/commands',
                             lambda m: seen.__setitem__('w', max(seen['w'], *np.abs(m.data))),
                             10)
    node.create_subscription(Float64MultiArray, 'rotor_voltage_controller/commands',
                             lambda m: seen.__setitem__('u', max(seen['u'], *np.abs(m.data))),
                             10)
    from nav_msgs.msg import Path as PathMsg
    from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
    latched = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE,
                         durability=DurabilityPolicy.TRANSIENT_LOCAL)
    node.create_subscription(PathMsg, 'planned_path',
                             lambda m: seen.__setitem__('planned', m), latched)
    pub = node.create_publisher(PathMsg, 'goal_path', 1)
    try:
        deadline = time.monotonic() + 60

        def planner_listens() -> bool:   # the recorder subscribes too: wait for the planner
            return any(i.node_name == 'sphere_planner'
                       for i in node.get_subscriptions_info_by_topic('goal_path'))
        while (not planner_listens() or seen['odom'] is None) \
                and time.monotonic() < deadline:
            ex.spin_once(timeout_sec=0.05)
        if not planner_listens() or seen['odom'] is None:
            raise SystemExit('demo: the planner or the simulator did not come up')
        radius = load_node_params(ROOT / 'config/sphere.yaml', 'sphere_planner')['robot.radius']
        goal = preset_path(preset, radius)
        pub.publish(make_path(goal, 'odom'))
        print(f'published the {preset} preset ({len(goal)} poses) on goal_path')
        start = time.monotonic()
        while seen['state'] not in ('succeeded', 'rejected', 'aborted'):
            ex.spin_once(timeout_sec=0.05)
            if time.monotonic() - start > timeout:
                raise SystemExit(f'demo: no result after {timeout:.0f} s (planner state '
                                 f'{seen["state"]}: {seen["message"]})')
        elapsed = time.monotonic() - start
        if hold > 0:
            print(f'holding the stack (and the live view) for {hold:.0f} s; Ctrl-C ends it',
                  flush=True)
        end = time.monotonic() + max(1.5, hold)
        while time.monotonic() < end:
            ex.spin_once(timeout_sec=0.05)
        o = seen['odom'].pose.pose
        final = np.array([o.position.x, o.position.y])
        length = float(np.sum(np.hypot(*np.diff(goal, axis=0).T)))
        print(f'planner: {seen["state"]} ({seen["message"]}) after {elapsed:.1f} s wall')
        angle = float('nan')
        if seen['planned'] is not None and seen['planned'].poses:
            p = seen['planned'].poses[-1].pose.orientation
            q_plan = np.array([p.w, p.x, p.y, p.z])
            q_end = np.array([o.orientation.w, o.orientation.x, o.orientation.y,
                              o.orientation.z])
            from sphere_common.rotations import quat_multiply
            rel = quat_multiply(q_plan * [1.0, -1.0, -1.0, -1.0], q_end)
            angle = 2 * float(np.arctan2(np.linalg.norm(rel[1:]), abs(rel[0])))
        print(f'summary: path length {length:.3f} m, plan duration {seen["duration"]:.2f} s '
              '(sim time), final position error '
              f'{np.linalg.norm(final - goal[-1]) * 1000:.3f} mm '
              f'({mode.replace("_", " ")}, {source} commands), final orientation error '
              f'{angle:.1e} rad against the plan (free final orientation); peak rotor speed '
              f'{seen["w"]:.1f} rad/s, peak voltage {seen["u"]:.2f} V')
        print(f'live view: {seen.get("viewers", "0")} Foxglove clients connected during the run')
    finally:
        node.destroy_node()
        ex.shutdown()
        rclpy.try_shutdown(context=ctx)
        stop_processes(procs)
        stop_processes([bridge])
        stop_processes([recorder])       # the recorder last: it sees everything
        print('stopped sphere_sim, sphere_planner, sphere_bridge and sphere_recorder')
    if (bag / 'metadata.yaml').exists():
        info = subprocess.run([str(BIN / 'sphere_replay'), '--info', str(bag)], cwd=ROOT,
                              capture_output=True, text=True)
        print(info.stdout.rstrip())
        run([str(BIN / 'sphere_plot'), '--bag', str(bag), '--params', 'config/sphere.yaml',
             '--kind', 'summary', '--title',
             f'{preset}: recorded ROS run ({mode.replace("_", " ")}, {source} commands)',
             '--out', str(out / 'run_summary.png')])
        print(f'replay it with: .venv/bin/sphere_replay {bag.relative_to(ROOT)}')


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split('\n')[0])
    parser.add_argument('--out', default='demo_output', help='output folder')
    parser.add_argument('--preset', default='figure8', help='goal preset for the ROS part')
    parser.add_argument('--timeout', type=float, default=120.0, help='ROS part timeout [s]')
    parser.add_argument('--source', choices=('stream', 'trajectory'), default='stream',
                        help='which planner output drives the simulated rotors: the 100 Hz '
                        'stream of the closed loop (default) or the open loop timed plan')
    parser.add_argument('--hold', type=float, default=0.0,
                        help='keep the nodes and the live view running this long after the '
                        'goal [s] (the demo never waits for a viewer otherwise)')
    args = parser.parse_args()
    out = (ROOT / args.out).resolve()
    out.mkdir(parents=True, exist_ok=True)
    print(f'demo output folder: {out}')
    offline(out)
    with domain_coordinator.domain_id() as domain:
        os.environ['ROS_DOMAIN_ID'] = str(domain)
        os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
        os.environ.pop('ROS_LOCALHOST_ONLY', None)
        try:
            online(out, args.preset, args.timeout, args.source, args.hold)
        except KeyboardInterrupt:
            print('demo: interrupted; nodes stopped')
            return 130
    print(f'figures and CSVs are in {out}')
    return 0


if __name__ == '__main__':
    sys.exit(main())
