"""Two rotors (issue 28): what a failed rotor costs, how fast it is found, how well two drive.

- **plans**: held-out goals (seed SEED; start orientation uniform on SO(3), the goal 0.3-1.5 m
  away in a random direction), for each of the three rotors removed: the two-rotor plan
  (:func:`sphere_control.two_rotor.plan_two_rotor`) against the three-rotor plan of the same
  goal (a straight path from the ball to the goal, :func:`sphere_control.planning.plan_waypoints`;
  for a required orientation too far to turn to on it, the planner's reorientation maneuver,
  :func:`sphere_control.reorientation.plan_reorientation`), free final orientation and a
  required one (uniform on SO(3)): duration, path length and planning time.
- **detection**: in the pure harness (the planner's goal executor against the simulator,
  :func:`sphere_harness.scenario_run.run_scenario`) on generated robots (lag, delays, noise,
  floor; no push), a rotor stuck at zero, holding its speed or free-running from 1.2 s into a
  goal: the time from the fault to its declaration.
- **closed loop**: after a rotor jams mid-goal, the next goal (a held-out point, the final
  orientation free or required) on the planner's own robot (nothing perturbed) and on
  generated robots (all of the scenarios' perturbations but the push): how many succeed within
  1 mm (and 0.5 degree).

Writes bench/results/two_rotor.json.
"""

from __future__ import annotations

import argparse
import json
import math
import os
from pathlib import Path
import platform
import sys
import time

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
OUT = ROOT / 'bench' / 'results' / 'two_rotor.json'
SEED = 2828
GOALS = 8           # per rotor and kind of goal
RUNS = 6            # closed-loop runs per robot kind
DETECT = 4          # detection runs per fault kind


def _unit_quat(rng):
    q = rng.normal(size=4)
    return q / np.linalg.norm(q)


def plans() -> dict:
    from sphere_common.errors import PlanningError
    from sphere_control.planning import plan_waypoints, PlanOptions
    from sphere_control.reorientation import plan_reorientation
    from sphere_control.two_rotor import plan_two_rotor
    from sphere_harness.robots import load_robot
    robot = load_robot('sphere')
    rng = np.random.default_rng(SEED)
    out = {}
    for kind in ('free', 'required'):
        rows = []
        for dead in range(3):
            for _ in range(GOALS):
                q0 = _unit_quat(rng)
                qf = _unit_quat(rng) if kind == 'required' else None
                angle = rng.uniform(0, 2 * math.pi)
                goal = rng.uniform(0.3, 1.5) * np.array([math.cos(angle), math.sin(angle)])
                clock = time.perf_counter()
                two = plan_two_rotor(goal, robot, dead, (0.0, 0.0), q0, qf=qf)
                t_two = time.perf_counter() - clock
                clock = time.perf_counter()
                try:
                    three = plan_waypoints(np.array([[0.0, 0.0], goal]), robot, q0, qf)
                except PlanningError:   # (too short for the orientation: the planner's loop)
                    three = plan_reorientation((0.0, 0.0), q0, goal, qf, robot, PlanOptions())
                t_three = time.perf_counter() - clock
                rows.append({'dead': dead, 'distance': float(np.hypot(*goal)),
                             'two_duration': two.duration, 'three_duration': three.duration,
                             'two_length': two.path_length, 'three_length': three.path_length,
                             'two_planning': t_two, 'three_planning': t_three})
        out[kind] = rows
    return out


def detection() -> dict:
    from sphere_harness.robots import load_robot
    from sphere_harness.scenario_run import run_scenario
    from sphere_harness.scenarios import generate, Ranges
    from sphere_sim.faults import RotorFault
    robot = load_robot('sphere')
    out = {}
    onset = 1.2
    for kind in ('stuck', 'hold', 'free'):
        delays = []
        for index in range(DETECT):
            scenario = generate(robot, SEED, 100 + index, Ranges(push=(0.0, 0.0)))
            logs: list[str] = []
            run_scenario(scenario, robot, {'final_orientation': 'free'},
                         faults=(RotorFault(index % 3, kind, onset, math.nan),),
                         observer=lambda what, t, v: logs.append(v) if what == 'log'
                         and 'failed:' in v else None, time_limit=15.0)
            delays.append(float(logs[0].split('declared at ')[1].split(' s')[0]) - onset
                          if logs else math.nan)
        out[kind] = delays
    return out


def closed_loop() -> dict:
    from sphere_harness.robots import load_robot
    from sphere_harness.scenario_run import run_scenario
    from sphere_harness.scenarios import generate, Ranges
    from sphere_sim.faults import RotorFault
    robot = load_robot('sphere')
    nominal = Ranges(inertia=0, mass=0, axis_angle=0, servo=0, command_delay=0,
                     odom_delay=0, joint_states_delay=0, jitter=0, rolling_resistance=0,
                     spin_resistance=0, noise_position=0, noise_angle=0, push=(0.0, 0.0))
    out = {}
    for name, ranges, planner in (
            ('nominal, position', nominal, {'final_orientation': 'free'}),
            ('nominal, full pose', nominal, None),
            ('generated, position', Ranges(push=(0.0, 0.0)), {'final_orientation': 'free'}),
            ('generated, full pose', Ranges(push=(0.0, 0.0)), None)):
        rows = []
        for index in range(RUNS):
            scenario = generate(robot, SEED, 200 + index, ranges)
            rng = np.random.default_rng(SEED + index)
            result = run_scenario(scenario, robot, planner,
                                  faults=(RotorFault(index % 3, 'stuck', 1.0, 0.0),),
                                  next_goal=rng.uniform(-1.2, 1.2, (1, 2)))
            passed = result.passed if planner is None else (
                result.state == 'succeeded' and result.position_error <= 1e-3
                and result.settled)
            rows.append({'state': result.state, 'passed': passed,
                         'position_mm': result.position_error * 1e3,
                         'orientation_deg': result.orientation_error_deg,
                         'time_s': result.time_to_end, 'corrections': result.corrections})
        out[name] = rows
    return out


def _median(values):
    values = [v for v in values if not math.isnan(v)]
    return float(np.median(values)) if values else math.nan


def markdown(data: dict) -> str:
    lines = ['| goals (3 rotors removed x %d) | duration, two / three rotors (median, largest '
             'ratio) | path length two / three (median) | planning two / three (median, '
             'largest) |' % data['goals'], '|---|---|---|---|']
    for kind, rows in data['plans'].items():
        ratio = [r['two_duration'] / r['three_duration'] for r in rows]
        lines.append(
            f"| {kind} final orientation | {_median([r['two_duration'] for r in rows]):.2f} / "
            f"{_median([r['three_duration'] for r in rows]):.2f} s (x{np.median(ratio):.2f}, "
            f"x{max(ratio):.2f}) | {_median([r['two_length'] for r in rows]):.2f} / "
            f"{_median([r['three_length'] for r in rows]):.2f} m | "
            f"{1e3 * _median([r['two_planning'] for r in rows]):.0f} / "
            f"{1e3 * _median([r['three_planning'] for r in rows]):.0f} ms "
            f"({1e3 * max(r['two_planning'] for r in rows):.0f} / "
            f"{1e3 * max(r['three_planning'] for r in rows):.0f}) |")
    lines += ['', '| fault (from 1.2 s into a goal) | declared after: median, largest [s] |',
              '|---|---|']
    for kind, delays in data['detection'].items():
        found = [d for d in delays if not math.isnan(d)]
        lines.append(f'| {kind} | {_median(found):.3f}, {max(found, default=math.nan):.3f} '
                     f'({len(found)} of {len(delays)} declared) |')
    lines += ['', '| the next goal after a jam (robots, goal) | passed (1 mm, 0.5 deg '
              'for a full pose, settled) | position median / max [mm] | orientation '
              'median / max [deg] | time median [s] |',
              '|---|---|---|---|---|']
    for name, rows in data['closed_loop'].items():
        lines.append(
            f"| {name} | {sum(r['passed'] for r in rows)} of {len(rows)} | "
            f"{_median([r['position_mm'] for r in rows]):.2f} / "
            f"{max(r['position_mm'] for r in rows):.1f} | "
            f"{_median([r['orientation_deg'] for r in rows]):.2f} / "
            f"{max(r['orientation_deg'] for r in rows):.1f} | "
            f"{_median([r['time_s'] for r in rows]):.1f} |")
    return '\n'.join(lines)


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.parse_args(argv)
    data = {'seed': SEED, 'goals': GOALS, 'plans': plans(), 'detection': detection(),
            'closed_loop': closed_loop(),
            'machine': {'python': platform.python_version(), 'cpus': os.cpu_count(),
                        'processor': platform.machine()}}
    OUT.parent.mkdir(parents=True, exist_ok=True)
    OUT.write_text(json.dumps(data, indent=1))
    print(markdown(data))
    return 0


if __name__ == '__main__':
    sys.exit(main())
