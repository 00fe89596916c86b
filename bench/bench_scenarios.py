"""Generated scenarios (issue 24): the full pose on robots nobody measured, pure and over ROS.

Forty scenarios of :mod:`sphere_harness.scenarios` (seed SEED, never used while the planner was
developed): random robots around the config (inertia +-10 % per axis, mass +-10 %, rotor axes
up to 5 degrees off), rotors behind a 0-50 ms servo and a 0-20 ms bus, odometry and joint
states 0-30 ms late with jitter, rolling and spin resistance, odometry noise, one push, paths
of 0.5-2 m with and without corners, required orientations uniform on SO(3).

Parts (``--part``), each run for the planner of this checkout (``new``) and, side by side in
the same invocation, for the planner of another checkout (``--base DIR``, its sphere_control and
sphere_common put first on the planner's PYTHONPATH; the simulator, the harness and the judge
are this checkout's):

- ``pure``: :func:`sphere_harness.scenario_run.run_scenario` (the planner's goal executor on a
  fake clock, no ROS);
- ``ros``: separate processes as the README starts them (``sphere_sim`` with the scenario's
  parameters, ``sphere_planner`` with config/sphere.yaml and sim time), the goal sent through
  the planner's ``follow_path`` action by :class:`sphere_control.client.SphereCommander`, the
  simulator's ``ground_truth`` judging; ``--busy`` adds a busy loop on every core.

A case passes when it succeeded within 1 mm and 0.5 degree and the ball then moved less than
0.05 mm and 0.01 degree over 2 s. Writes bench/results/scenarios.json (parts merged).
"""

from __future__ import annotations

import argparse
import json
import math
import os
from pathlib import Path
import platform
import re
import signal
import subprocess
import sys
import tempfile
import time

import numpy as np
import yaml

from sphere_harness.processes import planner_env

ROOT = Path(__file__).resolve().parent.parent
BIN = Path(sys.executable).parent
OUT = ROOT / 'bench' / 'results' / 'scenarios.json'
SEED, COUNT = 7, 40
#: Sim time at which the goal is sent [s] (the push is scheduled from it).
GOAL_AT = 2.0
#: Longest sim time a goal may take, and the wall-clock guard of one ROS case [s].
GOAL_LIMIT, WALL_LIMIT = 240.0, 900.0
RTF = 1.0


def _pure_one(args: tuple[int, int]) -> dict:
    from sphere_harness.robots import load_robot
    from sphere_harness.scenario_run import run_scenario
    from sphere_harness.scenarios import generate
    seed, index = args
    nominal = load_robot('sphere')
    t0 = time.perf_counter()
    row = run_scenario(generate(nominal, seed, index), nominal).row()
    row['wall_s'] = time.perf_counter() - t0
    return row


def run_pure(seed: int, count: int, base: str | None) -> list[dict]:
    """Run the pure harness in two worker processes (the planner modules of ``base``)."""
    code = ('import json, sys; sys.path.insert(0, %r); import bench_scenarios as b; '
            'print(json.dumps([b._pure_one((%d, k)) for k in range(%d, %d)]))')
    rows: list[dict] = []
    halves = [(0, count // 2), (count // 2, count)]
    procs = [subprocess.Popen([sys.executable, '-c', code % (str(ROOT / 'bench'), seed, a, b)],
                              cwd=ROOT, env=planner_env(base), stdout=subprocess.PIPE,
                              text=True) for a, b in halves]
    for p in procs:
        out, _ = p.communicate()
        if p.returncode != 0:
            raise RuntimeError('a pure worker failed')
        rows += json.loads(out.strip().splitlines()[-1])
    return sorted(rows, key=lambda r: r['index'])


# -- over ROS ------------------------------------------------------------------------------
def _angle(q1, q2) -> float:
    d = abs(float(np.dot(q1, q2)))
    return 2.0 * math.acos(min(1.0, d))


def _pose(msg) -> tuple[float, np.ndarray, np.ndarray]:
    p, o = msg.pose.pose.position, msg.pose.pose.orientation
    t = msg.header.stamp.sec + 1e-9 * msg.header.stamp.nanosec
    return t, np.array([p.x, p.y]), np.array([o.w, o.x, o.y, o.z])


def run_ros_case(scenario, base: str | None, log_dir: Path) -> dict:
    """One scenario over ROS: separate sim and planner processes, the action, ground truth."""
    from diagnostic_msgs.msg import DiagnosticArray
    from nav_msgs.msg import Odometry
    from rclpy.qos import QoSProfile, ReliabilityPolicy
    from sphere_control.client import SphereCommander, TaskResult
    from sphere_harness.processes import ScriptNode
    params = scenario.sim_parameters(GOAL_AT)
    params['real_time_factor'] = RTF
    # the push is set once the goal is sent (start-up on a busy machine may take longer than
    # GOAL_AT of sim time), relative to the goal as the scenario says; set after the goal, so
    # that a slow parameter service cannot push the ball before the goal arrives
    push = params.pop('pushes')[1:]
    with tempfile.NamedTemporaryFile('w', suffix='.yaml', delete=False) as f:
        yaml.safe_dump({'/**': {'ros__parameters': params}}, f)
        sim_yaml = f.name
    config = str(ROOT / 'config' / 'sphere.yaml')
    tag = f'{"base" if base else "new"}_{scenario.index}'
    sim_log = open(log_dir / f'sim_{tag}.log', 'w')
    plan_log = open(log_dir / f'planner_{tag}.log', 'w')
    procs = [subprocess.Popen([str(BIN / 'sphere_sim'), '--ros-args', '--params-file', config,
                               '--params-file', sim_yaml], cwd=ROOT, stdout=sim_log,
                              stderr=subprocess.STDOUT),
             subprocess.Popen([str(BIN / 'sphere_planner'), '--ros-args', '--params-file',
                               config, '-p', 'use_sim_time:=true'], cwd=ROOT,
                              env=planner_env(base), stdout=plan_log,
                              stderr=subprocess.STDOUT)]
    script = ScriptNode('scenario_driver')
    truth: list = []
    script.node.create_subscription(Odometry, 'ground_truth', lambda m: truth.append(_pose(m)),
                                    QoSProfile(depth=100,
                                               reliability=ReliabilityPolicy.RELIABLE))
    ready_flags: dict[str, bool] = {}

    def on_diagnostics(msg) -> None:
        for st in msg.status:
            if st.name.endswith('sphere_planner'):
                values = {kv.key: kv.value for kv in st.values}
                ready_flags['odometry'] = values.get('odometry_received') == 'True'
    script.node.create_subscription(DiagnosticArray, '/diagnostics', on_diagnostics, 50)
    commander = SphereCommander(node=script.node, executor=script.executor)
    start = time.monotonic()
    row = {'seed': scenario.seed, 'index': scenario.index}
    try:
        # (as run_goal in the tests: the action server, sim time past GOAL_AT, and the
        # planner has heard the odometry)
        ready = commander.wait_until_ready(120.0) and commander.spin_until(
            lambda: bool(truth) and truth[-1][0] >= GOAL_AT and ready_flags.get('odometry'),
            120.0)
        if not ready:
            raise RuntimeError('the nodes did not start')
        q = np.array(scenario.orientation)
        t_sent = truth[-1][0]
        commander.follow_path([list(p) for p in scenario.path], orientation=tuple(q),
                              orientation_required=True)
        # (and only once the planner has accepted it: a loaded machine delays its arrival)
        commander.spin_until(lambda: commander.handle is not None, 60.0)
        from rclpy.parameter import Parameter
        from rclpy.parameter_client import AsyncParameterClient
        params_client = AsyncParameterClient(script.node, 'sphere_sim')
        if not commander.spin_until(params_client.services_are_ready, 60.0):
            raise RuntimeError("the simulator's parameter service is not there")
        pushed = params_client.set_parameters([Parameter(
            'pushes', value=[float(t_sent + scenario.push_after), *map(float, push)])])
        if not commander.spin_until(pushed.done, 60.0) \
                or not pushed.result().results[0].successful:
            raise RuntimeError('the push could not be set')
        done = commander.spin_until(
            lambda: commander.is_task_complete()
            or truth[-1][0] - t_sent > GOAL_LIMIT, WALL_LIMIT)
        result = commander.get_result() if done and commander.is_task_complete() \
            else TaskResult.UNKNOWN
        message = commander.result.message if commander.result is not None else 'timeout'
        t_end = truth[-1][0]
        commander.spin_until(lambda: truth[-1][0] >= t_end + 2.0, 120.0)
        after = [s for s in truth if s[0] >= t_end]
        goal = np.array(scenario.path[-1])
        final = after[-1]
        row.update(state={TaskResult.SUCCEEDED: 'succeeded', TaskResult.FAILED: 'aborted',
                          TaskResult.CANCELED: 'canceled'}.get(result, 'timeout'),
                   message=message,
                   position_error=float(np.linalg.norm(final[1] - goal)),
                   orientation_error_deg=math.degrees(_angle(final[2], q)),
                   time_to_end=t_end - t_sent,
                   settle_motion=float(max(np.linalg.norm(s[1] - after[0][1]) for s in after)),
                   settle_rotation_deg=math.degrees(max(_angle(s[2], after[0][2])
                                                        for s in after)))
        loops = re.search(r'after (\d+) (corrections|corrective loops)', message)
        row['corrections'] = int(loops.group(1)) if loops else 0
    except Exception as exc:  # noqa: B902 - a case that cannot run is recorded, not fatal
        row.update(state='error', message=str(exc), position_error=math.nan,
                   orientation_error_deg=math.nan, time_to_end=math.nan, settle_motion=math.nan,
                   settle_rotation_deg=math.nan, corrections=0)
    finally:
        commander.destroy()
        script.close()
        for p in procs:
            p.send_signal(signal.SIGINT)
        for p in procs:
            try:
                p.wait(timeout=30)
            except subprocess.TimeoutExpired:
                p.kill()
        sim_log.close()
        plan_log.close()
        os.unlink(sim_yaml)
    from sphere_harness.scenario_run import settled
    row['settled'] = settled(row['settle_motion'], row['settle_rotation_deg'])
    row['passed'] = (row['state'] == 'succeeded' and row['position_error'] <= 1e-3
                     and row['orientation_error_deg'] <= 0.5 and row['settled'])
    row['wall_s'] = time.monotonic() - start
    return row


def summary(rows: list[dict]) -> dict:
    def pct(values, q):
        values = [v for v in values if not math.isnan(v)]
        return float(np.percentile(values, q)) if values else math.nan
    done = [r['time_to_end'] for r in rows if r['passed']]
    return {'scenarios': len(rows), 'passed': sum(r['passed'] for r in rows),
            'succeeded': sum(r['state'] == 'succeeded' for r in rows),
            'succeeded_unsettled': sum(r['state'] == 'succeeded' and not r['settled']
                                       for r in rows),
            'position_error_median_mm': 1e3 * pct([r['position_error'] for r in rows], 50),
            'position_error_p95_mm': 1e3 * pct([r['position_error'] for r in rows], 95),
            'orientation_error_median_deg': pct([r['orientation_error_deg'] for r in rows], 50),
            'orientation_error_p95_deg': pct([r['orientation_error_deg'] for r in rows], 95),
            'time_to_success_median_s': pct(done, 50),
            'time_to_success_p95_s': pct(done, 95),
            'corrections_median': pct([r['corrections'] for r in rows], 50),
            'corrections_max': max((r['corrections'] for r in rows), default=0)}


LABELS = {'pure': 'pure harness', 'ros': 'over ROS, quiet', 'ros_busy': 'over ROS, busy loop '
          'on every core'}


def markdown(data: dict) -> str:
    """Return the table of the runs present (docs/benchmarks.md)."""
    lines = ['| run | planner | passed | succeeded, not settled | position median / p95 [mm] '
             '| orientation median / p95 [deg] | time to success median / p95 [s] '
             '| corrections median / max |', '|---|---|---|---|---|---|---|---|']
    for key, label in LABELS.items():
        part = data.get(key, {})
        for name in ('base', 'new'):
            if name not in part:
                continue
            s = part[name]['summary']
            who = 'before (corrective loops)' if name == 'base' else 'this checkout'
            lines.append(
                f'| {label} | {who} | {s["passed"]} / {s["scenarios"]} | '
                f'{s["succeeded_unsettled"]} | {s["position_error_median_mm"]:.2f} / '
                f'{s["position_error_p95_mm"]:.2f} | {s["orientation_error_median_deg"]:.2f} / '
                f'{s["orientation_error_p95_deg"]:.2f} | {s["time_to_success_median_s"]:.1f} / '
                f'{s["time_to_success_p95_s"]:.1f} | {s["corrections_median"]:.0f} / '
                f'{s["corrections_max"]} |')
    seed = next((p['seed'] for p in data.values() if isinstance(p, dict) and 'seed' in p), SEED)
    lines.append('')
    lines.append(f'Seed {seed}, the first N scenarios of sphere_harness.scenarios (N after '
                 f'the slash); over ROS at real_time_factor {RTF:g}; passed: succeeded within '
                 '1 mm and 0.5 degree (ground truth) and then still (under 0.05 mm and 0.01 '
                 'degree over 2 s).')
    return '\n'.join(lines)


def busy_loops() -> list[subprocess.Popen]:
    return [subprocess.Popen([sys.executable, '-c', 'while True: pass'])
            for _ in range(os.cpu_count() or 1)]


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split('\n')[0])
    parser.add_argument('--part', choices=('pure', 'ros', 'all'), default='all',
                        help='all (make bench): pure, then over ROS quiet and busy')
    parser.add_argument('--busy', action='store_true', help='a busy loop on every core')
    parser.add_argument('--base', help='checkout of the planner to compare with')
    parser.add_argument('--count', type=int, default=COUNT)
    parser.add_argument('--seed', type=int, default=SEED)
    parser.add_argument('--which', choices=('new', 'base', 'both'), default='both')
    args = parser.parse_args(argv)
    if args.part == 'all':
        rest = [a for a in (argv if argv is not None else sys.argv[1:])
                if not a.startswith('--part')]
        return max(main(['--part', 'pure', *rest]), main(['--part', 'ros', *rest]),
                   main(['--part', 'ros', '--busy', *rest]))
    from sphere_harness.robots import load_robot
    from sphere_harness.scenarios import generate
    results = json.loads(OUT.read_text()) if OUT.exists() else {}
    key = args.part + ('_busy' if args.busy else '')
    part = results.setdefault(key, {})
    planners = [('new', None)] + ([('base', args.base)] if args.base else [])
    planners = [p for p in planners if args.which in ('both', p[0])]
    loops = busy_loops() if args.busy else []
    try:
        for name, base in planners:
            t0 = time.perf_counter()
            if args.part == 'pure':
                rows = run_pure(args.seed, args.count, base)
            else:
                from sphere_harness.processes import isolated_domain
                nominal = load_robot('sphere')
                log_dir = ROOT / 'bench' / 'results' / 'scenario_logs'
                log_dir.mkdir(parents=True, exist_ok=True)
                rows = []
                with isolated_domain():
                    for k in range(args.count):
                        rows.append(run_ros_case(generate(nominal, args.seed, k), base,
                                                 log_dir))
                        r = rows[-1]
                        print(f'{name} {k:3d} {r["state"]:10s} {1e3 * r["position_error"]:7.3f} '
                              f'mm {r["orientation_error_deg"]:6.2f} deg '
                              f'{r["corrections"]} corr  {r["message"][:100]}', flush=True)
            part[name] = {'summary': summary(rows), 'cases': rows,
                          'wall_s': time.perf_counter() - t0,
                          'planner': base or 'this checkout'}
            print(name, json.dumps(part[name]['summary'], indent=1), flush=True)
    finally:
        for p in loops:
            p.kill()
    part['seed'], part['busy'] = args.seed, args.busy
    part['machine'] = {'cpus': os.cpu_count(), 'python': platform.python_version()}
    OUT.parent.mkdir(parents=True, exist_ok=True)
    OUT.write_text(json.dumps(results, indent=1, default=float) + '\n')
    return 0


if __name__ == '__main__':
    sys.exit(main())
