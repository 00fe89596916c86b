"""Robustness table: open loop against closed loop on the five scenarios of issue 7.

Both modes run side by side in one process through the planner node's own execution logic
(sphere_control.execution), judged by the simulator (sphere_sim.realtime, RK4 at 1 kHz, ideal
speed streaming at 100 Hz); see sphere_harness/closed_loop.py for the scenarios, the path (an S,
1.58 m, with its final orientation required) and the noise levels. Writes
bench/results/closed_loop.json.
"""

from __future__ import annotations

from dataclasses import asdict
import json
from pathlib import Path
import platform
import sys
import time

import numpy as np

from sphere_harness.closed_loop import NOISE, run, SCENARIOS

ROOT = Path(__file__).resolve().parent.parent

LABELS = {'ideal': '1. ideal model', 'model': '2. inertia and mass +10 %, axes 2 deg off',
          'resistance': '3. rolling resistance 0.02 N m s, spin 0.002 N m s',
          'push': '4. push mid-path (20 % of the speed)', 'noise': '5. odometry noise, with 2-4'}


def main() -> int:
    rows = []
    for scenario in SCENARIOS:
        for mode in ('open_loop', 'closed_loop'):
            t0 = time.perf_counter()
            out = asdict(run(scenario, mode))
            out['wall_s'] = time.perf_counter() - t0
            rows.append(out)
            print(out, flush=True)
    closed = [r for r in rows if r['mode'] == 'closed_loop']
    data = {'benchmark': 'closed_loop', 'machine': platform.processor() or platform.machine(),
            'python': platform.python_version(), 'noise': NOISE, 'rows': rows,
            'targets_met': all(r['final_position_error'] < 0.01 and
                               r['final_orientation_error'] < np.radians(2.0) for r in closed)}
    out = ROOT / 'bench/results/closed_loop.json'
    out.write_text(json.dumps(data, indent=2) + '\n')
    print(markdown(data))
    return 0


def markdown(data: dict) -> str:
    lines = ['| scenario | mode | final position error [mm] | final orientation error [deg] '
             '| max cross-track [mm] | peak rotor speed [rad/s] | saturated commands |',
             '|---|---|---:|---:|---:|---:|---:|']
    for r in data['rows']:
        mode = 'closed loop' if r['mode'] == 'closed_loop' else 'open loop'
        lines.append(f"| {LABELS[r['scenario']]} | {mode} | "
                     f"{r['final_position_error'] * 1000:.2f} | "
                     f"{np.degrees(r['final_orientation_error']):.2f} | "
                     f"{r['max_cross_track'] * 1000:.2f} | {r['peak_rotor_speed']:.0f} | "
                     f"{r['saturated_ticks']} |")
    n = data['noise']
    lines += ['', f"Noise: position {n['position'] * 1000:.0f} mm, orientation "
              f"{np.degrees(n['angle']):.1f} deg, angular velocity {n['twist']} rad/s, rotor "
              f"speeds {n['rotor']} rad/s (std, seed 7). Closed-loop targets (1 cm, 2 deg) "
              f"{'met in every scenario' if data['targets_met'] else 'NOT met everywhere'}."]
    return '\n'.join(lines)


if __name__ == '__main__':
    sys.exit(main())
