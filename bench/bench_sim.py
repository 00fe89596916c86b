"""Simulator speed and accuracy, side by side with MuJoCo and with the scipy integrator.

The paper's slalom (Sec. 5.2, duration 1, config/paper.yaml) driven by rotor speeds from the
closed form (5.10) (sphere_harness/paper_slalom.py, not the planner), sampled at n knots with their
derivatives and joined by cubic Hermite interpolation, as a plan's speeds are. The exact final
contact point is (0, 4 pi). For each of three target errors (1e-4 R, 1e-7 R, 1e-9 R) each
contender's fastest setting that reaches it is reported:

- ``compiled``: sphere_sim.compiled (numba Dormand-Prince 5(4)); knobs: knots and rtol.
- ``scipy``: sphere_sim.integrators.integrate_adaptive (scipy DOP853 calling the dynamics'
  compiled right-hand side from Python once per stage), the reference integrator; knob: rtol
  (10,001 knots).
- ``mujoco``: sphere_harness/mujoco_ball.py, RK4, rotor torques by shooting; knob: the time step
  (10,001 knots).

Also simulated seconds per wall second of fixed-step RK4 at 1 kHz (compiled, the Python
FixedStep the node uses, and MuJoCo with its controller). All timings are medians of repeated
runs in one process; numba's compile (cached on disk) is excluded and reported apart. Writes
bench/results/sim.json.
"""

from __future__ import annotations

import json
from pathlib import Path
import platform
import statistics
import sys
import time

import numpy as np

from sphere_harness.paper_slalom import slalom_inputs
from sphere_harness.processes import timed
from sphere_harness.robots import load_robot
from sphere_sim.compiled import fixed_step_compiled, integrate_compiled
from sphere_sim.dynamics import kinematics, slip
from sphere_sim.inputs import HermiteSpeeds
from sphere_sim.integrators import FixedStep, integrate_adaptive, Model

ROOT = Path(__file__).resolve().parent.parent

TARGETS = (1e-4, 1e-7, 1e-9)
#: Wall times of tuned MuJoCo quoted by the issue (this machine, h down to 1e-5) [s].
QUOTED_MUJOCO = {1e-4: 0.02, 1e-7: 0.18, 1e-9: 1.9}
DENSE = 10001


def max_slip(robot, traj) -> float:
    return max(slip(robot, y, kinematics(robot, y)[0]) for y in traj.y)


def adaptive_runs(robot, integrate, knots_list, rtols, repeats: int) -> list[dict]:
    """Time ``integrate`` on the slalom for every (knots, rtol).

    Returns the time, the final error and the largest slip of each.
    """
    rows = []
    for knots in knots_list:
        t, w, dw, y0, end = slalom_inputs(robot, knots)
        model = Model(robot, speeds=HermiteSpeeds(t, w, dw))
        for rtol in rtols:
            wall, traj = timed(lambda: integrate(model, y0, [0.0, 1.0], rtol=rtol,
                                                 atol=rtol * 1e-2), repeats)
            full = integrate(model, y0, np.linspace(0, 1, 101), rtol=rtol, atol=rtol * 1e-2)
            rows.append({'knots': knots, 'rtol': rtol, 'wall_s': wall,
                         'error_R': float(np.linalg.norm(traj.y[-1, :2] - end)) / robot.radius,
                         'slip_max': max_slip(robot, full), 'rhs_evaluations': traj.evaluations})
    return rows


def compiled_runs(robot) -> list[dict]:
    return adaptive_runs(robot, integrate_compiled, (201, 501, 1001, 2001, 3001, 5001),
                         (1e-3, 1e-5, 1e-7, 1e-9, 1e-11), 15)


def scipy_runs(robot) -> list[dict]:
    return adaptive_runs(robot, integrate_adaptive, (DENSE,),
                         (1e-5, 1e-7, 1e-9, 1e-11, 1e-13), 3)


def mujoco_runs(robot) -> list[dict]:
    from sphere_harness.mujoco_ball import MujocoBall
    import mujoco
    t, w, dw, y0, end = slalom_inputs(robot, DENSE)
    speeds = HermiteSpeeds(t, w, dw)
    rows = []
    for h in (1e-3, 3e-4, 1e-4, 3e-5, 1e-5):
        repeats = 3 if h >= 1e-4 else 1
        walls, result = [], None
        for _ in range(repeats):
            ball = MujocoBall(robot, h)
            ball.reset(y0[0:2], y0[2:6], w[0])
            result = ball.run(lambda tt: speeds(tt)[0], 1.0)
            walls.append(result['wall_s'])
        rows.append({'h': h, 'wall_s': statistics.median(walls), 'steps': result['steps'],
                     'error_R': float(np.linalg.norm(result['xy'] - end)) / robot.radius,
                     'slip_max': result['slip_max'], 'version': mujoco.__version__})
    return rows


def fixed_step_rates(robot) -> dict:
    from sphere_harness.mujoco_ball import MujocoBall
    t, w, dw, y0, _ = slalom_inputs(robot, 1001)
    speeds = HermiteSpeeds(t, w, dw)
    model = Model(robot, speeds=speeds)
    h = 1e-3
    wall_c, _ = timed(lambda: fixed_step_compiled(model, y0, 0.0, h, 1000), 15)

    def python_rk4():
        stepper = FixedStep(model, y0, 0.0, h)
        for _ in range(1000):
            stepper.step()
    wall_p, _ = timed(python_rk4, 3)
    walls = []
    for _ in range(3):
        ball = MujocoBall(robot, h)
        ball.reset(y0[0:2], y0[2:6], w[0])
        walls.append(ball.run(lambda tt: speeds(tt)[0], 1.0)['wall_s'])
    return {'h': h, 'compiled_sim_s_per_wall_s': 1.0 / wall_c,
            'python_sim_s_per_wall_s': 1.0 / wall_p,
            'mujoco_sim_s_per_wall_s': 1.0 / statistics.median(walls)}


def best(rows: list[dict], target: float) -> dict | None:
    ok = [r for r in rows if r['error_R'] <= target]
    return min(ok, key=lambda r: r['wall_s']) if ok else None


def main() -> int:
    robot = load_robot('paper')
    t, w, dw, y0, _ = slalom_inputs(robot, 201)
    t0 = time.perf_counter()
    integrate_compiled(Model(robot, speeds=HermiteSpeeds(t, w, dw)), y0, [0.0, 1.0])
    fixed_step_compiled(Model(robot, speeds=HermiteSpeeds(t, w, dw)), y0, 0.0, 1e-3, 1)
    first_call = time.perf_counter() - t0
    data = {'benchmark': 'sim', 'machine': platform.processor() or platform.machine(),
            'python': platform.python_version(), 'first_call_s': first_call}
    data['compiled'] = compiled_runs(robot)
    print('compiled done', flush=True)
    data['scipy'] = scipy_runs(robot)
    print('scipy done', flush=True)
    data['mujoco'] = mujoco_runs(robot)
    print('mujoco done', flush=True)
    data['fixed_step'] = fixed_step_rates(robot)
    data['targets'] = []
    for target in TARGETS:
        entry = {'target_R': target}
        for name in ('compiled', 'scipy', 'mujoco'):
            entry[name] = best(data[name], target)
        c, m = entry['compiled'], entry['mujoco']
        entry['mujoco_over_compiled'] = (m['wall_s'] / c['wall_s']) if c and m else None
        data['targets'].append(entry)
        print(entry, flush=True)
    out = ROOT / 'bench/results/sim.json'
    out.parent.mkdir(exist_ok=True)
    out.write_text(json.dumps(data, indent=2) + '\n')
    print(markdown(data))
    return 0


def _cell(row: dict | None, knob: str) -> str:
    if row is None:
        return 'not reached'
    return (f"{row['wall_s'] * 1e3:.2f} ms ({knob}), error {row['error_R']:.1e} R, "
            f"slip {row['slip_max']:.0e} m/s")


def markdown(data: dict) -> str:
    lines = ['| target error | compiled DP5(4) (ours) | scipy DOP853 (ours, reference) | '
             'MuJoCo RK4 (this run) | MuJoCo / ours | quoted tuned MuJoCo / ours |',
             '|---|---|---|---|---|---|']
    for e in data['targets']:
        c, s, m = e['compiled'], e['scipy'], e['mujoco']
        ck = f"{c['knots']} knots, rtol {c['rtol']:.0e}" if c else ''
        sk = f"rtol {s['rtol']:.0e}" if s else ''
        mk = f"h = {m['h']:.0e}" if m else ''
        ratio = f"{e['mujoco_over_compiled']:.0f}x" if e['mujoco_over_compiled'] else 'n/a'
        quoted = QUOTED_MUJOCO.get(e['target_R'])
        qratio = f"{quoted / c['wall_s']:.0f}x ({quoted} s)" if c and quoted else 'n/a'
        lines.append(f"| {e['target_R']:.0e} R | {_cell(c, ck)} | {_cell(s, sk)} | "
                     f'{_cell(m, mk)} | {ratio} | {qratio} |')
    f = data['fixed_step']
    lines += ['', 'Fixed-step RK4 at 1 kHz, simulated seconds per wall second: compiled '
              f"{f['compiled_sim_s_per_wall_s']:,.0f}, Python (the reference stepper) "
              f"{f['python_sim_s_per_wall_s']:,.0f}, MuJoCo with its rotor controller "
              f"{f['mujoco_sim_s_per_wall_s']:,.0f}. First compiled call (numba, from its "
              f"on-disk cache or compiling): {data['first_call_s']:.1f} s, excluded above. "
              f"MuJoCo {data['mujoco'][0]['version']}; its runs by time step: "
              + ', '.join(f"h = {r['h']:.0e}: {r['wall_s']:.2f} s, {r['error_R']:.1e} R, "
                          f"slip {r['slip_max']:.0e} m/s" for r in data['mujoco']) + '.']
    return '\n'.join(lines)


if __name__ == '__main__':
    sys.exit(main())
