"""The live view's cost: the simulator and the planner with and without the bridge and a client.

1. The demo's run: ``sphere_sim`` (real time) and ``sphere_planner`` (closed loop, sim time)
   drive the figure-eight preset; measured here, in the run's executing phase: the simulator's
   achieved real-time factor (sim time over wall time of /clock), the planner's command jitter
   (the wall-time gaps between its rotor commands, 10 ms nominal: standard deviation, 99th
   percentile and mean deviation from 10 ms, pooled over the runs; all times are the
   middleware's source timestamps, i.e. when the simulator and the planner published, so this
   script's own scheduling does not count) and, with the bridge, its CPU, the client's and what
   the client got. Interleaved run by run: no bridge, and ``sphere_bridge`` (default priority
   ``low``, nice 10) with one connected client (a separate process that subscribes to every
   channel and reads everything).
2. The simulator alone as fast as it goes (real_time_factor 1000, ball at rest), without and
   with the bridge and a client.

Writes bench/results/bridge.json. Run alone: the machine's load changes the figures.
"""

from __future__ import annotations

import json
from pathlib import Path
import subprocess
import sys
import time

import numpy as np

from sphere_harness.processes import cpu_seconds, isolated_domain, ScriptNode, start_node
from sphere_harness.processes import stop_processes

ROOT = Path(__file__).resolve().parent.parent
ROUNDS = 8
#: (name, the bridge's arguments or None for no bridge)
CONFIGS = (('none', None), ('low', ('-p', 'priority:=low')))
CLIENT_SECONDS = 600.0


def client_main(port: int, out: str) -> int:
    """Run the connected viewer (its own process): subscribe to all, read until SIGINT."""
    import signal
    from websockets.exceptions import ConnectionClosed

    from sphere_harness.foxglove_client import FoxgloveClient
    stop = []
    signal.signal(signal.SIGINT, lambda *_: stop.append(1))
    client = FoxgloveClient(port, keep=False)
    deadline = time.monotonic() + CLIENT_SECONDS
    try:
        while not stop and time.monotonic() < deadline:
            client.subscribe_all()
            for _ in range(200):
                if not client.pump(0.01):
                    break
    except ConnectionClosed:      # the bridge went first
        pass
    Path(out).write_text(json.dumps(client.counts))
    client.close()
    return 0


def start_bridge(port: int, out: Path,
                 args: tuple[str, ...]) -> tuple[subprocess.Popen, subprocess.Popen]:
    bridge = start_node('sphere_bridge', '-p', f'port:={port}', *args)
    deadline = time.monotonic() + 60
    client = None
    while time.monotonic() < deadline and client is None:
        time.sleep(0.2)
        probe = subprocess.run([sys.executable, '-c', (
            'import sys; from sphere_harness.foxglove_client import FoxgloveClient; '
            f'FoxgloveClient({port}, timeout=2).close()')], capture_output=True)
        if probe.returncode == 0:
            client = subprocess.Popen([sys.executable, __file__, '--client', str(port),
                                       str(out)], cwd=ROOT)
    if client is None:
        raise SystemExit('bench_bridge: the bridge did not come up')
    return bridge, client


def main() -> int:
    with isolated_domain() as domain:
        from diagnostic_msgs.msg import DiagnosticArray
        from nav_msgs.msg import Odometry, Path as PathMsg
        from rclpy.qos import QoSProfile, ReliabilityPolicy
        from rosgraph_msgs.msg import Clock
        from std_msgs.msg import Float64MultiArray

        from sphere_common.params_file import load_node_params
        from sphere_control.goal_node import make_path
        from sphere_control.goals import preset_path

        script = ScriptNode('bench_bridge')
        node, spin = script.node, script.spin
        reliable = QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE)
        state: dict = {'clock': [], 'cmds': [], 'odom': None, 'diag': {}}

        def on_diag(m: DiagnosticArray) -> None:
            for s in m.status:
                state['diag'][s.name] = {k.key: k.value for k in s.values}

        # Times are the middleware's source timestamps (when the simulator and the planner
        # published), so that this script's own scheduling does not count as their jitter.
        def on_clock(m: Clock, info: dict) -> None:
            state['clock'].append((1e-9 * info['source_timestamp'],
                                   m.clock.sec + 1e-9 * m.clock.nanosec))

        def on_cmd(m: Float64MultiArray, info: dict) -> None:
            state['cmds'].append(1e-9 * info['source_timestamp'])
        node.create_subscription(Clock, '/clock', on_clock, 100)
        node.create_subscription(Float64MultiArray, 'rotor_speed_controller/commands', on_cmd,
                                 1000)
        node.create_subscription(Odometry, 'odom', lambda m: state.__setitem__('odom', m),
                                 reliable)
        node.create_subscription(DiagnosticArray, '/diagnostics', on_diag, 100)
        goal_pub = node.create_publisher(PathMsg, 'goal_path', reliable)
        radius = load_node_params(ROOT / 'config/sphere.yaml', 'sphere_planner')['robot.radius']
        goal = preset_path('figure8', radius)
        port = 8765 + domain % 1000

        def planner_state() -> str:
            return state['diag'].get('/sphere_planner', {}).get('state', '')

        runs, all_gaps = [], {name: [] for name, _ in CONFIGS}
        for k in range(len(CONFIGS) * ROUNDS):
            config, args = CONFIGS[k % len(CONFIGS)]
            with_bridge = args is not None
            state.update(clock=[], cmds=[], odom=None, diag={})
            out = ROOT / 'bench/results' / f'.bridge_client_{k}.json'
            extra = start_bridge(port, out, args) if with_bridge else ()
            client_start = time.monotonic()
            procs = [start_node('sphere_sim'),
                     start_node('sphere_planner', '-p', 'use_sim_time:=true')]
            spin(60, lambda: goal_pub.get_subscription_count() > 0 and state['odom'] is not None
                 and state['diag'].get('/sphere_planner', {}).get('odometry_received')
                 == 'True')
            goal_pub.publish(make_path(goal, 'odom'))
            spin(120, lambda: planner_state() == 'executing')
            state.update(clock=[], cmds=[])
            cpu0 = cpu_seconds(extra[0].pid) if with_bridge else 0.0
            client0 = cpu_seconds(extra[1].pid) if with_bridge else 0.0
            t0 = time.monotonic()
            spin(300, lambda: planner_state() in ('succeeded', 'aborted', 'rejected'))
            wall = time.monotonic() - t0
            bridge_cpu = (cpu_seconds(extra[0].pid) - cpu0) / wall if with_bridge else None
            client_cpu = (cpu_seconds(extra[1].pid) - client0) / wall if with_bridge else None
            clock = np.array(state['clock'])
            rtf = float((clock[-1, 1] - clock[0, 1]) / (clock[-1, 0] - clock[0, 0]))
            gaps = np.diff(np.array(state['cmds']))
            all_gaps[config].append(gaps)
            run = {'config': config, 'bridge': with_bridge, 'state': planner_state(),
                   'achieved_rtf': rtf,
                   'commands': int(gaps.size + 1),
                   'command_gap_std_ms': float(1e3 * np.std(gaps)),
                   'command_gap_p99_ms': float(1e3 * np.percentile(gaps, 99)),
                   'command_gap_mad_ms': float(1e3 * np.mean(np.abs(gaps - 0.01))),
                   'bridge_cpu_cores': bridge_cpu, 'client_cpu_cores': client_cpu}
            stop_processes(procs)
            if with_bridge:
                stop_processes(list(extra[::-1]))
                run['client_seconds'] = time.monotonic() - client_start
                counts = json.loads(out.read_text())
                out.unlink()
                run['client_messages'] = sum(c[0] for c in counts.values())
                run['client_megabytes'] = sum(c[1] for c in counts.values()) / 1e6
                run['client_topics'] = len(counts)
                bridge_diag = state['diag'].get('/sphere_bridge', {})
                run['slow_client_reports'] = int(bridge_diag.get('slow_client_reports', 0))
            runs.append(run)
            print(run, flush=True)

        # 2. the simulator alone, as fast as it goes
        fastest = []
        for k in range(len(CONFIGS) * 3):
            config, args = CONFIGS[k % len(CONFIGS)]
            with_bridge = args is not None
            state.update(clock=[], diag={})
            out = ROOT / 'bench/results' / f'.bridge_client_fast_{k}.json'
            extra = start_bridge(port, out, args) if with_bridge else ()
            sim = start_node('sphere_sim', '-p', 'real_time_factor:=1000.0')
            spin(60, lambda: len(state['clock']) > 10)
            spin(2.0)
            state['clock'] = []
            spin(8.0)
            clock = np.array(state['clock'])
            rtf = float((clock[-1, 1] - clock[0, 1]) / (clock[-1, 0] - clock[0, 0]))
            stop_processes([sim])
            if with_bridge:
                stop_processes(list(extra[::-1]))
                out.unlink(missing_ok=True)
            fastest.append({'config': config, 'achieved_rtf': rtf})
            print(fastest[-1], flush=True)
        script.close()

    summary: dict = {}
    for config, _ in CONFIGS:
        gaps = np.concatenate(all_gaps[config])
        rows = [r for r in runs if r['config'] == config]
        summary[config] = {
            'achieved_rtf': float(np.median([r['achieved_rtf'] for r in rows])),
            'command_gap_std_ms': float(1e3 * np.std(gaps)),
            'command_gap_p99_ms': float(1e3 * np.percentile(gaps, 99)),
            'command_gap_mad_ms': float(1e3 * np.mean(np.abs(gaps - 0.01))),
            'fastest_rtf': float(np.median([r['achieved_rtf'] for r in fastest
                                            if r['config'] == config]))}
        if config != 'none':
            for key in ('bridge_cpu_cores', 'client_cpu_cores'):
                summary[config][key] = float(np.median([r[key] for r in rows]))
    out = {'benchmark': 'bridge', 'runs': runs, 'fastest': fastest, 'summary': summary}
    (ROOT / 'bench/results').mkdir(exist_ok=True)
    (ROOT / 'bench/results/bridge.json').write_text(json.dumps(out, indent=2) + '\n')
    return 0


def markdown(data: dict) -> str:
    """README table of a bridge.json."""
    s = data['summary']
    rounds = sum(r['config'] == 'none' for r in data['runs'])
    lines = [f'| ({rounds} runs each, interleaved) | no bridge | bridge and a client | '
             'difference | spread of the runs without / with |', '|---|---:|---:|---:|---|']
    rows = (('simulator real-time factor, demo run (asked 1; median)', 'achieved_rtf', '.4f'),
            ('planner command gap, std [ms] (10 ms nominal)', 'command_gap_std_ms', '.3f'),
            ('planner command gap, 99th percentile [ms]', 'command_gap_p99_ms', '.2f'),
            ('planner command gap, mean deviation from 10 ms [ms]', 'command_gap_mad_ms',
             '.3f'))
    for label, key, fmt in rows:
        base, value = s['none'][key], s['low'][key]
        spread = ' / '.join(
            '{:{f}}-{:{f}}'.format(min(v), max(v), f=fmt) for v in (
                [r[key] for r in data['runs'] if r['config'] == c] for c in ('none', 'low')))
        lines.append(f'| {label} | {base:{fmt}} | {value:{fmt}} | '
                     f'{100 * (value - base) / base:+.1f} % | {spread} |')
    base, value = s['none']['fastest_rtf'], s['low']['fastest_rtf']
    lines.append(f'| simulator alone as fast as it goes (asked 1000; median of 3) | {base:.1f} | '
                 f'{value:.1f} | {100 * (value - base) / base:+.1f} % | |')
    with_runs = [r for r in data['runs'] if r['config'] == 'low']
    messages = np.median([r['client_messages'] / r['client_seconds'] for r in with_runs])
    megabytes = np.median([r['client_megabytes'] / r['client_seconds'] for r in with_runs])
    lines += ['', "Bridge CPU at the demo's topic rates (every topic relayed, the scene at "
              f"20 Hz, one client on every channel): {s['low']['bridge_cpu_cores']:.3f} of a "
              f"core (at nice 10; the client process: {s['low']['client_cpu_cores']:.3f}); the "
              f'client received {messages:.0f} messages/s ({megabytes:.2f} MB/s) on '
              f"{with_runs[0]['client_topics']} channels, slow-client reports: "
              f"{max(r['slow_client_reports'] for r in with_runs)}. Gap statistics pool the "
              "runs of a configuration; times are the publishers' source timestamps."]
    return '\n'.join(lines)


if __name__ == '__main__':
    if len(sys.argv) == 4 and sys.argv[1] == '--client':
        sys.exit(client_main(int(sys.argv[2]), sys.argv[3]))
    sys.exit(main())
