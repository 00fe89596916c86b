"""Robustness table: open loop against closed loop, with required orientations nobody picked.

Both modes run side by side in one process through the planner node's own execution logic
(sphere_control.execution, with the corrective loops of sphere_control.correction), judged by
the simulator (sphere_sim.realtime, RK4 at 1 kHz, commands at 100 Hz); see
sphere_harness/closed_loop.py for the scenarios, the path (an S, 1.58 m) and the noise levels.
Each scenario runs with ORIENTATIONS seeded random required final orientations (uniform on
SO(3)); the table gives the worst. Three more rotor models (ideal robot otherwise): a
first-order servo of 20 and of 50 ms, and rotors driven by the commanded motor voltages; the
servos twice, once unknown to the planner and once with its time constant given to it
(parameter feedback.rotor_time_constant). Writes bench/results/closed_loop.json.
"""

from __future__ import annotations

from dataclasses import asdict
import json
from pathlib import Path
import platform
import sys
import time

import numpy as np

from sphere_harness.closed_loop import NOISE, PUBLISH_RATE, run, SCENARIOS

ROOT = Path(__file__).resolve().parent.parent

LABELS = {'ideal': '1. ideal model', 'model': '2. inertia and mass +10 %, axes 2 deg off',
          'resistance': '3. rolling resistance 0.02 N m s, spin 0.002 N m s',
          'push': '4. push mid-path (20 % of the speed)', 'noise': '5. odometry noise, with 2-4',
          'servo20': '6. rotors: first-order servo, 20 ms',
          'servo50': '7. rotors: first-order servo, 50 ms',
          'voltage': '8. rotors driven by the motor voltages',
          'servo20+': '9. servo 20 ms, time constant given to the planner',
          'servo50+': '10. servo 50 ms, time constant given to the planner'}
ORIENTATIONS = 10
#: targets of issue 12 for the closed loop with a required orientation (scenarios 2-5)
TARGET_POSITION, TARGET_ORIENTATION = 0.001, np.radians(0.5)


def main() -> int:
    rng = np.random.default_rng(2026)
    quats = rng.normal(size=(ORIENTATIONS, 4))
    quats /= np.linalg.norm(quats, axis=1, keepdims=True)
    cases = [(s, 'ideal') for s in SCENARIOS] + [('ideal', r) for r in
                                                 ('servo20', 'servo50', 'voltage', 'servo20+',
                                                  'servo50+')]
    rows = []
    for scenario, rotors in cases:
        for mode in ('open_loop', 'closed_loop'):
            runs = []
            t0 = time.perf_counter()
            for q in quats:
                runs.append(asdict(run(scenario, mode, qf=q, rotors=rotors.rstrip('+'),
                                       compensate=rotors.endswith('+'))))
            worst = max(runs, key=lambda r: (r['final_orientation_error'],
                                             r['final_position_error']))
            out = dict(worst, scenario=scenario if rotors == 'ideal' else rotors,
                       worst_position_error=max(r['final_position_error'] for r in runs),
                       worst_orientation_error=max(r['final_orientation_error'] for r in runs),
                       corrections_max=max(r['corrections'] for r in runs),
                       saturated_max=max(r['saturated_ticks'] for r in runs),
                       slowed_max=max(r['slowed_ticks'] for r in runs),
                       min_rate=min(r['min_rate'] for r in runs),
                       wall_s=time.perf_counter() - t0)
            rows.append(out)
            print(out, flush=True)
    closed = [r for r in rows if r['mode'] == 'closed_loop'
              and r['scenario'] in ('model', 'resistance', 'push', 'noise')]
    data = {'benchmark': 'closed_loop', 'machine': platform.processor() or platform.machine(),
            'python': platform.python_version(), 'noise': NOISE, 'rows': rows,
            'publish_rate': PUBLISH_RATE,
            'orientations': ORIENTATIONS,
            'targets_met': all(r['worst_position_error'] <= TARGET_POSITION and
                               r['worst_orientation_error'] <= TARGET_ORIENTATION
                               for r in closed)}
    out = ROOT / 'bench/results/closed_loop.json'
    out.write_text(json.dumps(data, indent=2) + '\n')
    print(markdown(data))
    return 0


def markdown(data: dict) -> str:
    lines = ['| scenario | mode | worst final position error [mm] | worst final orientation '
             'error [deg] | corrective loops | max cross-track [mm] | peak rotor speed [rad/s] '
             '| saturated commands | slowed commands (slowest rate) |',
             '|---|---|---:|---:|---:|---:|---:|---:|---:|']
    for r in data['rows']:
        mode = 'closed loop' if r['mode'] == 'closed_loop' else 'open loop'
        lines.append(f"| {LABELS[r['scenario']]} | {mode} | "
                     f"{r['worst_position_error'] * 1000:.2f} | "
                     f"{np.degrees(r['worst_orientation_error']):.2f} | "
                     f"{r['corrections_max']} | "
                     f"{r['max_cross_track'] * 1000:.2f} | {r['peak_rotor_speed']:.0f} | "
                     f"{r.get('saturated_max', r['saturated_ticks'])} | "
                     f"{r.get('slowed_max', 0)} ({r.get('min_rate', 1.0):.2f}) |")
    n = data['noise']
    rotor = (f", rotor speeds {n['rotor']} rad/s" if 'rotor' in n
             else ' (twist: linear and angular), rotor speeds noiseless')
    rate = (f" Odometry and joint states at {data['publish_rate']:g} Hz through the nodes' "
            'sensor model (sphere_harness.sensing).' if 'publish_rate' in data else '')
    lines += ['', f"Noise: position {n['position'] * 1000:.0f} mm, orientation "
              f"{np.degrees(n['angle']):.1f} deg, twist {n['twist']}{rotor} (std, seed 7)."
              f"{rate} {data['orientations']} random required "
              'orientations per scenario, the worst shown. Closed-loop targets of scenarios '
              '2-5 (1 mm, 0.5 deg): '
              f"{'met in every one' if data['targets_met'] else 'NOT met in every one'}."]
    return '\n'.join(lines)


if __name__ == '__main__':
    sys.exit(main())
