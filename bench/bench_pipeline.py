"""The planner over ROS: goal-to-first-command latency, command jitter, highest real-time factor.

1. Latency: ``sphere_planner`` with a fake robot at rest (this script publishes /clock at
   100 Hz and odom at 50 Hz, the simulator's default rates); a figure-eight goal of N poses
   is published and the wall time to the first rotor command is measured (planning and DDS
   included), open and closed loop. Then, beside the
   simulator, the planner's CPU idle and while holding a reached goal, and how far the held
   ball moves while a 100,000-pose goal is planned.
2. Jitter: ``sphere_sim`` (real time) and ``sphere_planner`` on sim time; the sim time at which
   each streamed command arrives here, against the 10 ms command period.
3. Real-time factor: the same pair in trajectory mode at increasing ``real_time_factor``; the
   final position error on a 0.3 m polyline with a corner (target 1e-6 of the path length) and
   the factor the simulator achieved.

Writes bench/results/pipeline.json. Run alone: the machine's load changes the figures.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path
import subprocess
import sys
import time

import numpy as np

from sphere_harness.processes import cpu_seconds, isolated_domain, ScriptNode, start_node
from sphere_harness.processes import stop_processes

ROOT = Path(__file__).resolve().parent.parent


start = start_node


def _commit(checkout: str) -> str:
    """Return the short commit of a checkout (a dirty tree is marked +)."""
    git = ['git', '-C', checkout]
    head = subprocess.run(git + ['rev-parse', '--short', 'HEAD'], capture_output=True,
                          text=True).stdout.strip()
    dirty = subprocess.run(git + ['status', '--porcelain', '--untracked-files=no'],
                           capture_output=True, text=True).stdout.strip()
    return head + ('+' if dirty else '')


def cpu_share(pid: int, spin, seconds: float) -> float:
    """Cores a process uses over ``seconds`` of wall time (the caller keeps spinning)."""
    c0, t0 = cpu_seconds(pid), time.monotonic()
    spin(seconds)
    return (cpu_seconds(pid) - c0) / (time.monotonic() - t0)


def hold_while_planning(start, spin, state, goal_pub, make_path, planner_state,
                        base: str | None = None) -> dict:
    """Measure the simulator (real time) with the closed-loop planner.

    CPU idle, a short goal, CPU while holding it, then a 100,000-pose goal: the ball's largest
    displacement until that plan starts. ``base``: the planner of that checkout.
    """
    procs = [start('sphere_sim', '-p', 'speed_source:=stream'),
             start('sphere_planner', '-p', 'use_sim_time:=true', base=base)]
    try:
        spin(60, lambda: goal_pub.get_subscription_count() > 0 and state['odom'] is not None
             and state['diag'].get('/sphere_planner', ('', {}))[1].get(
                 'odometry_received') == 'True')
        idle = cpu_share(procs[1].pid, spin, 10.0)
        goal_pub.publish(make_path(np.array([[0.0, 0.0], [0.2, 0.0]]), 'odom'))
        spin(120, lambda: planner_state() == 'succeeded')
        held = cpu_share(procs[1].pid, spin, 10.0)
        p = state['odom'].pose.pose.position
        start_xy = np.array([p.x, p.y])
        n = 100000
        u = np.linspace(0, 2 * np.pi, n)
        pts = start_xy + np.stack([0.5 * np.sin(u), 0.25 * np.sin(2 * u)], 1)
        moved = [0.0]

        def watch() -> bool:
            q = state['odom'].pose.pose.position
            moved[0] = max(moved[0], float(np.hypot(q.x - start_xy[0], q.y - start_xy[1])))
            return planner_state() == 'executing'
        t0 = time.monotonic()
        goal_pub.publish(make_path(pts, 'odom'))
        spin(120, lambda: planner_state() == 'planning')
        spin(300, watch)
        planning = time.monotonic() - t0
        return {'planner_cpu_idle': idle, 'planner_cpu_holding': held,
                'planning_100k_s': planning, 'ball_moved_while_planning_m': moved[0]}
    finally:
        stop_processes(procs)


#: Goal sizes [poses] of the latency part (the last one not in the side-by-side runs).
LATENCY_SIZES = (10, 100, 1000, 10000, 100000)


def latency_runs(start, spin, state, goal_pub, make_path, planner_state, mode: str,
                 sizes, base: str | None = None) -> list[dict]:
    """Return the median goal-to-first-command latency per goal size, one planner started.

    ``base``: the planner of that checkout (side by side); the fake robot at rest answers.
    """
    from rclpy.serialization import serialize_message
    state['diag'].clear()       # (the planner before, of the same name, said it had odometry)
    planner = start('sphere_planner', '-p', 'use_sim_time:=true', '-p', 'odom_timeout:=0.0',
                    '-p', f'mode:={mode}', base=base)
    rows = []
    try:
        # (and its kernels compiled: a first start compiles them for seconds; a planner from
        # before the warm-up does not say)
        keys = ('odometry_received',) + (('planner_warm',) if base is None else ())
        spin(60, lambda: goal_pub.get_subscription_count() > 0 and all(
            state['diag'].get('/sphere_planner', ('', {}))[1].get(key) == 'True'
            for key in keys))
        for n in sizes:
            times = []
            for _ in range(9 if n <= 1000 else 3):      # (medians: the small ones vary)
                u = np.linspace(0, 2 * np.pi, n)
                pts = np.stack([0.5 * np.sin(u), 0.25 * np.sin(2 * u)], 1)
                state['cmds'].clear()
                # (serialized before the clock starts: rclpy's own serialization of a
                # 1,000-pose Path costs its sender 10 ms, 65 ms at 10,000, not the planner)
                msg = serialize_message(make_path(pts, 'odom'))
                t0 = time.monotonic()
                goal_pub.publish(msg)
                ok = spin(120, lambda: bool(state['cmds']))
                times.append(state['cmds'][0][0] - t0 if ok else float('nan'))
                if not ok:      # say why: a benchmark figure of NaN needs its reason
                    print(f'no command for goal {mode} {n}:',
                          state['diag'].get('/sphere_planner', ('', {}))[0], flush=True)
                spin(120, lambda: planner_state() == 'executing')
                goal_pub.publish(make_path([], 'odom'))   # cancel, ramp down
                spin(15, lambda: planner_state() == 'canceled' and
                     state['cmds'] and not any(state['cmds'][-1][2]))
                # the next goal finds the planner idle (open loop: the helper thread that
                # builds the 1 kHz JointTrajectory of the cancelled plan has finished; a
                # lead-in's rest, planned meanwhile, is dropped)
                spin(1.0)
            rows.append({'mode': mode, 'waypoints': n, 'latency_s': float(np.median(times)),
                         'latency_max_s': float(np.max(times))})
            print(rows[-1], flush=True)
    finally:
        stop_processes([planner])
    return rows


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split('\n')[0])
    parser.add_argument('--part', choices=('all', 'holding', 'latency'), default='all',
                        help='holding or latency: only that part, side by side with --base, '
                        'merged into pipeline.json')
    parser.add_argument('--base', help='a checkout whose planner the holding part runs too, '
                        'alternating with this one (side by side)')
    parser.add_argument('--repeats', type=int, default=2,
                        help='runs per planner with --part holding or latency')
    args = parser.parse_args()
    with isolated_domain():
        from builtin_interfaces.msg import Time
        from diagnostic_msgs.msg import DiagnosticArray
        from nav_msgs.msg import Odometry, Path as PathMsg
        from rclpy.qos import QoSProfile, ReliabilityPolicy
        from rosgraph_msgs.msg import Clock
        from std_msgs.msg import Float64MultiArray

        from sphere_control.goal_node import make_path

        script = ScriptNode('bench_pipeline')
        node, spin = script.node, script.spin
        reliable = QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE)
        state = {'clock': 0.0, 'fake': False, 'cmds': [], 'odom': None, 'diag': {}}

        clock_pub = node.create_publisher(Clock, '/clock', 10)
        odom_pub = node.create_publisher(Odometry, 'odom', reliable)
        goal_pub = node.create_publisher(PathMsg, 'goal_path', QoSProfile(
            depth=1, reliability=ReliabilityPolicy.RELIABLE))
        fake_t = [0.0]

        def fake_tick() -> None:
            # the simulator's default rates: /clock at 100 Hz, odometry at 50 Hz
            if not state['fake']:
                return
            fake_t[0] += 0.01
            sec = int(fake_t[0])
            stamp = Time(sec=sec, nanosec=int((fake_t[0] - sec) * 1e9))
            clock_pub.publish(Clock(clock=stamp))
            if round(fake_t[0] * 100) % 2:
                return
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

        node.create_timer(0.01, fake_tick)
        node.create_subscription(Clock, '/clock', on_clock, QoSProfile(
            depth=10, reliability=ReliabilityPolicy.BEST_EFFORT))
        node.create_subscription(Float64MultiArray, 'rotor_speed_controller/commands', on_cmd,
                                 1000)
        node.create_subscription(Odometry, 'odom', lambda m: state.__setitem__('odom', m),
                                 reliable)
        node.create_subscription(DiagnosticArray, '/diagnostics', on_diag, 100)

        def planner_state() -> str:
            return state['diag'].get('/sphere_planner', ('', {}))[1].get('state', '')

        if args.part == 'holding':
            side = []
            for _ in range(args.repeats):
                for name, base in [('new', None)] + ([('base', args.base)] if args.base else []):
                    state['odom'] = None
                    state['diag'].clear()
                    row = hold_while_planning(start, spin, state, goal_pub, make_path,
                                              planner_state, base)
                    side.append({'planner': name, 'commit': _commit(base or str(ROOT)), **row})
                    print(side[-1], flush=True)
            script.close()
            path = ROOT / 'bench/results/pipeline.json'
            out = json.loads(path.read_text())
            mine = [r for r in side if r['planner'] == 'new']
            out['holding'] = {k: float(np.median([r[k] for r in mine])) for k in mine[0]
                              if k not in ('planner', 'commit')}
            out['holding_side_by_side'] = side
            path.write_text(json.dumps(out, indent=2) + '\n')
            return 0

        # 1. latency against path size: the first rotor command after the goal (an idle
        # planner sends none), open loop (which also builds the 1 kHz JointTrajectory, after
        # the first command) and closed loop
        state['fake'] = True
        if args.part == 'latency':
            side = []
            for mode in ('open_loop', 'closed_loop'):
                for _ in range(args.repeats):
                    for name, base in [('new', None)] + ([('base', args.base)]
                                                         if args.base else []):
                        for row in latency_runs(start, spin, state, goal_pub, make_path,
                                                planner_state, mode, LATENCY_SIZES[:-1], base):
                            side.append({'planner': name, 'commit': _commit(base or str(ROOT)),
                                         **row})
                            print(side[-1], flush=True)
            script.close()
            path = ROOT / 'bench/results/pipeline.json'
            out = json.loads(path.read_text())
            out['latency_side_by_side'] = side
            # the main table: this planner's medians of the runs; a size not run (100,000
            # poses) keeps its earlier figure, marked
            mine = {}
            for r in side:
                if r['planner'] == 'new':
                    mine.setdefault((r['mode'], r['waypoints']), []).append(r['latency_s'])
            kept = [dict(r, earlier=True) for r in out['latency']
                    if (r['mode'], r['waypoints']) not in mine]
            out['latency'] = [{'mode': m, 'waypoints': n, 'latency_s': float(np.median(v))}
                              for (m, n), v in mine.items()] + kept
            path.write_text(json.dumps(out, indent=2) + '\n')
            return 0
        latency = []
        for mode in ('open_loop', 'closed_loop'):
            latency += latency_runs(start, spin, state, goal_pub, make_path, planner_state,
                                    mode, LATENCY_SIZES)
        state['fake'] = False

        # 1b. a 100,000-pose goal planned while the planner holds the ball at a reached goal:
        # how far the ball moves meanwhile, and the planner's CPU idle and holding
        holding = hold_while_planning(start, spin, state, goal_pub, make_path, planner_state)
        print(holding, flush=True)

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
            spin(60, lambda: goal_pub.get_subscription_count() > 0 and state['odom'] is not None
                 and state['diag'].get('/sphere_planner', ('', {}))[1].get(
                     'odometry_received') == 'True')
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
        script.close()
    ok = [r['real_time_factor'] for r in runs
          if r['source'] == 'trajectory' and r['relative_error'] < 1e-6]
    out = {'benchmark': 'pipeline', 'latency': latency, 'holding': holding, 'runs': runs,
           'highest_rtf_meeting_1e-6': max(ok) if ok else None}
    (ROOT / 'bench/results').mkdir(exist_ok=True)
    (ROOT / 'bench/results/pipeline.json').write_text(json.dumps(out, indent=2) + '\n')
    return 0


def markdown(data: dict) -> str:
    """README tables of a pipeline.json."""
    lines = ['| goal poses | goal to first command, open loop [ms] | closed loop [ms] |',
             '|---:|---:|---:|']
    by = {(r['mode'], r['waypoints']): r['latency_s'] for r in data['latency']}
    earlier = {r['waypoints'] for r in data['latency'] if r.get('earlier')}
    for n in sorted({r['waypoints'] for r in data['latency']}):
        mark = ' (an earlier run)' if n in earlier else ''
        lines.append(f"| {n:,}{mark} | {1e3 * by[('open_loop', n)]:.0f} | "
                     f"{1e3 * by[('closed_loop', n)]:.0f} |")
    h = data['holding']
    lines += ['', f"Planner CPU: {h['planner_cpu_idle']:.3f} of a core idle, "
              f"{h['planner_cpu_holding']:.3f} while holding a reached goal at 100 Hz. "
              f"While a 100,000-pose goal was planned ({h['planning_100k_s']:.1f} s) the held "
              f"ball moved {1e3 * h['ball_moved_while_planning_m']:.4f} mm."]
    side = data.get('holding_side_by_side', [])
    if side:
        runs = {}
        for r in side:
            runs.setdefault(r['commit'], []).append(f"{r['planner_cpu_holding']:.3f}")
        lines += ['', 'Holding, side by side (runs alternating, the same simulator): ' + '; '.join(
            f"{c}: {', '.join(v)}" for c, v in runs.items()) + ' of a core.']
    side = data.get('latency_side_by_side', [])
    if side:
        commits = list(dict.fromkeys(r['commit'] for r in side))
        lines += ['', 'Goal to first command side by side (`--part latency --base`: the two '
                  'planners alternating, each run the median of 9 goals (3 at 10,000 poses); '
                  'the medians of the runs, their largest single goal in brackets) [ms]:', '',
                  '| goal poses | mode | ' + ' | '.join(commits) + ' |',
                  '|---:|---|' + '---:|' * len(commits)]
        for n in sorted({r['waypoints'] for r in side}):
            for mode in ('open_loop', 'closed_loop'):
                cells = []
                for c in commits:
                    sel = [r for r in side if r['commit'] == c and r['waypoints'] == n
                           and r['mode'] == mode]
                    # (a run whose planner missed the fake odometry at its start has NaN)
                    sel = [r for r in sel if np.isfinite(r['latency_s'])]
                    worst = max((r.get('latency_max_s', r['latency_s']) for r in sel),
                                default=0.0)
                    cells.append(f"{1e3 * np.median([r['latency_s'] for r in sel]):.0f} "
                                 f'({1e3 * worst:.0f})' if sel else '')
                lines.append(f"| {n:,} | {mode.replace('_', ' ')} | " + ' | '.join(cells) + ' |')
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
