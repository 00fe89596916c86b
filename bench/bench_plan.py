"""Planning time against path size and against the output's sample count.

A figure eight 1 m across (3.05 m long) given by N waypoints, N = 10 ... 100,000, planned for
the default robot (config/sphere.yaml: no-spin ball curve, the time-optimal speed law, about
6.6 s; 17 s with the fixed-shape law) and sampled at 100 Hz; then N = 1,000 sampled at 10 Hz
... 10 kHz. Each figure is the median of several runs. Writes bench/results/plan.json.
"""

from __future__ import annotations

import json
from pathlib import Path
import platform
import sys

import numpy as np

from sphere_control.planning import plan_waypoints
from sphere_harness.processes import timed
from sphere_harness.robots import load_robot

ROOT = Path(__file__).resolve().parent.parent


def figure_eight(n: int) -> np.ndarray:
    u = np.linspace(0, 2 * np.pi, n)
    return np.stack([0.5 * np.sin(u), 0.25 * np.sin(2 * u)], 1)


def main() -> int:
    robot = load_robot('sphere')
    rows = []
    for n in (10, 100, 1000, 10000, 100000):
        pts = figure_eight(n)
        repeats = 7 if n <= 10000 else 3
        t_plan, plan = timed(lambda: plan_waypoints(pts, robot), repeats)
        t_sample, table = timed(lambda: plan.sample(plan.times(0.01)), repeats)
        rows.append({'waypoints': n, 'phases': len(plan.phases), 'samples': int(table.t.size),
                     'duration_s': plan.duration, 'plan_s': t_plan, 'sample_s': t_sample,
                     'total_s': t_plan + t_sample})
        print(rows[-1], flush=True)
    plan = plan_waypoints(figure_eight(1000), robot)
    sampling = []
    for dt in (0.1, 0.01, 0.001, 0.0001):
        t_sample, table = timed(lambda: plan.sample(plan.times(dt)), 5)
        sampling.append({'dt_s': dt, 'samples': int(table.t.size), 'sample_s': t_sample,
                         'per_sample_us': 1e6 * t_sample / table.t.size})
        print(sampling[-1], flush=True)
    out = {'benchmark': 'plan', 'machine': platform.processor() or platform.machine(),
           'python': platform.python_version(), 'path_size': rows, 'sample_count': sampling}
    (ROOT / 'bench/results').mkdir(exist_ok=True)
    (ROOT / 'bench/results/plan.json').write_text(json.dumps(out, indent=2) + '\n')
    return 0


def markdown(data: dict) -> str:
    """README table of a plan.json."""
    lines = ['| waypoints | phases | plan duration [s] | samples (100 Hz) | plan [ms] | '
             'sample [ms] | total [ms] |', '|---:|---:|---:|---:|---:|---:|---:|']
    for r in data['path_size']:
        lines.append(f"| {r['waypoints']:,} | {r['phases']} | {r['duration_s']:.2f} | "
                     f"{r['samples']:,} | {1e3 * r['plan_s']:.1f} | {1e3 * r['sample_s']:.1f} | "
                     f"{1e3 * r['total_s']:.1f} |")
    lines += ['', '| sample step [s] | samples | sampling [ms] | per sample [us] |',
              '|---:|---:|---:|---:|']
    for r in data['sample_count']:
        lines.append(f"| {r['dt_s']:g} | {r['samples']:,} | {1e3 * r['sample_s']:.1f} | "
                     f"{r['per_sample_us']:.1f} |")
    return '\n'.join(lines)


if __name__ == '__main__':
    sys.exit(main())
