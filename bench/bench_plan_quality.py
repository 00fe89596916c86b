"""Full-pose planning: what a required final orientation costs, next to the earlier planner.

Four path families (a straight 1.5 m, an S with two corners, a smooth wave of 60 waypoints, the
figure eight of bench_plan) x 100 seeded random required orientations (uniform on SO(3)), for
the default robot with the closed loop's 20 % reserve (the limits a closed-loop plan is made
for). For each: the duration with the orientation over the free plan's duration, and the
planning time. ``new``: the default planner (a spin spread along the roll, the time-optimal
speed law); ``earlier``: the planner before it (orientation_method wound, profile cycloidal:
a wound great-circle ball curve with spins in place, one fixed-shape profile scaled to the
worst point), run in the same process. Also: the free figure eight's duration with each speed
law, and the planning time of a 1,000-pose goal with a required orientation. Writes
bench/results/plan_quality.json.
"""

from __future__ import annotations

import json
from pathlib import Path
import platform
import sys
import time

import numpy as np

from sphere_control.planning import plan_waypoints, PlanOptions
from sphere_harness.robots import load_robot

ROOT = Path(__file__).resolve().parent.parent
ORIENTATIONS = 100
RESERVE = 0.2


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
            ratios, times, notes = [], [], 0
            for q in quats:
                t0 = time.perf_counter()
                plan = plan_waypoints(pts, robot, qf=q, options=options)
                times.append(time.perf_counter() - t0)
                ratios.append(plan.duration / free.duration)
                notes += bool(plan.notes)
            row = {'family': name, 'planner': planner, 'length_m': free.path_length,
                   'free_s': free.duration, 'ratio_median': float(np.median(ratios)),
                   'ratio_p90': float(np.percentile(ratios, 90)),
                   'ratio_max': float(np.max(ratios)),
                   'plan_s_median': float(np.median(times)), 'plan_s_max': float(np.max(times)),
                   'fallbacks': notes}
            rows.append(row)
            print(row, flush=True)
    u = np.linspace(0, 2 * np.pi, 1000)
    big = np.stack([0.5 * np.sin(u), 0.25 * np.sin(2 * u)], 1)
    t0 = time.perf_counter()
    plan_waypoints(big, robot, qf=quats[0])
    big_s = time.perf_counter() - t0
    eight = families()['figure eight']
    speed = {law: plan_waypoints(eight, robot, options=PlanOptions(profile=law)).duration
             for law in ('topp', 'cycloidal')}
    out = {'benchmark': 'plan_quality', 'orientations': ORIENTATIONS, 'reserve': RESERVE,
           'rows': rows, 'plan_1000_required_s': big_s, 'eight_free_s': speed,
           'machine': platform.processor() or platform.machine()}
    (ROOT / 'bench' / 'results').mkdir(exist_ok=True)
    (ROOT / 'bench' / 'results' / 'plan_quality.json').write_text(json.dumps(out, indent=2))
    print(markdown(out))
    return 0


def markdown(data: dict) -> str:
    lines = ['| path | length | planner | free plan | required / free: median | p90 | worst | '
             'planning median / max | fallbacks |', '|---|---|---|---|---|---|---|---|---|']
    for r in data['rows']:
        lines.append(f"| {r['family']} | {r['length_m']:.2f} m | {r['planner']} | "
                     f"{r['free_s']:.2f} s | {r['ratio_median']:.2f} | {r['ratio_p90']:.2f} | "
                     f"{r['ratio_max']:.2f} | {r['plan_s_median']:.2f} / "
                     f"{r['plan_s_max']:.2f} s | {r['fallbacks']} |")
    e = data['eight_free_s']
    lines += ['', f"{data['orientations']} random required orientations per path, default robot "
              f"planned with {data['reserve']:.0%} of its limits in reserve (as in closed loop). "
              f"Free figure eight: {e['topp']:.2f} s with the time-optimal law, "
              f"{e['cycloidal']:.2f} s with the fixed shape. Planning a 1,000-pose figure "
              f"eight with a required orientation: {data['plan_1000_required_s']:.2f} s."]
    return '\n'.join(lines)


if __name__ == '__main__':
    sys.exit(main())
