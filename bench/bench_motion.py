"""Goals in motion (issue 26): re-sent paths and chains of goals, blend side by side with stop.

In the pure harness (:func:`sphere_harness.scenario_run.run_scenario`: the planner's goal
executor on a fake clock against the simulator), on generated robots of
:mod:`sphere_harness.scenarios` (seed SEED; lag, bus delays, floor, noise; no push, the
final orientation free), each case run twice in one invocation, with ``goal_update`` blend
(the default) and stop:

- **re-sent**: a 3 m S-path (5 cm between poses) sent once, and re-sent every 1 s and every
  0.5 s from the ball's measured position (a navigation stack's replanning): the duration
  ratio to the single goal (target at most 1.05) and the final error;
- **chain**: five goals, each sent when the one before has run 70 % of its plan's time, from
  the ball's position to the next of five made-up points: the total time, the largest
  rotor-command change from one command to the next within 1 s of a switch against the
  largest elsewhere, how many of the goals were taken over at speed, and the final error.

Writes bench/results/motion.json.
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
OUT = ROOT / 'bench' / 'results' / 'motion.json'
SEED, CASES = 26, 4
#: The chain's points relative to the start (a made-up zig-zag of 0.6-0.9 m legs).
CHAIN = np.array([[0.8, 0.0], [1.4, 0.5], [2.2, 0.4], [2.8, -0.2], [3.5, 0.0]])
SHARE = 0.7
#: A run that has not ended by then [s of sim time] is a timeout (a path re-sent every second
#: with goal_update stop stops the ball at every update and may never arrive).
TIME_LIMIT = 60.0


def _s_path() -> np.ndarray:
    u = np.linspace(0.0, 1.0, 61)
    return np.column_stack([3.0 * u, 0.4 * np.sin(2 * np.pi * u)])


def _case(index: int, policy: str, kind: str, resend: float = 0.0) -> dict:
    from dataclasses import replace
    from sphere_harness.robots import load_robot
    from sphere_harness.scenario_run import run_scenario
    from sphere_harness.scenarios import generate
    nominal = load_robot('sphere')
    scenario = generate(nominal, SEED, index)
    commands: list[tuple[float, np.ndarray]] = []
    switches: list[float] = []

    def observe(what, t, value):
        if what == 'command':
            commands.append((t, np.asarray(value[0], dtype=float)))
        elif what == 'log' and ('executing' in value or 'takes over' in value):
            switches.append(t)

    planner = {'goal_update': policy, 'final_orientation': 'free'}
    if kind == 'resend':
        scenario = replace(scenario, path=tuple(map(tuple, _s_path())),
                           push_impulse=(0.0, 0.0), corners=False)
        result = run_scenario(scenario, nominal, planner=planner, resend=resend,
                              observer=observe, time_limit=TIME_LIMIT)
    else:
        scenario = replace(scenario, path=((0.0, 0.0), tuple(CHAIN[0])),
                           push_impulse=(0.0, 0.0), corners=False)
        result = run_scenario(scenario, nominal, planner=planner, observer=observe,
                              chain=(SHARE, [p[None] for p in CHAIN[1:]]),
                              time_limit=TIME_LIMIT)
    attempts = sum('which takes over the rolling ball' in line for line in result.log)
    fallbacks = sum('planned by stopping first' in line for line in result.log)
    preempted = sum('preempted by goal' in line for line in result.log)
    t = np.array([c[0] for c in commands])
    w = np.array([c[1] for c in commands])
    step = np.abs(np.diff(w, axis=0)).max(axis=1)
    near = np.zeros(step.size, dtype=bool)
    for s in switches[1:]:          # (the first goal's start is no switch)
        near |= (t[1:] >= s) & (t[1:] <= s + 1.0)
    return {'case': index, 'policy': policy, 'kind': kind, 'resend': resend,
            'state': result.state, 'time_s': result.time_to_end,
            'position_error_mm': 1e3 * result.position_error,
            'updates': result.updates, 'continued': result.continued,
            'taken_over': attempts - fallbacks,
            'stopped_first': preempted - attempts + fallbacks,
            'step_at_switch': float(step[near].max()) if near.any() else math.nan,
            'step_elsewhere': float(step[~near].max()) if (~near).any() else math.nan}


def measure(cases: int = CASES) -> dict:
    rows = []
    for index in range(cases):
        for policy in ('blend', 'stop'):
            for kind, resend in (('resend', 0.0), ('resend', 1.0), ('resend', 0.5),
                                 ('chain', 0.0)):
                row = _case(index, policy, kind, resend)
                rows.append(row)
                print(json.dumps(row), flush=True)
    return {'seed': SEED, 'cases': cases, 'share': SHARE, 'rows': rows,
            'machine': {'python': platform.python_version(), 'cpus': os.cpu_count()}}


def _median(values) -> float:
    values = [v for v in values if not math.isnan(v)]
    return float(np.median(values)) if values else math.nan


def markdown(data: dict) -> str:
    rows = data['rows']
    lines = ['| run | policy | succeeded | duration ratio to the single goal, median / max | '
             'final error median / max [mm] | updates continued | taken over at speed / '
             'stopped first |', '|---|---|---|---|---|---|---|']
    for kind, resend, label in (('resend', 0.0, 'sent once'),
                                ('resend', 1.0, 're-sent every 1 s'),
                                ('resend', 0.5, 're-sent every 0.5 s')):
        for policy in ('blend', 'stop'):
            sel = [r for r in rows if r['kind'] == kind and r['resend'] == resend
                   and r['policy'] == policy]
            once = {r['case']: r['time_s'] for r in rows if r['kind'] == 'resend'
                    and r['resend'] == 0.0 and r['policy'] == policy}
            ratio = [r['time_s'] / once[r['case']] if r['state'] == 'succeeded' else math.inf
                     for r in sel]
            err = [r['position_error_mm'] for r in sel]
            lines.append(f'| {label} | {policy} | {sum(r["state"] == "succeeded" for r in sel)}'
                         f' / {len(sel)} | {_median(ratio):.3f} / {max(ratio):.3f} | '
                         f'{_median(err):.2f} / {max(err):.2f} | '
                         f'{sum(r["continued"] for r in sel)} / {sum(r["updates"] for r in sel)}'
                         f' | {sum(r["taken_over"] for r in sel)} / '
                         f'{sum(r["stopped_first"] for r in sel)} |')
    lines += ['', '| chain of five goals (each at 70 %) | succeeded | total time median [s] | '
              'blend / stop, per case | largest command step within 1 s of a switch / '
              'elsewhere, median [rad/s] | taken over at speed / stopped first | final error '
              'median [mm] |', '|---|---|---|---|---|---|---|']
    chain = {p: [r for r in rows if r['kind'] == 'chain' and r['policy'] == p]
             for p in ('blend', 'stop')}
    for policy, sel in chain.items():
        other = {r['case']: r['time_s'] for r in chain['stop']}
        ratio = ', '.join(f'{r["time_s"] / other[r["case"]]:.2f}' for r in sel)
        lines.append(f'| {policy} | {sum(r["state"] == "succeeded" for r in sel)} / {len(sel)}'
                     f' | {_median([r["time_s"] for r in sel]):.1f} | {ratio} | '
                     f'{_median([r["step_at_switch"] for r in sel]):.1f} / '
                     f'{_median([r["step_elsewhere"] for r in sel]):.1f} | '
                     f'{sum(r["taken_over"] for r in sel)} / '
                     f'{sum(r["stopped_first"] for r in sel)} | '
                     f'{_median([r["position_error_mm"] for r in sel]):.2f} |')
    lines += ['', f'Seed {data["seed"]}, cases 0-{data["cases"] - 1} of '
              '`sphere_harness.scenarios` (no push, the final orientation free); the pure '
              f'harness, 100 Hz commands; a run not ended by {TIME_LIMIT:g} s of sim time is a '
              'timeout (its ratio inf).']
    return '\n'.join(lines)


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split('\n')[0])
    parser.add_argument('--cases', type=int, default=CASES, help='generated cases')
    args = parser.parse_args(argv)
    started = time.perf_counter()
    data = measure(args.cases)
    data['wall_s'] = time.perf_counter() - started
    OUT.write_text(json.dumps(data, indent=1) + '\n')
    print(markdown(data))
    return 0


if __name__ == '__main__':
    sys.exit(main())
