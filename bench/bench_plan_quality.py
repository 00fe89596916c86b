"""Full-pose planning: what a required final orientation costs, next to the earlier planner.

Four path families (a straight 1.5 m, an S with two corners, a smooth wave of 60 waypoints, the
figure eight of bench_plan) x 100 seeded random required orientations (uniform on SO(3)), for
the default robot with the closed loop's 20 % reserve (the limits a closed-loop plan is made
for). For each: the duration with the orientation over the free plan's duration, and the
planning time. ``new``: the default planner (a spin spread along the roll, the time-optimal
speed law); ``earlier``: the planner before it (orientation_method wound, profile cycloidal:
a wound great-circle ball curve with spins in place, one fixed-shape profile scaled to the
worst point), run in the same process. Also: the free figure eight's duration with each speed
law, and the planning time of a 1,000-pose goal with a required orientation.

Planning time per goal: each goal is planned REPEATS times and the shortest is kept (what the
planner costs; the machine's own hiccups, a garbage collection or another process, show in the
longest single run, reported too). End consistency: every plan, sampled at 1 kHz (the rate of
the planner's timed plans) and executed by the simulator's adaptive integrator (compiled
Dormand-Prince 5(4), rtol 1e-12, driven only by the sampled rotor speeds and their rates, cubic
Hermite between samples), ends within how much of the path length of the plan's own final
pose (the larger of the position error and R times the orientation error). Writes
bench/results/plan_quality.json.
"""

from __future__ import annotations

import json
from pathlib import Path
import platform
import sys
import time

import numpy as np

from sphere_common.rotations import angle_between
from sphere_control.plan_io import PLAN_COLUMNS, table_columns
from sphere_control.planning import plan_waypoints, PlanOptions
from sphere_harness.robots import load_robot
from sphere_sim.cli.simulate import run_plan
from sphere_sim.dynamics import Floor

ROOT = Path(__file__).resolve().parent.parent
ORIENTATIONS = 100
RESERVE = 0.2
REPEATS = 3
#: the sample step of the consistency check [s] (the planner's trajectory_rate, 1 kHz)
SAMPLE_STEP = 1e-3
#: issue 12's target for the end consistency (fraction of the path length)
CONSISTENCY_TARGET = 1e-8


def end_consistency(plan) -> float:
    """Return how far the simulated end is from the plan's own final pose, over its length."""
    tab = plan.sample(plan.times(SAMPLE_STEP))
    cols = table_columns(tab)
    names = [c for c in PLAN_COLUMNS if c != 'phase']
    run = run_plan({k: cols[:, i] for i, k in enumerate(names)}, plan.robot, plan.robot,
                   Floor(), 'speed', 1e-12)
    q = run.y[-1, 2:6] / np.linalg.norm(run.y[-1, 2:6])
    pos = float(np.linalg.norm(run.y[-1, 0:2] - tab.position[-1]))
    ang = angle_between(q, tab.quat[-1]) * plan.robot.radius
    return max(pos, ang) / plan.path_length


def timed_plan(pts, robot, q, options):
    """Return (plan, shortest and longest planning time of REPEATS runs)."""
    times = []
    for _ in range(REPEATS):
        t0 = time.perf_counter()
        plan = plan_waypoints(pts, robot, qf=q, options=options)
        times.append(time.perf_counter() - t0)
    return plan, min(times), max(times)


def families() -> dict[str, np.ndarray]:
    x = np.linspace(0.0, 1.5, 60)
    u = np.linspace(0, 2 * np.pi, 200)
    return {
        'straight': np.array([[0.0, 0.0], [1.5, 0.0]]),
        'S with corners': np.array([[0.0, 0.0], [0.5, 0.4], [1.0, -0.4], [1.5, 0.0]]),
        'smooth wave': np.stack([x, 0.2 * np.sin(2 * np.pi * x / 1.5)], 1),
        'figure eight': np.stack([0.5 * np.sin(u), 0.25 * np.sin(2 * u)], 1),
    }


PLANNERS = {'new': PlanOptions(),
            'earlier': PlanOptions(orientation_method='wound', profile='cycloidal')}


def main() -> int:
    base = load_robot('sphere')
    robot = base.replace(rotor_speed_limit=base.rotor_speed_limit * (1 - RESERVE),
                         voltage_limit=base.voltage_limit * (1 - RESERVE))
    rng = np.random.default_rng(12)
    quats = rng.normal(size=(ORIENTATIONS, 4))
    quats /= np.linalg.norm(quats, axis=1, keepdims=True)
    rows = []
    for name, pts in families().items():
        for planner, options in PLANNERS.items():
            free = plan_waypoints(pts, robot, options=options)
            ratios, times, longest, notes = [], [], [], 0
            consistency = [end_consistency(free)]
            for q in quats:
                plan, best, worst = timed_plan(pts, robot, q, options)
                times.append(best)
                longest.append(worst)
                ratios.append(plan.duration / free.duration)
                notes += bool(plan.notes)
                consistency.append(end_consistency(plan))
            row = {'family': name, 'planner': planner, 'length_m': free.path_length,
                   'free_s': free.duration, 'ratio_median': float(np.median(ratios)),
                   'ratio_p90': float(np.percentile(ratios, 90)),
                   'ratio_max': float(np.max(ratios)),
                   'plan_s_median': float(np.median(times)), 'plan_s_max': float(np.max(times)),
                   'plan_s_longest_single': float(np.max(longest)),
                   'consistency_median': float(np.median(consistency)),
                   'consistency_max': float(np.max(consistency)),
                   'fallbacks': notes}
            rows.append(row)
            print(row, flush=True)
    u = np.linspace(0, 2 * np.pi, 1000)
    big = np.stack([0.5 * np.sin(u), 0.25 * np.sin(2 * u)], 1)
    big_plan, big_s, _ = timed_plan(big, robot, quats[0], PlanOptions())
    eight = families()['figure eight']
    speed = {law: plan_waypoints(eight, robot, options=PlanOptions(profile=law)).duration
             for law in ('topp', 'cycloidal')}
    new = [r for r in rows if r['planner'] == 'new']
    targets = {
        'ratio_median_le_1.3': all(r['ratio_median'] <= 1.3 for r in new),
        'ratio_max_le_2.0': all(r['ratio_max'] <= 2.0 for r in new),
        'eight_free_le_10s': speed['topp'] <= 10.0,
        'planning_le_0.5s': all(r['plan_s_max'] <= 0.5 for r in new) and big_s <= 0.5,
        'consistency_le_1e-8': all(r['consistency_max'] <= CONSISTENCY_TARGET for r in new)
        and end_consistency(big_plan) <= CONSISTENCY_TARGET}
    out = {'benchmark': 'plan_quality', 'orientations': ORIENTATIONS, 'reserve': RESERVE,
           'repeats': REPEATS, 'sample_step': SAMPLE_STEP, 'rows': rows,
           'plan_1000_required_s': big_s, 'eight_free_s': speed, 'targets': targets,
           'machine': platform.processor() or platform.machine()}
    (ROOT / 'bench' / 'results').mkdir(exist_ok=True)
    (ROOT / 'bench' / 'results' / 'plan_quality.json').write_text(json.dumps(out, indent=2))
    print(markdown(out))
    return 0


def markdown(data: dict) -> str:
    lines = ['| path | length | planner | free plan | required / free: median | p90 | worst | '
             'planning median / max [s] | end consistency: median / worst | fallbacks |',
             '|---|---|---|---|---|---|---|---|---|---|']
    for r in data['rows']:
        lines.append(f"| {r['family']} | {r['length_m']:.2f} m | {r['planner']} | "
                     f"{r['free_s']:.2f} s | {r['ratio_median']:.2f} | {r['ratio_p90']:.2f} | "
                     f"{r['ratio_max']:.2f} | {r['plan_s_median']:.2f} / "
                     f"{r['plan_s_max']:.2f} | {r['consistency_median']:.1e} / "
                     f"{r['consistency_max']:.1e} | {r['fallbacks']} |")
    e = data['eight_free_s']
    longest = max(r['plan_s_longest_single'] for r in data['rows'] if r['planner'] == 'new')
    met = ', '.join(k for k, v in data['targets'].items() if v) or 'none'
    missed = ', '.join(k for k, v in data['targets'].items() if not v) or 'none'
    lines += ['', f"{data['orientations']} random required orientations per path, default robot "
              f"planned with {data['reserve']:.0%} of its limits in reserve (as in closed loop). "
              f"Free figure eight: {e['topp']:.2f} s with the time-optimal law, "
              f"{e['cycloidal']:.2f} s with the fixed shape. Planning a 1,000-pose figure "
              f"eight with a required orientation: {data['plan_1000_required_s']:.2f} s. "
              f"Planning times are the shortest of {data['repeats']} runs per goal; the longest "
              f'single run of the new planner was {longest:.2f} s. End consistency: the plan '
              f"sampled every {data['sample_step'] * 1e3:.0f} ms, executed by the simulator's "
              'adaptive integrator, against its own final pose, over the path length (free '
              f'plan included). Targets met: {met}; missed: {missed}.']
    return '\n'.join(lines)


if __name__ == '__main__':
    sys.exit(main())
